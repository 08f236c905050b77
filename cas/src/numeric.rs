//! Scalar semantics shared by every evaluator (the DAG evaluator, the Tape interpreter, constant
//! folding) and by generated code: `f64` entry points to the runtime's functions
//! (`ocp_runtime::rt`, the one definition), so that all of them round identically.

use crate::functions::{CmpOp, Fn1, Fn2};
use ocp_runtime::rt::{self, Real};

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

/// A unary function on any [`Real`] (the CAS's semantics).
#[inline(always)]
pub fn fn1<R: Real>(f: Fn1, x: R) -> R {
    match f {
        Fn1::Sin => x.sin(),
        Fn1::Cos => x.cos(),
        Fn1::Tan => x.tan(),
        Fn1::Exp => x.exp(),
        Fn1::Log => x.ln(),
        Fn1::Abs => x.abs(),
        Fn1::Sign => rt::sign(x),
    }
}

/// A binary function on any [`Real`].
#[inline(always)]
pub fn fn2<R: Real>(f: Fn2, a: R, b: R) -> R {
    match f {
        Fn2::Atan2 => a.atan2(b),
        Fn2::Min => rt::min(a, b),
        Fn2::Max => rt::max(a, b),
    }
}

/// A comparison as 1 or 0 on any [`Real`].
#[inline(always)]
pub fn cmp<R: Real>(c: CmpOp, a: R, b: R) -> R {
    match c {
        CmpOp::Lt => rt::lt(a, b),
        CmpOp::Le => rt::le(a, b),
        CmpOp::Gt => rt::gt(a, b),
        CmpOp::Ge => rt::ge(a, b),
        CmpOp::Eq => rt::eq(a, b),
        CmpOp::Ne => rt::ne(a, b),
    }
}
