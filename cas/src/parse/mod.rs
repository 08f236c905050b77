//! Reader of SymPy syntax: [`parse_sympy`] turns text such as `sin(x)**2 + Rational(1, 3)*y`
//! into an expression, built through the canonicalizing builders of [`Context`].
//!
//! It reads everything [`crate::print::sympy`] prints, and ordinary SymPy input:
//!
//! * integers of any size (beyond `i128` they become the nearest float), decimals and exponents
//!   (`1.5`, `.5`, `2.`, `1e-3`, `1_000`) as floats;
//! * `+ - * / **` (and `^`, which `sympify` also reads as a power), unary `+`/`-`, parentheses,
//!   with Python's precedence: `-x**2` is `-(x**2)` and `2**-x` is `2**(-x)`;
//! * relations `<`, `<=`, `>`, `>=`, and `Eq(a, b)`, `Ne(a, b)`, `Lt`, `Le`, `Gt`, `Ge`; a bare
//!   `==` / `!=` is read as `Eq` / `Ne` (Python itself would compare structure instead);
//!   chained relations (`a < b < c`) are rejected;
//! * functions `sin`, `cos`, `tan`, `exp`, `log` (also `log(x, b)` = `log(x)/log(b)`), `ln`,
//!   `sqrt`, `Abs` (and `abs`), `sign`, `atan2(y, x)`, `Min`/`Max` with one or more arguments,
//!   `stumpff(n, s)` for an integer `0 ≤ n ≤` [`STUMPFF_ORDER_LIMIT`], `Add(..)`,
//!   `Mul(..)`, `Pow(a, b)`;
//! * numbers `Rational(p, q)` (exact: float arguments are converted exactly, as SymPy does;
//!   also `Rational('p/q')`), `Integer(n)` (truncating), `Float(x)` / `Float('1.5')` (a second,
//!   precision argument is ignored: floats are `f64`);
//! * `Piecewise((v1, c1), (v2, c2), …, (vn, True))` as nested selects; a missing final `True`
//!   pair leaves NaN where no condition holds, `False` pairs are dropped. Two forms are read as
//!   [`crate::print::sympy`] writes them: `Piecewise((1, rel), (0, True))` for a relation `rel`
//!   is the relation itself (a comparison is already 1 or 0; this rule comes first), and a
//!   condition `Ne(c, 0)` is the condition `c` (the CAS's select tests `c ≠ 0`);
//! * constants `pi` and `E` as the floats `π` and `e` (the CAS has no exact transcendental
//!   constants), `oo` as +∞, `nan` as NaN, `True`/`False` as 1/0; `I` and `zoo` are errors;
//! * `Symbol('name')` (any name, with Python string escapes) and bare identifiers (Unicode
//!   letters allowed) as symbols via [`Context::symbol`]. A known function name used without a
//!   call is an error.
//!
//! Sums and products are canonicalized once over all their operands as written (`2*(x + y)*z`
//! keeps `x + y` as a factor), and a parenthesized product used as a divisor is inverted factor
//! by factor (`x/(2*(y + z))` is `x·(1/2)·(y + z)^-1`, not `x/(2y + 2z)`), so that printed
//! products read back as the same nodes.
//!
//! Keyword arguments, `S(...)`, attribute access and other Python syntax are rejected. The
//! reader is iterative (an operator-precedence parser with explicit stacks), so nesting depth is
//! limited only by memory, and it returns an error, never panics, on any input.

mod calls;
mod error;
mod lex;
mod parser;

pub use calls::STUMPFF_ORDER_LIMIT;
pub use error::ParseError;

use crate::expr::{Context, ExprId};
use parser::Parser;

/// Parses SymPy syntax into an expression of `ctx` (see the [module docs](self) for what is
/// accepted). Identifiers become symbols of `ctx`; the result is canonical.
///
/// # Errors
///
/// A [`ParseError`] pointing at the first offending token when `text` is not an accepted
/// expression. Nodes built before the error stay in `ctx` (harmless: the arena only grows).
///
/// ```
/// use ocp_cas::{parse::parse_sympy, print, Context};
/// let mut ctx = Context::new();
/// let e = parse_sympy(&mut ctx, "x**2/3 - Piecewise((x, x < 0), (0, True))").unwrap();
/// assert_eq!(print::sympy(&ctx, e), "x**2/3 - Piecewise((x, x < 0), (0, True))");
/// let err = parse_sympy(&mut ctx, "sin(x").unwrap_err();
/// assert_eq!(err.to_string(), "1:1: unclosed '(' of sin(");
/// ```
pub fn parse_sympy(ctx: &mut Context, text: &str) -> Result<ExprId, ParseError> {
    // No catch_unwind: the never-panics property tests must see a panic if one ever happens.
    Parser::new(ctx, text).run()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn error_positions() {
        let mut c = Context::new();
        let e = parse_sympy(&mut c, "x +\n  * y").unwrap_err();
        assert_eq!((e.offset, e.line, e.column), (6, 2, 3));
        assert_eq!(e.to_string(), format!("2:3: {}", e.message));
    }
}
