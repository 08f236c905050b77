//! Convex quadratic programs and the solvers behind one trait.
//!
//! Every QP here has the form
//!
//! ```text
//! minimize ½ zᵀ P z + qᵀ z + c   subject to   lo ≤ z ≤ hi,   glo ≤ G z ≤ ghi,   E z = e
//! ```
//!
//! stored either sparse ([`SparseQp`]: CSC matrices with a pattern fixed when the formulation is
//! built, so solvers can update values in place between control steps) or dense ([`DenseQp`]:
//! the condensed formulations). Bounds may be infinite; equal bounds are allowed. Each constraint
//! row carries a [`RowLabel`] so an infeasible problem can be reported by stage and constraint.
//!
//! Solvers ([`QpSolver`]): [`ClarabelSolver`] (interior point, any QP here), [`BoxQpSolver`]
//! (dense, active set with Cholesky updates, only simple bounds — the knot-parameterized
//! condensed QP with input bounds) and [`AutoSolver`] (the box solver where it applies and
//! finishes, Clarabel otherwise).
//!
//! The bare box QP `min ½ xᵀ H x + gᵀ x, lo ≤ x ≤ hi` has its own small interface, [`BoxQp`]
//! (the solution with its free set and a solve with `H_ff`), implemented by [`BoxQpSolver`] and
//! by [`ProjectedNewton`], the DDP backward pass's solver; [`BoxQp`] says which is right when.

#![allow(clippy::needless_range_loop)] // index loops read like the formulas

mod active_set;
mod auto;
mod boxqp;
mod clarabel;
mod csc;
mod projected_newton;
mod solver;
mod storage;

pub use active_set::BoxQpSolver;
pub use auto::{solver_by_name, solver_with, AutoSolver, SOLVER_NAMES};
pub use boxqp::{BoxQp, BoxQpError, BoxQpInfo};
pub use clarabel::ClarabelSolver;
pub use csc::Csc;
pub use projected_newton::ProjectedNewton;
pub use solver::{QpSolution, QpSolver, QpStatus, SolverOptions};
pub use storage::{DenseQp, QpRef, RowLabel, SparseQp};
