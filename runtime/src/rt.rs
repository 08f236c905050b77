//! What generated Rust calls (`use ocp_runtime::rt::{self, Real}`): the scalar functions of
//! [`crate::real`] and the few helpers of a generated kernel's entry point (fixed-size views of
//! argument slices, the errors for wrong lengths, the assembly of ẋ from `dynamics_terms`).

use crate::error::ModelError;
use crate::linalg::{cholesky_in_place, cholesky_solve};
pub use crate::real::*;
use alloc::string::{String, ToString};
use alloc::vec::Vec;

/// `ẋ = [q̇, M⁻¹ b, ṙ]` from the outputs of a `dynamics_terms` kernel (M is overwritten by its
/// Cholesky factor, b by q̈): the assembly generated mechanical models use, with the one Cholesky
/// of [`crate::linalg`].
#[inline(always)]
pub fn assemble_xdot<R: Real>(
    x: &[R],
    m: &mut [R],
    b: &mut [R],
    rates: &[R],
    xdot: &mut [R],
) -> Result<(), ModelError> {
    let n = b.len();
    cholesky_in_place(m, n).map_err(|e| ModelError::MassMatrixNotPositiveDefinite { pivot: e.pivot })?;
    cholesky_solve(m, n, b);
    if x.len() != xdot.len() || xdot.len() != 2 * n + rates.len() {
        return Err(ModelError::dimension("xdot", 2 * n + rates.len(), xdot.len()));
    }
    let (qd, rest) = xdot.split_at_mut(n);
    let (qdd, rdot) = rest.split_at_mut(n);
    qd.copy_from_slice(&x[n..2 * n]);
    qdd.copy_from_slice(b);
    rdot.copy_from_slice(rates);
    Ok(())
}

/// Owned copies of static names (for `ModelInfo` of generated models).
pub fn strings(names: &[&str]) -> Vec<String> {
    names.iter().map(|s| s.to_string()).collect()
}

/// `s` as a fixed-size array, or a dimension error naming `what`.
#[inline]
pub fn array<'a, R: Real, const N: usize>(what: &str, s: &'a [R]) -> Result<&'a [R; N], ModelError> {
    s.try_into().map_err(|_| ModelError::Dimension { what: what.to_string(), expected: N, got: s.len() })
}

/// `s` as a fixed-size mutable array, or a dimension error naming `what`.
#[inline]
pub fn array_mut<'a, R: Real, const N: usize>(what: &str, s: &'a mut [R]) -> Result<&'a mut [R; N], ModelError> {
    let got = s.len();
    s.try_into().map_err(|_| ModelError::Dimension { what: what.to_string(), expected: N, got })
}

/// The error for a wrong number of argument groups.
pub fn arity(got: usize, expected: usize) -> ModelError {
    ModelError::Dimension { what: "argument groups".to_string(), expected, got }
}
