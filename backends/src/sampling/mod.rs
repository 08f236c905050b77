//! Sampling MPC (chapters 5 and 6, App. A): evolutionary MPC over knot-parameterized input
//! trajectories — EMPC (Algorithm 1, linearized dynamics) and NEMPC (Algorithm 2, the model's
//! nonlinear step) — and MPPI, all evaluating populations through one [`RolloutEngine`]
//! interface (CPU on all cores, or a GPU through wgpu).

mod affine;
mod affine_kernels;
mod batched;
pub mod engine;
pub mod evolution;
#[cfg(feature = "gpu")]
pub mod gpu;
pub mod mppi;
pub mod rng;

pub use engine::{BatchDynamics, CpuEngine, FallbackEngine, RolloutBatch, RolloutEngine, RolloutFeedback};
pub use evolution::{Crossover, Evolution, EvolutionDynamics, EvolutionSettings, Norm};
#[cfg(feature = "gpu")]
pub use gpu::{GpuAdapter, GpuEngine, GpuOptions, GpuShader, LOOPS_CUT_BITS};
pub use crate::control::GpuError;
pub use mppi::{Mppi, MppiSettings};

/// The status of a sampling step from the costs of its last batch of rollouts: solved unless
/// fewer than half of them stayed finite (the plan then rests on the few that did).
/// [`rollout_status`], or [`MpcStatus::Recovered`](crate::control::MpcStatus::Recovered) with the
/// engine's notice when it moved to its fallback during the step.
pub(crate) fn step_status(costs: &[f64], engine_notice: Option<String>) -> crate::control::MpcStatus {
    match (rollout_status(costs), engine_notice) {
        (crate::control::MpcStatus::Solved, Some(n)) => crate::control::MpcStatus::Recovered(n),
        (crate::control::MpcStatus::NotConverged(why), Some(n)) => {
            crate::control::MpcStatus::NotConverged(format!("{why}; {n}"))
        }
        (status, _) => status,
    }
}

pub(crate) fn rollout_status(costs: &[f64]) -> crate::control::MpcStatus {
    let finite = costs.iter().filter(|c| c.is_finite()).count();
    if costs.is_empty() || 2 * finite >= costs.len() {
        crate::control::MpcStatus::Solved
    } else {
        crate::control::MpcStatus::NotConverged(format!("only {finite} of {} rollouts stayed finite", costs.len()))
    }
}

#[cfg(test)]
mod status_tests {
    #[test]
    fn most_rollouts_diverging_is_not_solved() {
        use crate::control::MpcStatus;
        let inf = f64::INFINITY;
        assert_eq!(super::rollout_status(&[1.0, 2.0, inf, f64::NAN]), MpcStatus::Solved);
        let st = super::rollout_status(&[inf, 3.0, f64::NAN, inf]);
        assert!(matches!(&st, MpcStatus::NotConverged(m) if m.contains("1 of 4")), "{st}");
        assert!(st.plan_applied());
    }
}
