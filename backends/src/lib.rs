//! Runtime: model traits implemented by generated code and by the Tape interpreter,
//! discretization, QP formulations and solvers, sampling MPC on CPU and GPU, iLQR/DDP, adaptive
//! control, closed-loop simulation and metrics.
//!
//! Owns: everything that runs in the control loop. Must not: parse `.ocp` text or manipulate
//! symbolic expressions beyond evaluating compiled Tapes.
//!
//! Status: empty; arrives with issues #5–#8.
