//! Integration tests of the expression printers (`ocp_cas::print`) and the SymPy reader
//! (`ocp_cas::parse`): exact output per language for hand-picked expressions, printing of very
//! deep expressions, the SymPy print → parse round trip on random expressions, and the reader's
//! behavior on malformed and random input.

mod deep;
mod outputs;
mod reader;
mod round_trip;

use ocp_cas::parse::parse_sympy;
use ocp_cas::{Context, ExprId};

/// A context with the symbols `x`, `y`, `z` created first (ids 0, 1, 2), so that operand order
/// in the output is fixed.
pub(crate) fn ctx_xyz() -> (Context, [ExprId; 3]) {
    let mut c = Context::new();
    let v = [c.symbol("x"), c.symbol("y"), c.symbol("z")];
    (c, v)
}

pub(crate) fn parse(c: &mut Context, s: &str) -> ExprId {
    parse_sympy(c, s).unwrap_or_else(|e| panic!("{s:?}: {e}"))
}

/// Equal to a relative 1e-12 (or both NaN, or both below 1e-300 apart: subnormal rounding).
pub(crate) fn close(a: f64, b: f64) -> bool {
    (a.is_nan() && b.is_nan()) || a == b || (a - b).abs() <= (1e-12 * a.abs().max(b.abs())).max(1e-300)
}
