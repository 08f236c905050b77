//! Runtime: model traits implemented by generated code and by the Tape interpreter,
//! discretization, QP formulations and solvers, sampling MPC on CPU and GPU, iLQR/DDP, adaptive
//! control, closed-loop simulation and metrics.
//!
//! Owns: everything that runs in the control loop. Must not: parse `.ocp` text or manipulate
//! symbolic expressions beyond evaluating compiled Tapes.
//!
//! Now: [`model`] (the traits [`Kernels`] and [`Model`], and [`CompiledModel`] which turns the one
//! into the other), [`interpreter`] (Tape-interpreted kernels), [`runtime`] (the scalar functions
//! generated Rust calls), [`linalg`] (Cholesky for `M q̈ = b`), [`discretize`] (integrators,
//! zero-order hold), [`parameterize`] (knot/block interpolation matrices), [`qp`] (QP storage and
//! the solvers behind one trait: Clarabel and a dense box-QP solver) and [`lmpc`] (linear MPC:
//! linearization, the sparse, condensed and partially condensed formulations, the
//! receding-horizon controller). Sampling MPC, DDP and simulation arrive with #7–#8.

pub mod control;
pub mod ddp;
pub mod discretize;
pub mod dp;
pub mod interpreter;
pub mod lmpc;
pub mod parameterize;
pub mod qp;
pub mod sampling;
pub mod setup;
pub mod sim;

pub use interpreter::{interpret, TapeKernels};
pub use ocp_runtime::{CompiledModel, KernelKind, Kernels, Model, ModelError, ModelInfo};
