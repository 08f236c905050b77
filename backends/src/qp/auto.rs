//! Solvers chosen by name ([`solver_by_name`], [`solver_with`], [`SOLVER_NAMES`]) and the
//! [`AutoSolver`] (the box-QP solver where it applies and finishes, Clarabel otherwise).

use super::active_set::BoxQpSolver;
use super::clarabel::ClarabelSolver;
use super::solver::{QpSolution, QpSolver, QpStatus, SolverOptions};
use super::storage::QpRef;

/// The box-QP solver where it applies (dense QPs with simple bounds only), Clarabel otherwise —
/// and Clarabel again whenever the box solver does not finish (a semidefinite P, an iteration
/// limit), so `auto` is as robust as Clarabel and as fast as the box solver where it can be.
#[derive(Default)]
pub struct AutoSolver {
    boxqp: BoxQpSolver,
    clarabel: ClarabelSolver,
}

impl AutoSolver {
    /// Both solvers with their defaults.
    pub fn new() -> Self {
        AutoSolver { boxqp: BoxQpSolver::new(), clarabel: ClarabelSolver::new() }
    }
}

impl QpSolver for AutoSolver {
    fn name(&self) -> &'static str {
        "auto"
    }

    fn supports(&self, _qp: QpRef<'_>) -> bool {
        true
    }

    fn solve(&mut self, qp: QpRef<'_>, warm: Option<&[f64]>) -> QpSolution {
        if self.boxqp.supports(qp) {
            let s = self.boxqp.solve(qp, warm);
            if s.status.is_solved() || matches!(s.status, QpStatus::Infeasible(_)) {
                return s;
            }
            let spent = s.solve_time_s;
            let mut c = self.clarabel.solve(qp, warm);
            c.solve_time_s += spent;
            return c;
        }
        self.clarabel.solve(qp, warm)
    }
}

/// A solver by name: `clarabel`, `boxqp` (also `box`, `dense`) or `auto`, with default settings.
pub fn solver_by_name(name: &str) -> Option<Box<dyn QpSolver>> {
    solver_with(name, &SolverOptions::default())
}

/// A solver by name with `options` applied.
pub fn solver_with(name: &str, options: &SolverOptions) -> Option<Box<dyn QpSolver>> {
    let clarabel = || {
        let mut c = options.tolerance.map_or_else(ClarabelSolver::new, ClarabelSolver::with_tolerance);
        if let Some(m) = options.max_iter {
            c.set_max_iter(m);
        }
        c
    };
    let boxqp = || {
        let mut b = BoxQpSolver::new();
        if let Some(t) = options.tolerance {
            b.tol = t;
        }
        b
    };
    match name {
        "clarabel" => Some(Box::new(clarabel())),
        "boxqp" | "box" | "dense" => Some(Box::new(boxqp())),
        "auto" => Some(Box::new(AutoSolver { boxqp: boxqp(), clarabel: clarabel() })),
        _ => None,
    }
}

/// Names accepted by [`solver_by_name`].
pub const SOLVER_NAMES: &[&str] = &["clarabel", "boxqp", "auto"];
