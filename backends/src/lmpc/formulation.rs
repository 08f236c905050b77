//! How eq. 5.3 becomes a QP and is solved: the [`Formulation`] (sparse, condensed, partially
//! condensed), the [`Formulator`] that builds the QP of an [`MpcProblem`] and keeps its patterns
//! between calls, and [`solve`] (formulate, solve, roll the plan out into an [`MpcSolution`]).

use super::blocks;
use super::condensed;
use super::problem::MpcProblem;
use crate::control::{MpcError, MpcSolution};
use crate::qp::{DenseQp, QpRef, QpSolver, SparseQp};
use std::fmt;
use std::str::FromStr;
use std::time::Instant;

/// How eq. 5.3 becomes a QP.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Formulation {
    /// Large sparse: every state a variable, dynamics as equalities (eqs. 5.10–5.14, 5.23).
    Sparse,
    /// Small dense: states eliminated, only the knots remain (eqs. 5.15–5.18, 5.24).
    Condensed,
    /// Partial condensing: blocks of this many stages condensed, block-end states kept.
    Partial(usize),
}

impl Formulation {
    /// The name used on the command line.
    pub fn name(self) -> String {
        match self {
            Formulation::Sparse => "sparse".into(),
            Formulation::Condensed => "dense".into(),
            Formulation::Partial(n) => format!("partial:{n}"),
        }
    }

    /// A default block length for partial condensing of horizon `t` with `p` knots: about the
    /// knot spacing, so each block couples at most two knots.
    pub fn default_block(t: usize, p: usize) -> usize {
        if p <= 1 {
            t.max(1)
        } else {
            ((t as f64 - 1.0) / (p as f64 - 1.0)).round().max(1.0) as usize
        }
    }
}

impl fmt::Display for Formulation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.name())
    }
}

impl FromStr for Formulation {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "sparse" => Ok(Formulation::Sparse),
            "dense" | "condensed" => Ok(Formulation::Condensed),
            "partial" => Ok(Formulation::Partial(0)),
            _ => match s.strip_prefix("partial:").map(str::parse::<usize>) {
                Some(Ok(n)) if n >= 1 => Ok(Formulation::Partial(n)),
                _ => Err(format!(
                    "unknown formulation `{s}` (use sparse, dense, partial or partial:N with N ≥ 1 stages per block)"
                )),
            },
        }
    }
}

/// A built QP of either storage.
#[allow(clippy::large_enum_variant)] // one per formulator, never in bulk
#[derive(Clone, Debug)]
pub enum BuiltQp {
    /// From [`Formulation::Sparse`] or [`Formulation::Partial`].
    Sparse(SparseQp),
    /// From [`Formulation::Condensed`].
    Dense(DenseQp),
}

impl BuiltQp {
    /// A view for solvers.
    pub fn as_ref(&self) -> QpRef<'_> {
        match self {
            BuiltQp::Sparse(s) => QpRef::Sparse(s),
            BuiltQp::Dense(d) => QpRef::Dense(d),
        }
    }
}

/// Builds QPs of one formulation, keeping patterns and cached matrices between calls.
pub struct Formulator {
    formulation: Formulation,
    condensed: condensed::Condensed,
    blocks: blocks::Blocks,
}

impl Formulator {
    /// A formulator (`Partial(0)` picks [`Formulation::default_block`] on first use).
    pub fn new(formulation: Formulation) -> Self {
        let block = match formulation {
            Formulation::Sparse => 1,
            Formulation::Partial(n) => n,
            Formulation::Condensed => usize::MAX,
        };
        Formulator { formulation, condensed: condensed::Condensed::new(), blocks: blocks::Blocks::new(block) }
    }

    /// The formulation.
    pub fn formulation(&self) -> Formulation {
        self.formulation
    }

    /// Whether the last condensed build reused S and P (only x_0, references or w changed).
    pub fn reused(&self) -> bool {
        self.formulation == Formulation::Condensed && self.condensed.reused
    }

    /// Validates and builds the QP; returns it with Φ and p.
    pub fn build(&mut self, pr: &MpcProblem) -> Result<(BuiltQp, Vec<f64>, usize), MpcError> {
        let (phi, p) = pr.validate()?;
        check_convexity(pr)?;
        let qp = match self.formulation {
            Formulation::Condensed => BuiltQp::Dense(self.condensed.build(pr, &phi, p)?),
            Formulation::Sparse => BuiltQp::Sparse(self.blocks.build(pr, &phi, p)?),
            Formulation::Partial(n) => {
                if n == 0 && self.blocks.block <= 1 {
                    self.blocks = blocks::Blocks::new(Formulation::default_block(pr.horizon, p));
                    self.formulation = Formulation::Partial(self.blocks.block);
                }
                BuiltQp::Sparse(self.blocks.build(pr, &phi, p)?)
            }
        };
        Ok((qp, phi, p))
    }
}

/// Rejects costs with negative curvature (a diagonal entry below zero): the QP would be
/// nonconvex. Positive semidefiniteness beyond the diagonal is left to the solver (which reports
/// an unbounded or failed solve).
fn check_convexity(pr: &MpcProblem) -> Result<(), MpcError> {
    let c = &pr.cost;
    let (nx, nu) = (pr.dynamics.nx, pr.dynamics.nu);
    for (name, m, n) in [("state", &c.hxx, nx), ("terminal", &c.ht, nx), ("input", &c.huu, nu)] {
        if let Some(i) = (0..n).find(|&i| m[i * n + i] < 0.0) {
            return Err(MpcError::NotConvex(format!("the {name} weight of component {i} is negative")));
        }
    }
    Ok(())
}

/// Formulates and solves one problem.
pub fn solve(
    pr: &MpcProblem,
    formulator: &mut Formulator,
    solver: &mut dyn QpSolver,
    warm: Option<&[f64]>,
) -> Result<MpcSolution, MpcError> {
    let t0 = Instant::now();
    let (qp, phi, p) = formulator.build(pr)?;
    let assembly_time_s = t0.elapsed().as_secs_f64();
    let nz = p * pr.dynamics.nu;
    let warm_z = warm.filter(|w| w.len() == nz).map(|w| {
        let mut z = vec![0.0; qp.as_ref().n()];
        z[..nz].copy_from_slice(w);
        z
    });
    if !solver.supports(qp.as_ref()) {
        return Err(MpcError::Setting(format!(
            "the {} solver cannot solve the {} formulation of this problem (it takes dense QPs with bounds on the knots \
             only); use clarabel",
            solver.name(),
            formulator.formulation()
        )));
    }
    let sol = solver.solve(qp.as_ref(), warm_z.as_deref());
    let kkt_residual = if sol.status.is_solved() { qp.as_ref().kkt_residual(&sol.z, &sol.y) } else { f64::NAN };
    let knots: Vec<f64> = sol.z.iter().take(nz).copied().collect();
    let (states, plan) = if knots.len() == nz && knots.iter().all(|v| v.is_finite()) {
        pr.rollout(&phi, &knots)
    } else {
        (Vec::new(), Vec::new())
    };
    let objective = if sol.status.is_solved() { sol.objective } else { f64::NAN };
    Ok(MpcSolution {
        status: sol.status.clone(),
        knots,
        plan,
        states,
        objective,
        assembly_time_s,
        solve_time_s: sol.solve_time_s,
        iterations: sol.iterations,
        kkt_residual,
        qp: sol,
    })
}
