//! Printers: one expression as Rust, C, WGSL, LaTeX or SymPy source text.
//!
//! Every printer takes a [`Context`] and an [`ExprId`] and returns a `String`; the `*_with`
//! variants take a naming hook `&dyn Fn(SymId) -> String` whose result is pasted verbatim for
//! each symbol (so a code generator can map symbols to `x[3]`, `p.q1`, …). The hook's text
//! should be a primary expression in the target language; it is never parenthesized.
//!
//! | function | language | numbers are |
//! | --- | --- | --- |
//! | [`rust`] | Rust, `f64` | `f64` literals |
//! | [`c`] | C99, `double` (needs `<math.h>`) | `double` literals |
//! | [`wgsl`] | WGSL, `f32` | `f32` values as decimal literals |
//! | [`latex`] | LaTeX math mode | as written |
//! | [`sympy`] | text for `sympy.sympify` / `parse_expr` | exact |
//!
//! How each language writes each function and operator is one table per language,
//! [`Spelling`] ([`spelling`]), which the code emitters of `ocp-codegen` read too; the layout
//! below is the engine's, shared by all languages.
//!
//! # Output is a tree
//!
//! Expressions are DAGs, text is a tree: a subexpression used twice is printed twice, so the
//! output can be exponentially larger than the DAG. That is expected of expression-level
//! printing; whole-program code generation with common-subexpression elimination belongs to
//! `ocp-codegen`. The printers walk the expression with an explicit stack (never recursion), so
//! arbitrarily deep expressions print without overflowing the stack, in time linear in the
//! output.
//!
//! # Layout, shared by all languages
//!
//! * Parentheses are minimal by precedence: comparison < sum < product < unary minus < power <
//!   atom (calls, symbols, non-negative literals). Rust's `if` and C's `?:` bind loosest and are
//!   parenthesized whenever they are an operand.
//! * Sums print their numeric term last and terms with a negative coefficient as subtraction:
//!   `x - 2*y + 1`. Products print the coefficient first and factors with a negative numeric
//!   exponent as a division: `2*x*y/(z*w**2)`; `-1*x` prints as `-x`. Rational coefficients are
//!   split over the fraction (`2*x/3`) except in WGSL, where every number is one `f32` literal.
//! * A comparison is a number (1 or 0) in the CAS but a boolean in most languages. Used as a
//!   [`Node::Select`](crate::Node::Select) condition it prints as the bare relation; used as a number it becomes
//!   `if a < b { 1.0 } else { 0.0 }` (Rust), `a < b ? 1.0 : 0.0` (C) (both parenthesized as
//!   operands), `select(0.0, 1.0, a < b)` (WGSL), `Piecewise((1, a < b), (0, True))` (SymPy) or
//!   the Iverson bracket `\left[a < b\right]` (LaTeX). At the top level, the SymPy and LaTeX
//!   printers print the bare relation. A select condition that is not a comparison prints as
//!   `c != 0.0` (`Ne(c, 0)`, `c \neq 0`).
//! * Powers follow [`crate::numeric::pow`]: an integer exponent up to 64 in magnitude is an
//!   integer power, `1/2` is a square root, a negative exponent is a division (except on a zero
//!   base: `0^-2` stays a power).
//!
//! # Per language
//!
//! **Rust** ([`rust`]): method calls (`x.sin()`, `x.ln()`, `x.powi(3)`, `x.sqrt()`,
//! `x.powf(y)`, `y.atan2(x)`, `x.abs()`, `x.min(y)`); select is `if c { a } else { b }`.
//! Literals are `{:?}`-formatted `f64`s, which always carry a `.` or an exponent and read back
//! exactly (`1.0`, `0.1`, `1e-300`); a literal that is a method receiver gets an `_f64` suffix
//! (`2.0_f64.sqrt()`), because Rust cannot call methods on an untyped float. `sign` prints as a
//! block `{ let v: f64 = x; if v == 0.0 { 0.0 } else { v.signum() } }` (parenthesized as an
//! operand), since `f64::signum(0.0)` is 1 while the CAS's `sign(0)` is 0; `x` is printed once.
//! Stumpff functions call `ocp_cas::arc::stumpff(n, s)`. Infinities and NaN are `f64::INFINITY`
//! / `f64::NAN`.
//!
//! **C** ([`c`]): `sin`, `cos`, `tan`, `exp`, `log`, `sqrt`, `pow(x, 3)`, `fabs`, `atan2(y, x)`,
//! `fmin`, `fmax`; select is `c ? a : b`. `sign(x)` prints as
//! `x > 0.0 ? 1.0 : x < 0.0 ? -1.0 : x` (C99 has no sign function and no block expressions, so
//! `x` is printed three times). Stumpff functions call `ocp_stumpff(n, s)`, which the caller
//! must provide as `double ocp_stumpff(unsigned n, double s)`. Infinities and NaN are
//! `INFINITY` / `NAN`.
//!
//! **WGSL** ([`wgsl`]): built-ins `sin`, `cos`, `tan`, `exp`, `log`, `sqrt`, `abs`, `sign`,
//! `atan2`, `min`, `max`, `select(false_value, true_value, condition)`. WGSL's `pow` is undefined
//! for negative bases, so integer powers print as products up to the fourth power and as
//! `pow(abs(x), n)` (times `sign(x)` for odd `n`) beyond; `pow` is used as is only for
//! non-integer exponents. Numbers are rounded to `f32` (so `1e-300` prints as `0.0`) and printed
//! as the shortest decimal that reads back as that `f32` (`0.33333334`), without suffix. WGSL
//! has no infinity or NaN literals: they print as `bitcast<f32>(0x7f800000u)` /
//! `bitcast<f32>(0x7fc00000u)`. WGSL evaluates constant subexpressions when the shader is
//! created and rejects non-finite results, so an expression with such a constant (an infinity,
//! `sqrt(-1.0)`, `pow(0.0, -1.0)`) prints but does not validate. Stumpff functions call
//! `ocp_stumpff(nu, s)`, to be provided as `fn ocp_stumpff(n: u32, s: f32) -> f32`.
//!
//! Min and max in all three languages follow the language (`f64::min`, `fmin` and WGSL `min`
//! return the other operand or are unspecified when one is NaN), unlike [`crate::numeric`],
//! which propagates NaN.
//!
//! **LaTeX** ([`latex`]): `\frac{..}{..}`, `\sin\left(x\right)`, `e^{x}`, `x^{3}`, `\sqrt{x}`,
//! `\sqrt[3]{x}`, `\left|x\right|`, `\operatorname{sign}`, `\operatorname{atan2}`, `\min`, `\max`,
//! `c_{n}\left(s\right)` for Stumpff functions and a `cases` environment for select. Symbol
//! names are typeset by [`latex_symbol`]: `q_1` → `q_{1}`, `theta` → `\theta`, `x2` → `x_{2}`,
//! `vel` → `\mathrm{vel}`.
//!
//! **SymPy** ([`sympy`]): `**`, `sqrt`, `exp`, `log`, `sin`, `cos`, `tan`, `Abs`, `sign`,
//! `atan2`, `Min`, `Max`, relations `x < y` / `Eq(a, b)` / `Ne(a, b)`,
//! `Piecewise((a, c), (b, True))` for select (nested selects in the else branch flatten into
//! one `Piecewise`). Rationals print as `p/q` (`x**(1/3)`, `2*x/3`): `sympify` and `parse_expr`
//! read integer literals as SymPy `Integer`s, so `1/3` is the exact `Rational(1, 3)` (plain
//! Python `eval` would give a float; do not use it). Floats are `{:?}`-formatted, which Python
//! reads back to the same double; infinities and NaN are `oo`, `-oo` and `nan`. Symbols print
//! bare when the name is an ASCII Python identifier that SymPy would read as a new `Symbol`,
//! and as `Symbol('name')` otherwise (`Symbol('gamma')`, `Symbol('q[1]')`).
//! [`crate::parse::parse_sympy`] reads the output back to the same node, with three exceptions
//! that keep the value: `select(rel, 1, 0)` reads back as the comparison `rel`,
//! `select(c, 1, 0)` for a non-comparison `c` as `Ne(c, 0)`, and `select(Ne(c, 0), a, b)` as
//! `select(c, a, b)` (see there); NaN constants come back as a NaN with the canonical bits.
//!
//! Stumpff functions print as `stumpff(n, s)`. SymPy has no such function; define
//! `c_n(s) = Σ_k (−s)^k / (2k + n)!` before parsing, for example by its closed form (checked to
//! agree with [`crate::arc::stumpff`]):
//!
//! ```text
//! from sympy import sqrt, sin, cos, factorial, parse_expr
//! def stumpff(n, s):
//!     r = sqrt(s)                 # imaginary for s < 0, where cos/sin become cosh/sinh
//!     if n == 0: return cos(r)
//!     if n == 1: return sin(r) / r
//!     return (1 / factorial(n - 2) - stumpff(n - 2, s)) / s
//! e = parse_expr(text, local_dict={'stumpff': stumpff})
//! ```
//!
//! The closed form has a removable singularity at `s = 0` (`c_n(0) = 1/n!`): take
//! `limit(..., s, 0)` or a `series` there.
//!
//! To check printed text in SymPy by hand:
//! `python3 -c "import sympy, sys; print(sympy.sympify(sys.argv[1]))" 'x**(1/3) - 2*y/3'`.
//!
//! # Symbol names
//!
//! By default a symbol prints as [`identifier`] of its name: for Rust, C and WGSL, characters
//! other than ASCII letters, digits and `_` become `_`, a name that is empty, starts with a
//! digit, is all underscores or starts with a reserved prefix (`__`, C's `_X`) gets a `v`
//! prefix, and a keyword, reserved word or emitted built-in name (`fn`, `sin`, `select`) gets a
//! `_` suffix. Distinct names may map to the same identifier (`a.b`, `a_b`); use a `*_with`
//! hook where that matters.

mod c;
mod engine;
mod latex;
mod names;
mod rust;
pub mod spelling;
mod sympy;
mod wgsl;

pub use latex::latex_symbol;
pub use spelling::{Form, Functions, Lang, Spelling};

use crate::expr::{Context, ExprId, SymId};
use engine::{render, Names};
use names::code_identifier;

/// `e` as an `f64` Rust expression, symbols named by [`identifier`].
pub fn rust(ctx: &Context, e: ExprId) -> String {
    print(ctx, e, Lang::Rust)
}

/// `e` as an `f64` Rust expression, each symbol printed as `names(symbol)`.
pub fn rust_with(ctx: &Context, e: ExprId, names: &dyn Fn(SymId) -> String) -> String {
    print_with(ctx, e, Lang::Rust, names)
}

/// `e` as a C99 `double` expression, symbols named by [`identifier`].
pub fn c(ctx: &Context, e: ExprId) -> String {
    print(ctx, e, Lang::C)
}

/// `e` as a C99 `double` expression, each symbol printed as `names(symbol)`.
pub fn c_with(ctx: &Context, e: ExprId, names: &dyn Fn(SymId) -> String) -> String {
    print_with(ctx, e, Lang::C, names)
}

/// `e` as a WGSL `f32` expression, symbols named by [`identifier`].
pub fn wgsl(ctx: &Context, e: ExprId) -> String {
    print(ctx, e, Lang::Wgsl)
}

/// `e` as a WGSL `f32` expression, each symbol printed as `names(symbol)`.
pub fn wgsl_with(ctx: &Context, e: ExprId, names: &dyn Fn(SymId) -> String) -> String {
    print_with(ctx, e, Lang::Wgsl, names)
}

/// `e` as LaTeX (math mode), symbols typeset by [`latex_symbol`].
pub fn latex(ctx: &Context, e: ExprId) -> String {
    print(ctx, e, Lang::Latex)
}

/// `e` as LaTeX (math mode), each symbol printed as `names(symbol)`.
pub fn latex_with(ctx: &Context, e: ExprId, names: &dyn Fn(SymId) -> String) -> String {
    print_with(ctx, e, Lang::Latex, names)
}

/// `e` as SymPy input text, read back exactly by [`crate::parse::parse_sympy`].
pub fn sympy(ctx: &Context, e: ExprId) -> String {
    print(ctx, e, Lang::Sympy)
}

/// `e` as SymPy input text, each symbol printed as `names(symbol)`.
pub fn sympy_with(ctx: &Context, e: ExprId, names: &dyn Fn(SymId) -> String) -> String {
    print_with(ctx, e, Lang::Sympy, names)
}

/// `e` in `lang`, symbols named by [`identifier`].
pub fn print(ctx: &Context, e: ExprId, lang: Lang) -> String {
    render_lang(ctx, e, lang, Names::Default(default_names(lang)))
}

/// `e` in `lang`, each symbol printed as `names(symbol)`.
pub fn print_with(ctx: &Context, e: ExprId, lang: Lang, names: &dyn Fn(SymId) -> String) -> String {
    render_lang(ctx, e, lang, Names::Custom(names))
}

/// The default spelling of a symbol named `name` in `lang`: a valid identifier that is not a
/// keyword (Rust, C, WGSL; see the module docs), [`latex_symbol`] (LaTeX), or the bare name
/// when SymPy reads it as a fresh symbol and `Symbol('name')` otherwise (SymPy).
pub fn identifier(name: &str, lang: Lang) -> String {
    default_names(lang)(name)
}

/// [`identifier`] in `lang`, as a function.
fn default_names(lang: Lang) -> fn(&str) -> String {
    match lang {
        Lang::Rust => |name| code_identifier(name, names::RUST, false),
        Lang::C => |name| code_identifier(name, names::C, true),
        Lang::Wgsl => |name| code_identifier(name, names::WGSL, true),
        Lang::Latex => latex_symbol,
        Lang::Sympy => sympy::symbol_text,
    }
}

fn render_lang(ctx: &Context, e: ExprId, lang: Lang, names: Names<'_>) -> String {
    match lang {
        Lang::Rust => render(&mut rust::Rust, ctx, e, names),
        Lang::C => render(&mut c::C, ctx, e, names),
        Lang::Wgsl => render(&mut wgsl::Wgsl, ctx, e, names),
        Lang::Latex => render(&mut latex::Latex, ctx, e, names),
        Lang::Sympy => render(&mut sympy::Sympy, ctx, e, names),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identifiers_are_sanitized() {
        assert_eq!(identifier("x", Lang::Rust), "x");
        assert_eq!(identifier("q.1", Lang::Rust), "q_1");
        assert_eq!(identifier("1x", Lang::C), "v1x");
        assert_eq!(identifier("", Lang::Wgsl), "v");
        assert_eq!(identifier("_", Lang::Rust), "v_");
        assert_eq!(identifier("__x", Lang::Wgsl), "v__x");
        assert_eq!(identifier("_X", Lang::C), "v_X");
        assert_eq!(identifier("_x", Lang::C), "_x");
        assert_eq!(identifier("fn", Lang::Rust), "fn_");
        assert_eq!(identifier("self", Lang::Rust), "self_");
        assert_eq!(identifier("double", Lang::C), "double_");
        assert_eq!(identifier("sin", Lang::C), "sin_");
        assert_eq!(identifier("select", Lang::Wgsl), "select_");
        assert_eq!(identifier("θ", Lang::Rust), "v_");
    }

    #[test]
    fn reserved_lists_are_sorted() {
        for list in [names::RUST, names::C, names::WGSL, names::SYMPY] {
            assert!(list.windows(2).all(|w| w[0] < w[1]), "unsorted near {:?}", list.first());
        }
    }

    #[test]
    fn symbols_never_take_the_name_of_a_function_the_printer_writes() {
        use crate::expr::{CmpOp, Fn1, Fn2};
        const CMP: [CmpOp; 6] = [CmpOp::Lt, CmpOp::Le, CmpOp::Gt, CmpOp::Ge, CmpOp::Eq, CmpOp::Ne];
        for (sp, reserved) in
            [(&spelling::C, names::C), (&spelling::WGSL, names::WGSL), (&spelling::SYMPY, names::SYMPY)]
        {
            let f = &sp.builtin;
            let forms = Fn1::ALL
                .iter()
                .map(|&g| f.fn1(g))
                .chain([Fn2::Atan2, Fn2::Min, Fn2::Max].map(|g| f.fn2(g)))
                .chain(CMP.map(|op| f.comparison(op)))
                .chain([f.sqrt, f.powi, f.pow, f.stumpff]);
            for form in forms {
                if let Form::Call(name) = form {
                    assert!(reserved.binary_search(&name).is_ok(), "{:?} does not reserve `{name}`", sp.lang);
                }
            }
        }
    }

    #[test]
    fn float_debug_format_always_marks_a_float() {
        for x in [1.0, 0.1, 1e15, 1e16, 1e17, 1e-7, 123456789.0, 1e300, 5e-324, f64::MAX, 2.5e-5] {
            let s = format!("{x:?}");
            assert!(s.contains('.') || s.contains('e'), "{s}");
            assert_eq!(s.parse::<f64>().unwrap(), x);
        }
    }
}
