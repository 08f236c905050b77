//! What every receding-horizon controller shares: the [`Controller`] interface (one control step
//! from a measured state) with what a step returns ([`ControlStep`], [`MpcStatus`]) and the
//! controllers' error ([`MpcError`]); the [`NonlinearProblem`] (a model's discrete step, a
//! compiled cost, bounds, horizon) and [`CostEvaluator`] (the problem's cost Tapes with their
//! scratch memory).
//!
//! EMPC/NEMPC and MPPI (`sampling`), iLQR/DDP (`ddp`) and the grid DP baseline (`dp`) all take a
//! [`NonlinearProblem`], so they optimize exactly the same thing. The linear MPC (`lmpc`)
//! implements [`Controller`] too. This module depends on no controller: of the crate it uses only
//! `qp` (the QP types a linear-MPC step reports) and `discretize`.

mod compiled_cost;
mod error;
mod problem;
mod step;

pub use compiled_cost::CompiledCost;
pub use error::{GpuError, MpcError};
pub use problem::{CostEvaluator, NonlinearProblem, Trajectory};
pub use step::{ControlStep, MpcSolution, MpcStatus};

/// A receding-horizon controller: called once per control period with the measured state.
pub trait Controller {
    /// Short name (`nempc`, `mppi`, `ddp`, …).
    fn name(&self) -> &str;
    /// One control step from state `x`: the input to apply now (always finite and within the
    /// input bounds, also on failure), the plan and its cost.
    fn control(&mut self, x: &[f64]) -> ControlStep;
    /// Replaces the references `r` of the cost (the goal). Wrong length or non-finite values are
    /// an error and leave the old references in place.
    fn set_references(&mut self, r: &[f64]) -> Result<(), MpcError>;
    /// Forgets warm-start data (the next step starts cold).
    fn reset(&mut self);
    /// Sets u_{−1}, the input applied before the next step (a wrong length or a non-finite value
    /// is ignored). The default does nothing, for controllers whose cost has no `prev(u)`.
    fn set_last_input(&mut self, _u: &[f64]) {}
    /// The goal state, for controllers whose search scales with the distance to it (EMPC/NEMPC's
    /// mutation noise); NaN entries are ignored. The default does nothing.
    fn set_goal_state(&mut self, _goal: &[f64]) {}
}

/// The most memory a controller's own arrays (populations, samples, interpolation matrices) may
/// take: larger settings are refused when the controller is built, not when the allocation fails.
pub const MAX_CONTROLLER_BYTES: f64 = 4e9;

/// Refuses `what` (a controller) whose arrays would hold `values` `f64`s, more than
/// [`MAX_CONTROLLER_BYTES`], naming the estimate and what to lower.
pub(crate) fn check_memory(what: &str, values: f64, lower: &str) -> Result<(), MpcError> {
    let bytes = 8.0 * values;
    if bytes.is_finite() && bytes <= MAX_CONTROLLER_BYTES {
        return Ok(());
    }
    Err(MpcError::Setting(format!(
        "{what} would need about {:.1} GB for its arrays (the limit is {:.0} GB): lower {lower}",
        bytes / 1e9,
        MAX_CONTROLLER_BYTES / 1e9
    )))
}
