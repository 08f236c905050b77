//! The solver interface: [`QpSolver`], what a solve returns ([`QpSolution`], [`QpStatus`]) and
//! the settings the solvers share ([`SolverOptions`]).

use super::storage::{QpRef, RowLabel};
use std::fmt;

/// How a solve ended.
#[derive(Clone, Debug, PartialEq)]
pub enum QpStatus {
    /// Solved to the solver's tolerances.
    Solved,
    /// Solved to reduced accuracy.
    AlmostSolved,
    /// No z satisfies the constraints; the rows most responsible (largest certificate weights).
    Infeasible(Vec<RowLabel>),
    /// The objective is unbounded below (P not positive definite on the feasible set).
    Unbounded,
    /// The iteration limit was hit.
    MaxIterations,
    /// The solver failed numerically or rejected the data; the message says why.
    Failed(String),
}

impl QpStatus {
    /// Whether `z` is a usable solution.
    pub fn is_solved(&self) -> bool {
        matches!(self, QpStatus::Solved | QpStatus::AlmostSolved)
    }

    /// A short word for JSON and tables.
    pub fn word(&self) -> &'static str {
        match self {
            QpStatus::Solved => "solved",
            QpStatus::AlmostSolved => "almost_solved",
            QpStatus::Infeasible(_) => "infeasible",
            QpStatus::Unbounded => "unbounded",
            QpStatus::MaxIterations => "max_iterations",
            QpStatus::Failed(_) => "failed",
        }
    }
}

impl fmt::Display for QpStatus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            QpStatus::Infeasible(rows) if !rows.is_empty() => {
                write!(f, "infeasible: ")?;
                for (i, r) in rows.iter().enumerate() {
                    if i > 0 {
                        write!(f, "; ")?;
                    }
                    write!(f, "{r}")?;
                }
                Ok(())
            }
            QpStatus::Failed(why) => write!(f, "failed: {why}"),
            other => f.write_str(other.word()),
        }
    }
}

/// A solver's answer.
#[derive(Clone, Debug, PartialEq)]
pub struct QpSolution {
    /// How it ended.
    pub status: QpStatus,
    /// The primal solution (meaningful when solved).
    pub z: Vec<f64>,
    /// Multipliers ordered as [`QpRef::kkt_residual`] expects.
    pub y: Vec<f64>,
    /// ½ zᵀ P z + qᵀ z + c at `z`.
    pub objective: f64,
    /// Iterations taken.
    pub iterations: usize,
    /// Seconds spent in the solver (set-up or data update included).
    pub solve_time_s: f64,
}

/// A QP solver that may keep state (factorization pattern, active set) between calls.
pub trait QpSolver: Send {
    /// A short name (`clarabel`, `boxqp`).
    fn name(&self) -> &'static str;
    /// Whether it handles this QP (the box solver takes only dense QPs with simple bounds).
    fn supports(&self, qp: QpRef<'_>) -> bool;
    /// Solves `qp`. `warm` is a guess of z (used where the method can use one). Never panics on
    /// bad data: errors come back as [`QpStatus::Failed`].
    fn solve(&mut self, qp: QpRef<'_>, warm: Option<&[f64]>) -> QpSolution;
}

/// Settings shared by the solvers (a `.ocp` file's `solver qp(...) { tolerance = …, max_iter = … }`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SolverOptions {
    /// Feasibility and gap tolerance (Clarabel; the box solver's gradient tolerance).
    pub tolerance: Option<f64>,
    /// Iteration limit (Clarabel).
    pub max_iter: Option<u32>,
}
