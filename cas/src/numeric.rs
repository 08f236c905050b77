//! Scalar semantics shared by every evaluator (the DAG evaluator, the Tape interpreter, constant
//! folding), so that all of them round identically.

use crate::functions::{Fn1, Fn2};

/// `b^e` as the CAS means it: integer exponents by repeated multiplication (`powi`), `1/2` as
/// `sqrt`, `-1/2` as `1/sqrt`, other exponents by `powf`.
pub fn pow(b: f64, e: f64) -> f64 {
    if e == e.trunc() && e.abs() <= 64.0 {
        powi(b, e as i32)
    } else if e == 0.5 {
        b.sqrt()
    } else if e == -0.5 {
        1.0 / b.sqrt()
    } else {
        b.powf(e)
    }
}

/// Integer power. Small exponents are spelled out so that every back end can reproduce the
/// rounding exactly (the generated code uses the same sequence).
pub fn powi(b: f64, n: i32) -> f64 {
    match n {
        0 => 1.0,
        1 => b,
        2 => b * b,
        -1 => 1.0 / b,
        -2 => 1.0 / (b * b),
        _ => b.powi(n),
    }
}

/// Applies a unary function.
pub fn fn1(f: Fn1, x: f64) -> f64 {
    match f {
        Fn1::Sin => x.sin(),
        Fn1::Cos => x.cos(),
        Fn1::Tan => x.tan(),
        Fn1::Exp => x.exp(),
        Fn1::Log => x.ln(),
        Fn1::Abs => x.abs(),
        Fn1::Sign => {
            if x > 0.0 {
                1.0
            } else if x < 0.0 {
                -1.0
            } else if x == 0.0 {
                0.0
            } else {
                f64::NAN
            }
        }
    }
}

/// Applies a binary function.
pub fn fn2(f: Fn2, a: f64, b: f64) -> f64 {
    match f {
        Fn2::Atan2 => a.atan2(b),
        Fn2::Min => {
            if a.is_nan() || b.is_nan() {
                f64::NAN
            } else {
                a.min(b)
            }
        }
        Fn2::Max => {
            if a.is_nan() || b.is_nan() {
                f64::NAN
            } else {
                a.max(b)
            }
        }
    }
}
