//! Controllers from a problem of a checked `.ocp` program: the solver the problem names (QP MPC,
//! EMPC, NEMPC, MPPI, DDP) with the settings of its `solver` block and overrides (a command
//! line's), the cost compiled from the problem (`ocp_dsl::cost`, `ocp_dsl::quadratic`), on any
//! implementation of the problem's model — the Tape interpreter ([`interpreted`]) or generated
//! Rust. The one place a problem's settings become a controller: `ocp plan`, `ocp simulate`, the
//! studies and the crates `ocp build` writes all build theirs here, so they solve the same thing.

mod build;
mod closed_loop;
mod error;

pub use build::{
    checked, cpu_engine, default_references, interpreted, kernels_of, linear_controller, nonlinear, problem_index, qp,
    qp_settings, steps_notice, Built, EngineChoice, Overrides, QpOverrides, LARGE_CALL_STEPS, NONLINEAR_SOLVERS,
};
pub use closed_loop::{
    goal_state, pick_scenario, run_with, tracked, tracked_group, Channel, Observer, Outcome, RunOptions,
};
pub use error::SetupError;
/// A checked `.ocp` program (what [`checked`] returns).
pub use ocp_dsl::ir::Program;
