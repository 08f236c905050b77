//! Constant evaluation: numbers, integer counts, bounds and loop ranges, each checked (finite,
//! integral, in range) with a diagnostic where it is not.

use super::scope::{Elab, Mode};
use super::value::{self, Shape, Value};
use crate::ast::{self, Span};
use crate::diag::Diagnostic;

/// Largest length of a vector, horizon or count (generated models beyond this are a mistake
/// rather than a model).
pub(crate) const MAX_COUNT: usize = 100_000;

impl<'a> Elab<'a> {
    /// Checks that every element is a number.
    pub(crate) fn require_numbers(&mut self, v: Value, span: Span, what: &str) -> Option<Value> {
        if let Some(xs) = v.numbers(&self.ctx) {
            if let Some(x) = xs.iter().find(|x| !x.is_finite()) {
                self.error(Diagnostic::error(format!("{what} is not finite ({x})"), span, "not a finite number"));
                return None;
            }
            Some(v)
        } else {
            self.error(Diagnostic::error(format!("{what} must be a constant"), span, "not constant"));
            None
        }
    }

    /// Evaluates a constant scalar.
    pub(crate) fn const_f64(&mut self, e: &'a ast::Expr, what: &str) -> Option<f64> {
        let v = self.eval(e, Mode::Const)?;
        match v {
            Value::Scalar(x) => match value::constant_value(&self.ctx, x) {
                Some(v) if !v.is_finite() => {
                    self.error(Diagnostic::error(format!("{what} is not finite ({v})"), e.span, "not a finite number"));
                    None
                }
                Some(v) => Some(v),
                None => {
                    self.error(Diagnostic::error(format!("{what} must be a constant"), e.span, "not constant"));
                    None
                }
            },
            other => {
                self.error(Diagnostic::error(
                    format!("{what} must be a scalar, found {}", other.shape()),
                    e.span,
                    "not a scalar",
                ));
                None
            }
        }
    }

    /// Evaluates a constant non-negative integer.
    pub(crate) fn const_count(&mut self, e: &'a ast::Expr, what: &str, min: i64) -> Option<usize> {
        self.const_count_in(e, what, min, MAX_COUNT)
    }

    /// A constant integer in `min..=max`.
    pub(crate) fn const_count_in(&mut self, e: &'a ast::Expr, what: &str, min: i64, max: usize) -> Option<usize> {
        let x = self.const_f64(e, what)?;
        if x.fract() != 0.0 || !x.is_finite() {
            self.error(Diagnostic::error(format!("{what} must be an integer, found {x}"), e.span, "not an integer"));
            return None;
        }
        if x < min as f64 {
            self.error(Diagnostic::error(
                format!("{what} must be at least {min}, found {x}"),
                e.span,
                format!("must be ≥ {min}"),
            ));
            return None;
        }
        if x > max as f64 {
            self.error(Diagnostic::error(
                format!("{what} must be at most {max}, found {x}"),
                e.span,
                format!("must be ≤ {max}"),
            ));
            return None;
        }
        Some(x as usize)
    }

    /// Bounds `[lo, hi]` for `n` scalars (scalar bounds apply to every element).
    pub(crate) fn bounds(
        &mut self,
        b: Option<&'a (ast::Expr, ast::Expr)>,
        n: usize,
        span: Span,
        note: &str,
    ) -> Option<Vec<(f64, f64)>> {
        let Some((lo, hi)) = b else { return Some(vec![(f64::NEG_INFINITY, f64::INFINITY); n]) };
        let l = self.const_values(lo, n)?;
        let h = self.const_values(hi, n)?;
        let mut out = Vec::with_capacity(n);
        for (i, (a, b)) in l.into_iter().zip(h).enumerate() {
            if let Some((x, e)) = [(a, lo), (b, hi)].into_iter().find(|(x, _)| !x.is_finite()) {
                let which = if n > 1 { format!(" (element {i})") } else { String::new() };
                self.error(
                    Diagnostic::error(format!("bound {x} is not a finite number{which}"), e.span, "not finite")
                        .with_note(span, note.to_string())
                        .with_help("leave a side unbounded by writing no bounds, or give a finite number"),
                );
                return None;
            }
            if a > b {
                let which = if n > 1 { format!(" (element {i})") } else { String::new() };
                self.error(
                    Diagnostic::error(
                        format!("lower bound {a} is above upper bound {b}{which}"),
                        lo.span.to(hi.span),
                        "empty interval",
                    )
                    .with_note(span, note.to_string())
                    .with_help("write bounds as [lower, upper]"),
                );
                return None;
            }
            out.push((a, b));
        }
        Some(out)
    }

    /// A constant scalar (broadcast) or vector of length `n`.
    pub(crate) fn const_values(&mut self, e: &'a ast::Expr, n: usize) -> Option<Vec<f64>> {
        let v = self.eval(e, Mode::Const)?;
        let Some(nums) = v.numbers(&self.ctx) else {
            self.error(Diagnostic::error("bounds must be constants", e.span, "not constant"));
            return None;
        };
        match v.shape() {
            Shape::Scalar => Some(vec![nums[0]; n]),
            Shape::Vector(m) if m == n => Some(nums),
            s => {
                self.error(Diagnostic::error(
                    format!("expected a scalar or a vector of length {n}, found {s}"),
                    e.span,
                    "wrong shape",
                ));
                None
            }
        }
    }

    /// The integer values of a loop range (at most 10,000).
    pub(crate) fn loop_range(&mut self, lo: &'a ast::Expr, hi: &'a ast::Expr, inclusive: bool) -> Option<Vec<i64>> {
        let a = self.const_f64(lo, "a loop bound")?;
        let b = self.const_f64(hi, "a loop bound")?;
        if a.fract() != 0.0 || b.fract() != 0.0 {
            self.error(Diagnostic::error("loop bounds must be integers", lo.span.to(hi.span), "not integers"));
            return None;
        }
        let end = b + if inclusive { 1.0 } else { 0.0 };
        if end - a > 10_000.0 || a.abs() > 1e9 || end.abs() > 1e9 {
            self.error(Diagnostic::error(
                "a loop may run at most 10,000 times",
                lo.span.to(hi.span),
                "too many iterations",
            ));
            return None;
        }
        Some((a as i64..end as i64).collect())
    }
}
