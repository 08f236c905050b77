//! How each target language writes operators and functions: one table per language
//! ([`RUST`], [`C`], [`WGSL`], [`LATEX`], [`SYMPY`]; [`Lang::spelling`]), read by the
//! expression printers of this module and by the code emitters of `ocp-codegen`, so that a
//! function's name in a language is written in one place.
//!
//! A table has two sets of [`Functions`]:
//!
//! * [`Spelling::builtin`]: the language's own functions and operators, what the expression
//!   printers write (`fmin` in C, `min` in WGSL, `x.min(y)` in Rust), with the language's
//!   semantics (see the [module docs](super) on NaN);
//! * [`Spelling::exact`]: what generated code calls to follow the scalar semantics of
//!   [`crate::numeric`] exactly (NaN-propagating `min`/`max`, `sign(0) = 0`, the CAS's `pow`):
//!   helpers that the emitters of `ocp-codegen` write (`ocp_fmin`, `ocp_min`) or the runtime of
//!   generated Rust (`rt::min`), and the built-in where the two agree. The symbolic languages
//!   (LaTeX, SymPy) have no generated code; there both sets are the same.
//!
//! [`Spelling::instruction`] writes one Tape instruction ([`Op`]) with the `exact` set: the
//! straight-line code of every code emitter.

use crate::expr::{CmpOp, Fn1, Fn2};
use crate::tape::{Op, Reg};

/// A target language of the printers.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug)]
pub enum Lang {
    /// Rust, `f64` ([`super::rust()`]).
    Rust,
    /// C99, `double` ([`super::c()`]).
    C,
    /// WGSL, `f32` ([`super::wgsl()`]).
    Wgsl,
    /// LaTeX math mode ([`super::latex()`]).
    Latex,
    /// SymPy input ([`super::sympy()`]).
    Sympy,
}

impl Lang {
    /// The spelling table of the language.
    pub fn spelling(self) -> &'static Spelling {
        match self {
            Lang::Rust => &RUST,
            Lang::C => &C,
            Lang::Wgsl => &WGSL,
            Lang::Latex => &LATEX,
            Lang::Sympy => &SYMPY,
        }
    }
}

/// How one operation is written.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Form {
    /// A call `name(a, b, …)`.
    Call(&'static str),
    /// A method of the first operand: `a.name()`, `a.name(b)`.
    Method(&'static str),
    /// An operator between two operands, spaces included: `Infix(" < ")` is `a < b`.
    Infix(&'static str),
    /// A pattern with the operands at `{0}`, `{1}`, `{2}`: `Template("select({2}, {1}, {0} != 0.0f)")`.
    Template(&'static str),
    /// No single spelling: the printer writes it its own way (C has no `sign`, LaTeX writes
    /// `e^{x}` for `exp`).
    Custom,
}

impl Form {
    /// The name or operator of the form (`"sin"`, `" < "`), the pattern of a template, `""` for
    /// [`Form::Custom`].
    pub fn text(self) -> &'static str {
        match self {
            Form::Call(s) | Form::Method(s) | Form::Infix(s) | Form::Template(s) => s,
            Form::Custom => "",
        }
    }

    /// Whether operand `i` stands where a compound operand needs parentheses: the receiver of a
    /// method, an operand of an operator or of a template (not a call's argument).
    pub fn operator_position(self, i: usize) -> bool {
        match self {
            Form::Call(_) | Form::Custom => false,
            Form::Method(_) => i == 0,
            Form::Infix(_) | Form::Template(_) => true,
        }
    }

    /// The form applied to the operand texts `args`, which are pasted as they are (a
    /// [`Form::Custom`] gives the generic call `?(args)`, which no table asks for).
    pub fn apply(self, args: &[&str]) -> String {
        match self {
            Form::Call(name) => format!("{name}({})", args.join(", ")),
            Form::Method(name) => {
                let (recv, rest) = args.split_first().map_or(("", &[][..]), |(r, rest)| (*r, rest));
                format!("{recv}.{name}({})", rest.join(", "))
            }
            Form::Infix(op) => args.join(op),
            Form::Template(pattern) => {
                let mut out = String::with_capacity(pattern.len() + 16);
                let mut rest = pattern;
                while let Some(at) = rest.find('{') {
                    out.push_str(&rest[..at]);
                    let tail = &rest[at..];
                    let arg = tail.as_bytes().get(1).filter(|b| b.is_ascii_digit()).map(|b| (b - b'0') as usize);
                    match arg.filter(|_| tail.as_bytes().get(2) == Some(&b'}')) {
                        Some(i) => {
                            out.push_str(args.get(i).copied().unwrap_or(""));
                            rest = &tail[3..];
                        }
                        None => {
                            out.push('{');
                            rest = &tail[1..];
                        }
                    }
                }
                out.push_str(rest);
                out
            }
            Form::Custom => format!("?({})", args.join(", ")),
        }
    }
}

/// How a language writes the functions of the CAS (one set of a [`Spelling`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Functions {
    /// The unary functions, in the order of [`Fn1::ALL`] (read through [`Functions::fn1`]).
    pub fn1s: [Form; 7],
    /// The binary functions: `atan2`, `min`, `max` (read through [`Functions::fn2`]).
    pub fn2s: [Form; 3],
    /// The comparisons `<`, `<=`, `>`, `>=`, `==`, `!=` (read through [`Functions::comparison`]): as a
    /// relation (a boolean) where [`Functions::cmp_number`] is needed to make it a number.
    pub comparisons: [Form; 6],
    /// `√a`.
    pub sqrt: Form,
    /// `a^n` for an integer `n` (operands `a`, `n`).
    pub powi: Form,
    /// `a^b` for any `b`.
    pub pow: Form,
    /// The Stumpff function `c_n(s)` (operands `n` with [`Spelling::order_suffix`], `s`).
    pub stumpff: Form,
    /// `1 / a`.
    pub recip: Form,
    /// A comparison (as [`Functions::comparison`] writes it) as the number 1 or 0.
    pub cmp_number: Form,
    /// `select(c, a, b)`: `a` where `c ≠ 0`, else `b` (operands `c`, `a`, `b`).
    pub select: Form,
}

impl Functions {
    /// How `f` is written.
    pub fn fn1(&self, f: Fn1) -> Form {
        self.fn1s[f as usize]
    }

    /// How `f` is written.
    pub fn fn2(&self, f: Fn2) -> Form {
        self.fn2s[f as usize]
    }

    /// How the comparison `op` is written.
    pub fn comparison(&self, op: CmpOp) -> Form {
        self.comparisons[op as usize]
    }
}

/// The spelling table of one target language (see the [module docs](self)).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Spelling {
    /// The language.
    pub lang: Lang,
    /// The language's own functions and operators (the expression printers).
    pub builtin: Functions,
    /// The functions with the semantics of [`crate::numeric`] (generated code).
    pub exact: Functions,
    /// The product operator `a * b` ([`Form::Custom`] in LaTeX, which juxtaposes).
    pub times: Form,
    /// The quotient operator `a / b` ([`Form::Custom`] in LaTeX, which writes `\frac`).
    pub divide: Form,
    /// Opening and closing parentheses, of groups and of calls.
    pub parens: (&'static str, &'static str),
    /// Written after the order of a Stumpff function (`u` in WGSL, whose helper takes a `u32`).
    pub order_suffix: &'static str,
    /// NaN in the expression printers.
    pub nan: &'static str,
    /// +∞ in the expression printers (−∞ is its negation).
    pub infinity: &'static str,
}

use Form::{Call, Custom, Infix, Method, Template};

/// Comparisons as C-like relations.
const C_RELATIONS: [Form; 6] = [Infix(" < "), Infix(" <= "), Infix(" > "), Infix(" >= "), Infix(" == "), Infix(" != ")];

impl Functions {
    /// `self` with the unary function `f` written `form` (for building the tables).
    const fn with_fn1(mut self, f: Fn1, form: Form) -> Functions {
        self.fn1s[f as usize] = form;
        self
    }

    /// `self` with the binary function `f` written `form` (for building the tables).
    const fn with_fn2(mut self, f: Fn2, form: Form) -> Functions {
        self.fn2s[f as usize] = form;
        self
    }
}

const RUST_BUILTIN: Functions = Functions {
    fn1s: [Method("sin"), Method("cos"), Method("tan"), Method("exp"), Method("ln"), Method("abs"), Custom],
    fn2s: [Method("atan2"), Method("min"), Method("max")],
    comparisons: C_RELATIONS,
    sqrt: Method("sqrt"),
    powi: Method("powi"),
    pow: Method("powf"),
    stumpff: Call("ocp_cas::arc::stumpff"),
    recip: Custom,
    cmp_number: Custom,
    select: Custom,
};

/// Rust: `f64` methods; generated code calls the runtime `rt` (`ocp_backends::runtime`).
pub const RUST: Spelling = Spelling {
    lang: Lang::Rust,
    builtin: RUST_BUILTIN,
    exact: Functions {
        comparisons: [Call("rt::lt"), Call("rt::le"), Call("rt::gt"), Call("rt::ge"), Call("rt::eq"), Call("rt::ne")],
        powi: Call("rt::powi"),
        pow: Call("rt::pow"),
        stumpff: Call("rt::stumpff"),
        recip: Template("R::ONE / {0}"),
        cmp_number: Template("{0}"),
        select: Call("rt::select"),
        ..RUST_BUILTIN
            .with_fn1(Fn1::Sign, Call("rt::sign"))
            .with_fn2(Fn2::Min, Call("rt::min"))
            .with_fn2(Fn2::Max, Call("rt::max"))
    },
    times: Infix(" * "),
    divide: Infix(" / "),
    parens: ("(", ")"),
    order_suffix: "",
    nan: "f64::NAN",
    infinity: "f64::INFINITY",
};

const C_BUILTIN: Functions = Functions {
    fn1s: [Call("sin"), Call("cos"), Call("tan"), Call("exp"), Call("log"), Call("fabs"), Custom],
    fn2s: [Call("atan2"), Call("fmin"), Call("fmax")],
    comparisons: C_RELATIONS,
    sqrt: Call("sqrt"),
    powi: Call("pow"),
    pow: Call("pow"),
    stumpff: Call("ocp_stumpff"),
    recip: Custom,
    cmp_number: Custom,
    select: Custom,
};

/// C99 with `<math.h>`; generated code adds the `static inline` helpers `ocp_*` of
/// `ocp-codegen`'s C emitter.
pub const C: Spelling = Spelling {
    lang: Lang::C,
    builtin: C_BUILTIN,
    exact: Functions {
        powi: Call("ocp_powi"),
        pow: Call("ocp_pow"),
        recip: Template("1.0 / {0}"),
        cmp_number: Template("({0}) ? 1.0 : 0.0"),
        select: Template("({0} != 0.0) ? {1} : {2}"),
        ..C_BUILTIN
            .with_fn1(Fn1::Sign, Call("ocp_sign"))
            .with_fn2(Fn2::Min, Call("ocp_fmin"))
            .with_fn2(Fn2::Max, Call("ocp_fmax"))
    },
    times: Infix(" * "),
    divide: Infix(" / "),
    parens: ("(", ")"),
    order_suffix: "",
    nan: "NAN",
    infinity: "INFINITY",
};

const WGSL_BUILTIN: Functions = Functions {
    fn1s: [Call("sin"), Call("cos"), Call("tan"), Call("exp"), Call("log"), Call("abs"), Call("sign")],
    fn2s: [Call("atan2"), Call("min"), Call("max")],
    comparisons: C_RELATIONS,
    sqrt: Call("sqrt"),
    powi: Custom,
    pow: Call("pow"),
    stumpff: Call("ocp_stumpff"),
    recip: Custom,
    cmp_number: Custom,
    select: Custom,
};

/// WGSL built-ins; generated code adds the helper functions `ocp_*` of `ocp-codegen`'s WGSL
/// emitter. (Integer powers are written by the printer and the emitter themselves, as products
/// where short: WGSL's `pow` is undefined for negative bases.)
pub const WGSL: Spelling = Spelling {
    lang: Lang::Wgsl,
    builtin: WGSL_BUILTIN,
    exact: Functions {
        powi: Call("ocp_powi"),
        pow: Call("ocp_pow"),
        recip: Template("1.0f / {0}"),
        cmp_number: Template("select(0.0f, 1.0f, {0})"),
        select: Template("select({2}, {1}, {0} != 0.0f)"),
        ..WGSL_BUILTIN
            .with_fn1(Fn1::Sign, Call("ocp_sign"))
            .with_fn2(Fn2::Min, Call("ocp_min"))
            .with_fn2(Fn2::Max, Call("ocp_max"))
    },
    times: Infix(" * "),
    divide: Infix(" / "),
    parens: ("(", ")"),
    order_suffix: "u",
    // WGSL has no literals for them (and rejects non-finite constant expressions).
    nan: "bitcast<f32>(0x7fc00000u)",
    infinity: "bitcast<f32>(0x7f800000u)",
};

const LATEX_FUNCTIONS: Functions = Functions {
    fn1s: [Call("\\sin"), Call("\\cos"), Call("\\tan"), Custom, Call("\\log"), Custom, Call("\\operatorname{sign}")],
    fn2s: [Call("\\operatorname{atan2}"), Call("\\min"), Call("\\max")],
    comparisons: [Infix(" < "), Infix(" \\leq "), Infix(" > "), Infix(" \\geq "), Infix(" = "), Infix(" \\neq ")],
    sqrt: Custom,
    powi: Custom,
    pow: Custom,
    stumpff: Custom,
    recip: Custom,
    cmp_number: Custom,
    select: Custom,
};

/// LaTeX math mode (`\sin\left(x\right)`; `e^{x}`, `\left|x\right|`, roots, powers, `c_{n}(s)`
/// and `cases` are the printer's own).
pub const LATEX: Spelling = Spelling {
    lang: Lang::Latex,
    builtin: LATEX_FUNCTIONS,
    exact: LATEX_FUNCTIONS,
    times: Custom,
    divide: Custom,
    parens: ("\\left(", "\\right)"),
    order_suffix: "",
    nan: "\\mathrm{NaN}",
    infinity: "\\infty",
};

const SYMPY_FUNCTIONS: Functions = Functions {
    fn1s: [Call("sin"), Call("cos"), Call("tan"), Call("exp"), Call("log"), Call("Abs"), Call("sign")],
    fn2s: [Call("atan2"), Call("Min"), Call("Max")],
    // Python's `==` and `!=` compare structure and give a plain bool.
    comparisons: [Infix(" < "), Infix(" <= "), Infix(" > "), Infix(" >= "), Call("Eq"), Call("Ne")],
    sqrt: Call("sqrt"),
    powi: Infix("**"),
    pow: Infix("**"),
    stumpff: Call("stumpff"),
    recip: Custom,
    cmp_number: Custom,
    select: Custom,
};

/// SymPy input (`sympify` / `parse_expr`).
pub const SYMPY: Spelling = Spelling {
    lang: Lang::Sympy,
    builtin: SYMPY_FUNCTIONS,
    exact: SYMPY_FUNCTIONS,
    times: Infix("*"),
    divide: Infix("/"),
    parens: ("(", ")"),
    order_suffix: "",
    nan: "nan",
    infinity: "oo",
};

impl Spelling {
    /// The Tape instruction `op` as an expression of this language with the [`Spelling::exact`]
    /// functions; `operand(r, operator)` writes register `r`, where `operator` tells whether it
    /// stands as an operator's operand or a method's receiver (where a compound operand needs
    /// parentheses) rather than as a call's argument. Each operand is asked for once, in the
    /// order of the instruction's operands. Integer powers are `powi(a, n)` for every `n`.
    pub fn instruction(&self, op: &Op, operand: &dyn Fn(Reg, bool) -> String) -> String {
        let f = &self.exact;
        // `form` of the operands `regs`, each written once, in order.
        let apply = |form: Form, regs: &[Reg], extra: Option<String>| -> String {
            let mut texts: Vec<String> = Vec::with_capacity(regs.len() + 1);
            texts.extend(extra);
            let first = texts.len();
            for (i, &r) in regs.iter().enumerate() {
                texts.push(operand(r, form.operator_position(first + i)));
            }
            let args: Vec<&str> = texts.iter().map(String::as_str).collect();
            form.apply(&args)
        };
        match *op {
            Op::Add(a, b) => apply(Infix(" + "), &[a, b], None),
            Op::Sub(a, b) => apply(Infix(" - "), &[a, b], None),
            Op::Mul(a, b) => apply(self.times, &[a, b], None),
            Op::Div(a, b) => apply(self.divide, &[a, b], None),
            Op::Neg(a) => format!("-{}", operand(a, true)),
            Op::Square(a) => {
                let a = operand(a, true);
                self.times.apply(&[&a, &a])
            }
            Op::Recip(a) => apply(f.recip, &[a], None),
            Op::Sqrt(a) => apply(f.sqrt, &[a], None),
            Op::PowI(a, n) => {
                let a = operand(a, f.powi.operator_position(0));
                f.powi.apply(&[&a, &n.to_string()])
            }
            Op::PowF(a, b) => apply(f.pow, &[a, b], None),
            Op::Fn1(g, a) => apply(f.fn1(g), &[a], None),
            Op::Fn2(g, a, b) => apply(f.fn2(g), &[a, b], None),
            Op::Stumpff(n, a) => apply(f.stumpff, &[a], Some(format!("{n}{}", self.order_suffix))),
            Op::Cmp(c, a, b) => {
                let relation = apply(f.comparison(c), &[a, b], None);
                f.cmp_number.apply(&[&relation])
            }
            Op::Select(c, a, b) => apply(f.select, &[c, a, b], None),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn forms_apply_to_their_operands() {
        assert_eq!(Call("f").apply(&["a", "b"]), "f(a, b)");
        assert_eq!(Method("atan2").apply(&["y", "x"]), "y.atan2(x)");
        assert_eq!(Method("sin").apply(&["x"]), "x.sin()");
        assert_eq!(Infix(" < ").apply(&["a", "b"]), "a < b");
        assert_eq!(Template("select({2}, {1}, {0} != 0.0f)").apply(&["c", "a", "b"]), "select(b, a, c != 0.0f)");
        assert_eq!(Template("{x} {0}").apply(&["a"]), "{x} a");
    }

    #[test]
    fn instructions_use_the_exact_functions() {
        let name = |r: Reg, op: bool| if op { format!("(t{r})") } else { format!("t{r}") };
        assert_eq!(C.instruction(&Op::Fn2(Fn2::Min, 1, 2), &name), "ocp_fmin(t1, t2)");
        assert_eq!(WGSL.instruction(&Op::Stumpff(3, 1), &name), "ocp_stumpff(3u, t1)");
        assert_eq!(RUST.instruction(&Op::Fn2(Fn2::Atan2, 1, 2), &name), "(t1).atan2(t2)");
        assert_eq!(RUST.instruction(&Op::Cmp(CmpOp::Le, 1, 2), &name), "rt::le(t1, t2)");
        assert_eq!(C.instruction(&Op::Cmp(CmpOp::Le, 1, 2), &name), "((t1) <= (t2)) ? 1.0 : 0.0");
        assert_eq!(WGSL.instruction(&Op::Select(0, 1, 2), &name), "select((t2), (t1), (t0) != 0.0f)");
    }
}
