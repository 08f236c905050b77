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
//!   [`Node::Select`] condition it prints as the bare relation; used as a number it becomes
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
mod latex;
mod names;
mod rust;
mod sympy;
mod wgsl;

pub use latex::latex_symbol;

use crate::expr::{CmpOp, Context, ExprId, Fn1, Fn2, Node, SymId};
use crate::num::{Num, Rational};
use std::ops::Neg as _;

/// A target language of the printers.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug)]
pub enum Lang {
    /// Rust, `f64` ([`rust`]).
    Rust,
    /// C99, `double` ([`c`]).
    C,
    /// WGSL, `f32` ([`wgsl`]).
    Wgsl,
    /// LaTeX math mode ([`latex`]).
    Latex,
    /// SymPy input ([`sympy`]).
    Sympy,
}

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
    render_lang(ctx, e, lang, Names::Default(lang))
}

/// `e` in `lang`, each symbol printed as `names(symbol)`.
pub fn print_with(ctx: &Context, e: ExprId, lang: Lang, names: &dyn Fn(SymId) -> String) -> String {
    render_lang(ctx, e, lang, Names::Custom(names))
}

/// The default spelling of a symbol named `name` in `lang`: a valid identifier that is not a
/// keyword (Rust, C, WGSL; see the module docs), [`latex_symbol`] (LaTeX), or the bare name
/// when SymPy reads it as a fresh symbol and `Symbol('name')` otherwise (SymPy).
pub fn identifier(name: &str, lang: Lang) -> String {
    match lang {
        Lang::Rust => code_identifier(name, names::RUST, false),
        Lang::C => code_identifier(name, names::C, true),
        Lang::Wgsl => code_identifier(name, names::WGSL, true),
        Lang::Latex => latex_symbol(name),
        Lang::Sympy => sympy::symbol_text(name),
    }
}

/// Sanitizes `name` to an ASCII identifier avoiding `reserved` (sorted). `strict_underscore`
/// also avoids the `__` prefix (WGSL, C) and `_` + capital (C).
fn code_identifier(name: &str, reserved: &[&str], strict_underscore: bool) -> String {
    let mut s: String = name.chars().map(|ch| if ch.is_ascii_alphanumeric() || ch == '_' { ch } else { '_' }).collect();
    let bytes = s.as_bytes();
    let needs_prefix = bytes.is_empty()
        || bytes[0].is_ascii_digit()
        || bytes.iter().all(|&b| b == b'_')
        || (strict_underscore
            && bytes[0] == b'_'
            && bytes.get(1).is_some_and(|b| *b == b'_' || b.is_ascii_uppercase()));
    if needs_prefix {
        s.insert(0, 'v');
    }
    if reserved.binary_search(&s.as_str()).is_ok() {
        s.push('_');
    }
    s
}

fn render_lang(ctx: &Context, e: ExprId, lang: Lang, names: Names<'_>) -> String {
    let names = NameCache::new(names);
    match lang {
        Lang::Rust => render(&mut rust::Rust { names }, ctx, e),
        Lang::C => render(&mut c::C { names }, ctx, e),
        Lang::Wgsl => render(&mut wgsl::Wgsl { names }, ctx, e),
        Lang::Latex => render(&mut latex::Latex { names }, ctx, e),
        Lang::Sympy => render(&mut sympy::Sympy { names }, ctx, e),
    }
}

// ---------------------------------------------------------------------------------------------
// The engine shared by all printers.
// ---------------------------------------------------------------------------------------------

/// How a symbol is spelled.
enum Names<'a> {
    Default(Lang),
    Custom(&'a dyn Fn(SymId) -> String),
}

/// Symbol spellings, computed once per symbol.
struct NameCache<'a> {
    names: Names<'a>,
    cache: Vec<Option<String>>,
}

impl<'a> NameCache<'a> {
    fn new(names: Names<'a>) -> NameCache<'a> {
        NameCache { names, cache: Vec::new() }
    }

    fn get(&mut self, ctx: &Context, s: SymId) -> String {
        let i = s.index();
        if i >= self.cache.len() {
            self.cache.resize(i + 1, None);
        }
        if let Some(t) = &self.cache[i] {
            return t.clone();
        }
        let t = match &self.names {
            Names::Default(lang) => identifier(ctx.symbol_name(s), *lang),
            Names::Custom(f) => f(s),
        };
        self.cache[i] = Some(t.clone());
        t
    }
}

/// Binding strength of printed text, loosest first. A child printed where at least `min` is
/// required gets parentheses when its own precedence is lower.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Debug)]
enum Prec {
    /// Rust `if`, C `?:`.
    Lowest,
    /// `a < b`.
    Cmp,
    /// `a + b`, `a - b`.
    Sum,
    /// `a * b`, `a / b`.
    Product,
    /// `-a`.
    Neg,
    /// `a ** b`, `a^{b}`.
    Power,
    /// Calls, symbols, non-negative literals, parenthesized forms.
    Atom,
}

/// What the context of a term expects.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Want {
    /// The whole expression: a comparison may print as a relation where the language lets a
    /// relation stand as a value (SymPy, LaTeX).
    Top,
    /// A number.
    Number,
    /// A boolean (a select condition).
    Bool,
}

/// The printing context of a term.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
struct Mode {
    want: Want,
    /// Rust only: the text must have type `f64` on its own (it is a method receiver), so float
    /// literals need an `_f64` suffix.
    typed: bool,
}

impl Mode {
    const TOP: Mode = Mode { want: Want::Top, typed: false };
    /// A function argument: a number whose type the callee fixes.
    const ARG: Mode = Mode { want: Want::Number, typed: false };
    /// A select condition.
    const COND: Mode = Mode { want: Want::Bool, typed: false };
    /// A Rust method receiver.
    const RECV: Mode = Mode { want: Want::Number, typed: true };

    /// An arithmetic operand of a term printed in this mode (keeps `typed`).
    fn num(self) -> Mode {
        Mode { want: Want::Number, typed: self.typed }
    }
}

/// Something to print: a node, or a piece of a node that has no id of its own.
#[derive(Clone, Copy, Debug)]
enum Term {
    /// An interned expression.
    Node(ExprId),
    /// A number.
    Num(Num),
    /// The `Mul` node `id` with its numeric coefficient replaced by `coeff` (non-negative or NaN;
    /// exact one means none): the magnitude of a negated product.
    MulAbs(ExprId, Num),
    /// `base ^ exp` for a positive numeric exponent (a denominator factor).
    PowNum(ExprId, Num),
}

/// An exponent: numeric or a node.
#[derive(Clone, Copy, Debug)]
enum Exp {
    Num(Num),
    Node(ExprId),
}

/// One element of printed output: fixed text, computed text, or a term still to expand.
enum Item {
    S(&'static str),
    T(String),
    E(Term, Prec, Mode),
}

/// The items a term expands to, in output order.
#[derive(Default)]
struct Out {
    items: Vec<Item>,
}

impl Out {
    fn s(&mut self, s: &'static str) {
        self.items.push(Item::S(s));
    }
    fn t(&mut self, s: String) {
        self.items.push(Item::T(s));
    }
    fn e(&mut self, t: Term, min: Prec, mode: Mode) {
        self.items.push(Item::E(t, min, mode));
    }
    fn node(&mut self, id: ExprId, min: Prec, mode: Mode) {
        self.e(Term::Node(id), min, mode);
    }
    /// A call: `open` (name and parenthesis), the arguments separated by `, `, then `)`.
    fn call(&mut self, open: &'static str, args: &[ExprId]) -> Prec {
        self.s(open);
        self.args(args)
    }
    /// Like [`Out::call`] with a computed opening (e.g. one that holds an order).
    fn call_t(&mut self, open: String, args: &[ExprId]) -> Prec {
        self.t(open);
        self.args(args)
    }
    fn args(&mut self, args: &[ExprId]) -> Prec {
        for (i, &a) in args.iter().enumerate() {
            if i > 0 {
                self.s(", ");
            }
            self.node(a, Prec::Lowest, Mode::ARG);
        }
        self.s(")");
        Prec::Atom
    }
    /// `a op b` for a relation, operands at sum precedence.
    fn infix(&mut self, a: ExprId, op: &'static str, b: ExprId) -> Prec {
        self.node(a, Prec::Sum, Mode::ARG);
        self.s(op);
        self.node(b, Prec::Sum, Mode::ARG);
        Prec::Cmp
    }
}

/// Numerator and denominator factors of a product (all with positive exponents).
struct Parts {
    num: Vec<Term>,
    den: Vec<Term>,
}

/// A language: how each kind of term expands. The shared skeleton ([`expand`]) handles signs,
/// sums, product decomposition and conditions, and calls these hooks for the rest.
trait Style {
    /// Split a rational coefficient `p/q` into numerator `p` and denominator `q`.
    fn split_rational(&self) -> bool {
        true
    }
    /// Opening and closing parentheses.
    fn parens(&self) -> (&'static str, &'static str) {
        ("(", ")")
    }
    /// Whether a top-level comparison prints as a relation rather than as a number.
    fn relation_at_top(&self) -> bool {
        false
    }
    /// Separator of product factors.
    fn times(&self) -> &'static str {
        " * "
    }
    /// Division operator.
    fn divide(&self) -> &'static str {
        " / "
    }
    /// Whether a factor `b^e` with numeric `e` goes to the denominator (as `b^-e`). Never
    /// asked for a zero base: `0^-2` stays a power (`1/0^2` would fold to `1/0`).
    fn in_denominator(&self, e: Num) -> bool {
        e.is_negative()
    }
    /// The mode for the operands of a sum or product printed in `mode`.
    fn operand_mode(&self, _ctx: &Context, _operands: &[Term], mode: Mode) -> Mode {
        mode.num()
    }
    /// A symbol's text.
    fn symbol(&mut self, ctx: &Context, s: SymId) -> String;
    /// A number that is not negative (or NaN); for [`Style::split_rational`] styles an integer
    /// or a float.
    fn literal(&mut self, n: Num, mode: Mode, out: &mut Out) -> Prec;
    /// `a / b` style product; the default joins factors with [`Style::times`] and
    /// [`Style::divide`].
    fn product(&mut self, ctx: &Context, parts: Parts, mode: Mode, out: &mut Out) -> Prec
    where
        Self: Sized,
    {
        generic_product(self, ctx, parts, mode, out)
    }
    /// `base ^ exp`. A numeric `exp` is positive or NaN here (negative ones print as divisions)
    /// unless `base` is zero.
    fn power(&mut self, ctx: &Context, base: ExprId, exp: Exp, mode: Mode, out: &mut Out) -> Prec;
    /// A unary function.
    fn fn1(&mut self, ctx: &Context, f: Fn1, a: ExprId, mode: Mode, out: &mut Out) -> Prec;
    /// A binary function.
    fn fn2(&mut self, ctx: &Context, f: Fn2, a: ExprId, b: ExprId, mode: Mode, out: &mut Out) -> Prec;
    /// The Stumpff function `c_n(s)`.
    fn stumpff(&mut self, ctx: &Context, n: u32, s: ExprId, mode: Mode, out: &mut Out) -> Prec;
    /// A comparison as a boolean.
    fn relation(&mut self, ctx: &Context, op: CmpOp, a: ExprId, b: ExprId, out: &mut Out) -> Prec;
    /// A comparison as a number (1 or 0).
    fn cmp_number(&mut self, ctx: &Context, op: CmpOp, a: ExprId, b: ExprId, mode: Mode, out: &mut Out) -> Prec;
    /// `c ≠ 0` as a boolean, for a condition that is not a comparison.
    fn nonzero(&mut self, ctx: &Context, c: ExprId, out: &mut Out) -> Prec;
    /// `select(c, a, b)` (the node `id`).
    fn select(&mut self, ctx: &Context, id: ExprId, mode: Mode, out: &mut Out) -> Prec;
}

/// Prints `root` with style `s`: an explicit-stack walk, so depth is bounded only by memory.
fn render<S: Style>(s: &mut S, ctx: &Context, root: ExprId) -> String {
    let (open, close) = s.parens();
    let mut text = String::new();
    let mut stack: Vec<Item> = vec![Item::E(Term::Node(root), Prec::Lowest, Mode::TOP)];
    let mut out = Out::default();
    while let Some(item) = stack.pop() {
        match item {
            Item::S(x) => text.push_str(x),
            Item::T(x) => text.push_str(&x),
            Item::E(term, min, mode) => {
                out.items.clear();
                let prec = expand(s, ctx, term, mode, &mut out);
                let paren = prec < min;
                if paren {
                    stack.push(Item::S(close));
                }
                stack.extend(out.items.drain(..).rev());
                if paren {
                    stack.push(Item::S(open));
                }
            }
        }
    }
    text
}

/// Expands one term into `out` and returns the precedence of its text. Recurses at most a
/// couple of levels (a one-factor product expands as its factor), never along the expression.
fn expand<S: Style>(s: &mut S, ctx: &Context, term: Term, mode: Mode, out: &mut Out) -> Prec {
    let id = match term {
        Term::Num(n) => return number(s, ctx, n, mode, out),
        Term::MulAbs(id, c) => {
            let parts = mul_parts(s, ctx, id, c);
            return s.product(ctx, parts, mode, out);
        }
        Term::PowNum(b, e) => return s.power(ctx, b, Exp::Num(e), mode, out),
        Term::Node(id) => id,
    };
    let node = ctx.node(id);
    if mode.want == Want::Bool && !matches!(node, Node::Cmp(..)) {
        return s.nonzero(ctx, id, out);
    }
    match node {
        Node::Num(n) => number(s, ctx, *n, mode, out),
        Node::Sym(sym) => {
            let t = s.symbol(ctx, *sym);
            out.t(t);
            Prec::Atom
        }
        Node::Add(xs) => sum(s, ctx, xs, mode, out),
        Node::Mul(xs) => {
            let c = ctx.as_num(xs[0]).unwrap_or(Num::ONE);
            if c.is_negative() {
                let t = Term::MulAbs(id, c.neg());
                let m = s.operand_mode(ctx, &[t], mode);
                out.s("-");
                out.e(t, Prec::Product, m);
                Prec::Neg
            } else {
                let parts = mul_parts(s, ctx, id, c);
                s.product(ctx, parts, mode, out)
            }
        }
        Node::Pow(b, e) => match ctx.as_num(*e) {
            Some(en) if s.in_denominator(en) && !ctx.is_zero(*b) => {
                let parts = Parts { num: Vec::new(), den: vec![pow_term(*b, en.neg())] };
                s.product(ctx, parts, mode, out)
            }
            Some(en) => s.power(ctx, *b, Exp::Num(en), mode, out),
            None => s.power(ctx, *b, Exp::Node(*e), mode, out),
        },
        Node::Fn1(f, a) => s.fn1(ctx, *f, *a, mode, out),
        Node::Fn2(f, a, b) => s.fn2(ctx, *f, *a, *b, mode, out),
        Node::Stumpff(n, a) => s.stumpff(ctx, *n, *a, mode, out),
        Node::Cmp(op, a, b) => {
            if mode.want == Want::Bool || (mode.want == Want::Top && s.relation_at_top()) {
                s.relation(ctx, *op, *a, *b, out)
            } else {
                s.cmp_number(ctx, *op, *a, *b, mode, out)
            }
        }
        Node::Select(..) => s.select(ctx, id, mode, out),
    }
}

/// A number: sign, then a fraction or a literal.
fn number<S: Style>(s: &mut S, ctx: &Context, n: Num, mode: Mode, out: &mut Out) -> Prec {
    if n.is_negative() {
        let t = Term::Num(n.neg());
        out.s("-");
        out.e(t, Prec::Product, mode.num());
        return Prec::Neg;
    }
    if let Num::Rat(r) = n {
        if s.split_rational() && !r.is_integer() {
            let mut parts = Parts { num: Vec::new(), den: vec![Term::Num(int(r.denom()))] };
            if r.numer() != 1 {
                parts.num.push(Term::Num(int(r.numer())));
            }
            return s.product(ctx, parts, mode, out);
        }
    }
    s.literal(n, mode, out)
}

fn int(n: i128) -> Num {
    Num::Rat(Rational::int(n))
}

/// A sum: non-numeric terms in order, the numeric term last, negative terms subtracted.
fn sum<S: Style>(s: &mut S, ctx: &Context, xs: &[ExprId], mode: Mode, out: &mut Out) -> Prec {
    let mut terms: Vec<(bool, Term)> = Vec::with_capacity(xs.len());
    let mut constant = None;
    for &t in xs {
        let signed = signed_term(ctx, t);
        if ctx.as_num(t).is_some() {
            constant = Some(signed);
        } else {
            terms.push(signed);
        }
    }
    terms.extend(constant);
    let plain: Vec<Term> = terms.iter().map(|t| t.1).collect();
    let m = s.operand_mode(ctx, &plain, mode);
    for (i, &(neg, t)) in terms.iter().enumerate() {
        match (i, neg) {
            (0, false) => out.e(t, Prec::Sum, m),
            (0, true) => {
                out.s("-");
                out.e(t, Prec::Product, m);
            }
            (_, false) => {
                out.s(" + ");
                out.e(t, Prec::Product, m);
            }
            (_, true) => {
                out.s(" - ");
                out.e(t, Prec::Product, m);
            }
        }
    }
    Prec::Sum
}

/// A term as (negated?, magnitude).
fn signed_term(ctx: &Context, t: ExprId) -> (bool, Term) {
    match ctx.node(t) {
        Node::Num(n) if n.is_negative() => (true, Term::Num(n.neg())),
        Node::Mul(xs) => match ctx.as_num(xs[0]) {
            Some(c) if c.is_negative() => (true, Term::MulAbs(t, c.neg())),
            _ => (false, Term::Node(t)),
        },
        _ => (false, Term::Node(t)),
    }
}

/// `base ^ e` for a positive numeric `e`, as a term (`base` itself for exact 1).
fn pow_term(base: ExprId, e: Num) -> Term {
    if e == Num::ONE {
        Term::Node(base)
    } else {
        Term::PowNum(base, e)
    }
}

/// Numerator and denominator of the `Mul` node `id` with coefficient `coeff`.
fn mul_parts<S: Style>(s: &S, ctx: &Context, id: ExprId, coeff: Num) -> Parts {
    let mut parts = Parts { num: Vec::new(), den: Vec::new() };
    match coeff {
        Num::Rat(r) if s.split_rational() => {
            if r.numer() != 1 {
                parts.num.push(Term::Num(int(r.numer())));
            }
            if r.denom() != 1 {
                parts.den.push(Term::Num(int(r.denom())));
            }
        }
        c if c == Num::ONE => {}
        c => parts.num.push(Term::Num(c)),
    }
    let Node::Mul(xs) = ctx.node(id) else {
        parts.num.push(Term::Node(id));
        return parts;
    };
    for &f in xs.iter() {
        match ctx.node(f) {
            Node::Num(_) => {}
            Node::Pow(b, e) => match ctx.as_num(*e) {
                Some(en) if s.in_denominator(en) && !ctx.is_zero(*b) => parts.den.push(pow_term(*b, en.neg())),
                _ => parts.num.push(Term::Node(f)),
            },
            _ => parts.num.push(Term::Node(f)),
        }
    }
    parts
}

/// The default product layout: `a * b / (c * d)`.
fn generic_product<S: Style>(s: &mut S, ctx: &Context, mut parts: Parts, mode: Mode, out: &mut Out) -> Prec {
    if parts.den.is_empty() && parts.num.len() == 1 {
        let t = parts.num[0];
        return expand(s, ctx, t, mode, out);
    }
    if parts.num.is_empty() {
        parts.num.push(Term::Num(Num::ONE));
    }
    let all: Vec<Term> = parts.num.iter().chain(parts.den.iter()).copied().collect();
    let m = s.operand_mode(ctx, &all, mode);
    let times = s.times();
    let (open, close) = s.parens();
    for (i, &t) in parts.num.iter().enumerate() {
        if i > 0 {
            out.s(times);
        }
        out.e(t, Prec::Power, m);
    }
    if !parts.den.is_empty() {
        out.s(s.divide());
        let many = parts.den.len() > 1;
        if many {
            out.s(open);
        }
        for (i, &t) in parts.den.iter().enumerate() {
            if i > 0 {
                out.s(times);
            }
            out.e(t, Prec::Power, m);
        }
        if many {
            out.s(close);
        }
    }
    Prec::Product
}

/// The integer value of a numeric exponent when [`crate::numeric::pow`] treats it as an integer
/// power (integral, magnitude at most 64).
fn small_int_exponent(e: Num) -> Option<i32> {
    let v = e.to_f64();
    (v == v.trunc() && v.abs() <= 64.0).then_some(v as i32)
}

/// True for the exact rational 1/2 (a square root).
fn is_half(e: Num) -> bool {
    matches!(e, Num::Rat(r) if r.numer() == 1 && r.denom() == 2)
}

/// The pairs `(condition, value)` of a chain of selects nested in else branches, and the final
/// else value.
fn select_chain(ctx: &Context, id: ExprId) -> (Vec<(ExprId, ExprId)>, ExprId) {
    let mut pairs = Vec::new();
    let mut cur = id;
    while let Node::Select(c, a, b) = ctx.node(cur) {
        pairs.push((*c, *a));
        cur = *b;
    }
    (pairs, cur)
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
    fn float_debug_format_always_marks_a_float() {
        for x in [1.0, 0.1, 1e15, 1e16, 1e17, 1e-7, 123456789.0, 1e300, 5e-324, f64::MAX, 2.5e-5] {
            let s = format!("{x:?}");
            assert!(s.contains('.') || s.contains('e'), "{s}");
            assert_eq!(s.parse::<f64>().unwrap(), x);
        }
    }
}
