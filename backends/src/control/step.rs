//! What one control step returns ([`ControlStep`]), how it ended ([`MpcStatus`]), and, for the
//! QP-based linear MPC, the full answer of its solve ([`MpcSolution`], built by
//! `crate::lmpc::solve`; here rather than in `lmpc` so that the controller interface needs
//! nothing from any one controller, only the QP types it reports).

use crate::qp::{QpSolution, QpStatus, RowLabel};
use std::fmt;

/// How a control step ended.
#[derive(Clone, Debug, PartialEq)]
pub enum MpcStatus {
    /// Solved; the plan's first input is applied.
    Solved,
    /// The QP was infeasible: the constraint that cannot be met; a safe input is applied.
    Infeasible {
        /// The constraints named by the infeasibility certificate (earliest stage first).
        constraints: Vec<RowLabel>,
    },
    /// The solver stopped short of its tolerance (an iteration cap, a regularization limit,
    /// reduced accuracy, most rollouts diverged): why. Its plan's first input is applied.
    NotConverged(String),
    /// Solved after a part failed and its fallback took over (the GPU rollout engine failed and
    /// the CPU engine finished the step and runs the later ones): what happened. Its plan's first
    /// input is applied.
    Recovered(String),
    /// The solver failed or the data were bad; a safe input is applied.
    Failed(String),
}

impl MpcStatus {
    /// A short word for JSON.
    pub fn word(&self) -> &'static str {
        match self {
            MpcStatus::Solved => "solved",
            MpcStatus::NotConverged(_) => "not_converged",
            MpcStatus::Recovered(_) => "recovered",
            MpcStatus::Infeasible { .. } => "infeasible",
            MpcStatus::Failed(_) => "failed",
        }
    }

    /// Whether the input applied is the solver's plan (solved, or not converged), not a safe
    /// fallback.
    pub fn plan_applied(&self) -> bool {
        matches!(self, MpcStatus::Solved | MpcStatus::NotConverged(_) | MpcStatus::Recovered(_))
    }
}

impl fmt::Display for MpcStatus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MpcStatus::Solved => f.write_str("solved"),
            MpcStatus::Infeasible { constraints } => {
                write!(f, "infeasible")?;
                if let Some(first) = constraints.first() {
                    write!(f, ": the {first} cannot be met")?;
                    if constraints.len() > 1 {
                        write!(f, " (with ")?;
                        for (i, c) in constraints[1..].iter().enumerate() {
                            if i > 0 {
                                write!(f, ", ")?;
                            }
                            write!(f, "{c}")?;
                        }
                        write!(f, ")")?;
                    }
                }
                Ok(())
            }
            MpcStatus::NotConverged(why) => write!(f, "not converged: {why}"),
            MpcStatus::Recovered(why) => write!(f, "recovered: {why}"),
            MpcStatus::Failed(why) => write!(f, "failed: {why}"),
        }
    }
}

/// What one control step returns.
#[derive(Clone, Debug)]
pub struct ControlStep {
    /// The input to apply (always finite and within bounds).
    pub u: Vec<f64>,
    /// How the step ended.
    pub status: MpcStatus,
    /// The planned inputs u_0..u_{T−1} (empty on failure).
    pub plan: Vec<f64>,
    /// J of the plan (NaN on failure).
    pub objective: f64,
    /// Seconds to linearize and discretize.
    pub linearize_time_s: f64,
    /// Seconds to build the QP.
    pub assembly_time_s: f64,
    /// Seconds in the solver.
    pub solve_time_s: f64,
    /// Solver iterations.
    pub iterations: usize,
    /// The full solution, when a QP was solved.
    pub solution: Option<MpcSolution>,
}

impl ControlStep {
    /// A failed step: the safe input `u` (the caller has made it finite and clamped), the reason,
    /// no plan, a NaN objective and the time spent.
    pub fn failed(u: Vec<f64>, why: String, solve_time_s: f64) -> ControlStep {
        ControlStep {
            u,
            status: MpcStatus::Failed(why),
            plan: Vec::new(),
            objective: f64::NAN,
            linearize_time_s: 0.0,
            assembly_time_s: 0.0,
            solve_time_s,
            iterations: 0,
            solution: None,
        }
    }
}

/// The answer of one MPC solve.
#[derive(Clone, Debug)]
pub struct MpcSolution {
    /// How the QP solve ended.
    pub status: QpStatus,
    /// Knot values (`p × nu`, knot-major).
    pub knots: Vec<f64>,
    /// Inputs u_0..u_{T−1} (`T × nu`).
    pub plan: Vec<f64>,
    /// Predicted states x_0..x_T (`(T+1) × nx`).
    pub states: Vec<f64>,
    /// J of eq. 5.3 (the full cost, constants included) of the plan.
    pub objective: f64,
    /// Seconds to build the QP.
    pub assembly_time_s: f64,
    /// Seconds in the solver.
    pub solve_time_s: f64,
    /// Solver iterations.
    pub iterations: usize,
    /// The KKT residual of the returned primal-dual pair.
    pub kkt_residual: f64,
    /// The raw solver answer.
    pub qp: QpSolution,
}
