//! `ocp-backends`: the controllers and the closed-loop simulation, on any model that implements
//! the traits of `ocp-runtime` ([`Kernels`], [`Model`], [`CompiledModel`], re-exported here):
//! generated Rust or the Tape interpreter.
//!
//! Owns: everything that runs in the control loop, and building a problem's controller from a
//! checked `.ocp` program. Must not: parse `.ocp` text or manipulate symbolic expressions itself
//! (a program's kernels and costs come from `ocp-dsl`; from then on it evaluates compiled Tapes
//! or generated kernels), or depend on `ocp-codegen` (the GPU shader comes in as text).
//!
//! Modules: [`interpreter`] (Tape-interpreted kernels), [`discretize`] (integrators, zero-order
//! hold), [`parameterize`] (knot/block interpolation matrices), [`qp`] (QP storage and the
//! solvers behind one trait: Clarabel and a dense box-QP solver), [`lmpc`] (linear MPC:
//! linearization, the sparse, condensed and partially condensed formulations, the
//! receding-horizon controller), [`control`] (what the nonlinear controllers share),
//! [`sampling`] (EMPC, NEMPC and MPPI on all CPU cores, or on a GPU with the `gpu` feature),
//! [`ddp`] (iLQR/DDP MPC), [`dp`] (the grid DP baseline), [`sim`] (closed-loop simulation and
//! metrics) and [`setup`] (a problem's controller and closed-loop run, built in one place for
//! the CLI and for the crates `ocp build` writes).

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
