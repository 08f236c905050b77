//! The status of a sampling controller's step (EMPC/NEMPC, MPPI) from the costs of its last batch
//! of rollouts.

use crate::control::MpcStatus;

/// The status of a sampling step from the costs of its last batch of rollouts: solved unless
/// fewer than half of them stayed finite (the plan then rests on the few that did).
/// [`rollout_status`], or [`MpcStatus::Recovered`] with the engine's notice when it moved to its
/// fallback during the step.
pub(crate) fn step_status(costs: &[f64], engine_notice: Option<String>) -> MpcStatus {
    match (rollout_status(costs), engine_notice) {
        (MpcStatus::Solved, Some(n)) => MpcStatus::Recovered(n),
        (MpcStatus::NotConverged(why), Some(n)) => MpcStatus::NotConverged(format!("{why}; {n}")),
        (status, _) => status,
    }
}

pub(crate) fn rollout_status(costs: &[f64]) -> MpcStatus {
    let finite = costs.iter().filter(|c| c.is_finite()).count();
    if costs.is_empty() || 2 * finite >= costs.len() {
        MpcStatus::Solved
    } else {
        MpcStatus::NotConverged(format!("only {finite} of {} rollouts stayed finite", costs.len()))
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
