//! Scalar semantics shared by every evaluator (the DAG evaluator, the Tape interpreter, constant
//! folding) and by generated code: `f64` entry points to the runtime's functions
//! (`ocp_runtime::rt`, the one definition), so that all of them round identically.

use crate::expr::{Fn1, Fn2};
use ocp_runtime::rt;

/// `b^e` as the CAS means it: integer exponents up to 64 by [`powi`], `1/2` as `sqrt`, `-1/2` as
/// `1/sqrt`, other exponents by `powf`.
#[inline]
pub fn pow(b: f64, e: f64) -> f64 {
    rt::pow(b, e)
}

/// Integer power. Small exponents are spelled out so that every back end can reproduce the
/// rounding exactly (the generated code uses the same sequence).
#[inline]
pub fn powi(b: f64, n: i32) -> f64 {
    rt::powi(b, n)
}

/// Applies a unary function.
#[inline]
pub fn fn1(f: Fn1, x: f64) -> f64 {
    crate::tape_eval::fn1(f, x)
}

/// Applies a binary function.
#[inline]
pub fn fn2(f: Fn2, a: f64, b: f64) -> f64 {
    crate::tape_eval::fn2(f, a, b)
}
