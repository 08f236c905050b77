//! The box-QP interface [`BoxQp`] of the crate's two box-constrained QP solvers (see the trait for
//! which is the right one when), with its result and error types.

use std::fmt;

/// A solver of the box-constrained QP
///
/// ```text
/// min ½ xᵀ H x + gᵀ x   subject to   lo ≤ x ≤ hi
/// ```
///
/// (H symmetric `n × n`, so row- and column-major storage are the same; bounds may be infinite)
/// that also gives the free set at the solution and solves with `H` restricted to it — what the
/// control-limited DDP backward pass needs for its feedback gains `K_f = −H_ff⁻¹ Q_ux,f`.
///
/// The two implementations are different methods and round differently, so each caller keeps
/// the one it was written and validated for and chooses it by type:
///
/// * [`ProjectedNewton`](super::ProjectedNewton) (the DDP's backward pass): projected Newton
///   with an Armijo line search, allocation-free once sized, the factor of `H_ff` recomputed
///   every iteration. Right for many tiny QPs (`n` = inputs, one per stage and iteration), warm
///   started from the last solution at that stage; `H` need only be positive definite on the
///   free subspace; at most 100 iterations.
/// * [`BoxQpSolver`](super::BoxQpSolver) (the linear MPC's, mostly used through
///   [`QpSolver`](super::QpSolver) on condensed QPs with knot bounds only): a few primal-dual
///   active-set iterations, then a primal active-set method whose Cholesky factor of `P_FF` is
///   updated (append, Givens delete) in O(n²) per change of the active set. Right for one larger
///   QP per control step (`n` = knots × inputs, tens to hundreds), warm started from the last
///   active set, and where multipliers, a status and a KKT residual are wanted (its
///   [`QpSolver`](super::QpSolver) answer); it allocates per solve and needs `H` positive
///   definite on every free set it visits; at most `20 n + 100` iterations.
///
/// Both solve the problem to about the same tolerance (`tests/box_qp.rs` checks them against each
/// other and against enumeration of the active sets), but not bit for bit: swapping one for the
/// other changes results in the last digits.
pub trait BoxQp {
    /// Solves the QP for the symmetric `n × n` matrix `h` (either storage order), `g`, and bounds
    /// `lo ≤ hi` (±∞ allowed), from the warm start in `x` (`n` values, made finite and clamped
    /// into the box first); `x` becomes the solution. The solver may keep state (an active set)
    /// for the next call.
    fn solve_box(
        &mut self,
        h: &[f64],
        g: &[f64],
        lo: &[f64],
        hi: &[f64],
        x: &mut [f64],
    ) -> Result<BoxQpInfo, BoxQpError>;

    /// The variables not held at a bound at the last solution, in the order [`BoxQp::solve_free`]
    /// uses.
    fn free_indices(&self) -> &[usize];

    /// `rhs ← H_ff⁻¹ rhs` with `H` restricted to [`BoxQp::free_indices`] of the last solution
    /// (`rhs` has one value per free variable, in that order).
    fn solve_free(&self, rhs: &mut [f64]);
}

/// What a box-QP solve did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BoxQpInfo {
    /// Iterations of the method.
    pub iterations: usize,
    /// Whether it stopped at its optimality test rather than at its iteration limit.
    pub converged: bool,
}

/// Why a box QP was not solved.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BoxQpError {
    /// `H` restricted to the free variables is not positive definite (or, for the active-set
    /// method, too ill-conditioned).
    NotPositiveDefinite,
    /// `H` or `g` has a NaN or infinite entry (checked by [`BoxQpSolver`](super::BoxQpSolver)).
    NotFinite,
    /// The bounds of this variable are NaN or `lo > hi` (checked by [`BoxQpSolver`](super::BoxQpSolver)).
    EmptyBounds(usize),
}

impl fmt::Display for BoxQpError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            BoxQpError::NotPositiveDefinite => f.write_str("H is not positive definite on the free variables"),
            BoxQpError::NotFinite => f.write_str("the box QP's data contain NaN or infinite values"),
            BoxQpError::EmptyBounds(i) => write!(f, "the bounds of variable {i} are empty or NaN"),
        }
    }
}

impl std::error::Error for BoxQpError {}
