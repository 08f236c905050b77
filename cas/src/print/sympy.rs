//! The SymPy printer; see the [module docs](super) for the conventions. Its output is read back
//! by [`crate::parse::parse_sympy`].

use super::{names, select_chain, Exp, Mode, NameCache, Out, Prec, Style, Term};
use crate::expr::{CmpOp, Context, ExprId, Fn1, Fn2, SymId};
use crate::num::Num;

pub(super) struct Sympy<'a> {
    pub(super) names: NameCache<'a>,
}

/// A symbol named `name`: bare when SymPy reads it as a fresh symbol, else `Symbol('name')`.
pub(super) fn symbol_text(name: &str) -> String {
    let mut chars = name.chars();
    let plain = chars.next().is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
        && names::SYMPY.binary_search(&name).is_err();
    if plain {
        name.to_string()
    } else {
        format!("Symbol({})", python_string(name))
    }
}

/// `s` as a single-quoted Python string literal.
pub(crate) fn python_string(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('\'');
    for ch in s.chars() {
        match ch {
            '\\' => out.push_str("\\\\"),
            '\'' => out.push_str("\\'"),
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            c if (c as u32) < 0x20 || c as u32 == 0x7f => out.push_str(&format!("\\x{:02x}", c as u32)),
            c if c.is_control() => out.push_str(&format!("\\U{:08x}", c as u32)),
            c => out.push(c),
        }
    }
    out.push('\'');
    out
}

impl Sympy<'_> {
    fn call1(&mut self, name: &'static str, a: ExprId, out: &mut Out) -> Prec {
        out.call(name, &[a])
    }

    fn call2(&mut self, name: &'static str, a: ExprId, b: ExprId, out: &mut Out) -> Prec {
        out.call(name, &[a, b])
    }
}

impl Style for Sympy<'_> {
    fn relation_at_top(&self) -> bool {
        true
    }

    fn times(&self) -> &'static str {
        "*"
    }

    fn divide(&self) -> &'static str {
        "/"
    }

    fn in_denominator(&self, e: Num) -> bool {
        // `1/x**1.0` would read back as `1/x` (`x**1.0` is `x`), losing the float exponent.
        e.is_negative() && !matches!(e, Num::Float(v) if v == -1.0)
    }

    fn symbol(&mut self, ctx: &Context, s: SymId) -> String {
        self.names.get(ctx, s)
    }

    fn literal(&mut self, n: Num, _mode: Mode, out: &mut Out) -> Prec {
        match n {
            Num::Rat(r) => out.t(r.to_string()),
            Num::Float(x) if x.is_nan() => out.s("nan"),
            Num::Float(x) if x.is_infinite() => out.s("oo"),
            Num::Float(x) => out.t(format!("{x:?}")),
        }
        Prec::Atom
    }

    fn power(&mut self, ctx: &Context, base: ExprId, exp: Exp, mode: Mode, out: &mut Out) -> Prec {
        let e = match exp {
            Exp::Num(e) if e == Num::ONE => return super::expand(self, ctx, Term::Node(base), mode, out),
            Exp::Num(e) if super::is_half(e) => return self.call1("sqrt(", base, out),
            Exp::Num(e) => Term::Num(e),
            Exp::Node(e) => Term::Node(e),
        };
        out.node(base, Prec::Atom, mode.num());
        out.s("**");
        out.e(e, Prec::Atom, mode.num());
        Prec::Power
    }

    fn fn1(&mut self, _ctx: &Context, f: Fn1, a: ExprId, _mode: Mode, out: &mut Out) -> Prec {
        let name = match f {
            Fn1::Sin => "sin(",
            Fn1::Cos => "cos(",
            Fn1::Tan => "tan(",
            Fn1::Exp => "exp(",
            Fn1::Log => "log(",
            Fn1::Abs => "Abs(",
            Fn1::Sign => "sign(",
        };
        self.call1(name, a, out)
    }

    fn fn2(&mut self, _ctx: &Context, f: Fn2, a: ExprId, b: ExprId, _mode: Mode, out: &mut Out) -> Prec {
        let name = match f {
            Fn2::Atan2 => "atan2(",
            Fn2::Min => "Min(",
            Fn2::Max => "Max(",
        };
        self.call2(name, a, b, out)
    }

    fn stumpff(&mut self, _ctx: &Context, n: u32, s: ExprId, _mode: Mode, out: &mut Out) -> Prec {
        out.call_t(format!("stumpff({n}, "), &[s])
    }

    fn relation(&mut self, _ctx: &Context, op: CmpOp, a: ExprId, b: ExprId, out: &mut Out) -> Prec {
        let infix = match op {
            CmpOp::Lt => " < ",
            CmpOp::Le => " <= ",
            CmpOp::Gt => " > ",
            CmpOp::Ge => " >= ",
            // Python's `==` and `!=` compare structure and give a plain bool.
            CmpOp::Eq => return self.call2("Eq(", a, b, out),
            CmpOp::Ne => return self.call2("Ne(", a, b, out),
        };
        out.node(a, Prec::Sum, Mode::ARG);
        out.s(infix);
        out.node(b, Prec::Sum, Mode::ARG);
        Prec::Cmp
    }

    fn cmp_number(&mut self, ctx: &Context, op: CmpOp, a: ExprId, b: ExprId, _mode: Mode, out: &mut Out) -> Prec {
        out.s("Piecewise((1, ");
        self.relation(ctx, op, a, b, out);
        out.s("), (0, True))");
        Prec::Atom
    }

    fn nonzero(&mut self, _ctx: &Context, c: ExprId, out: &mut Out) -> Prec {
        out.s("Ne(");
        out.node(c, Prec::Lowest, Mode::ARG);
        out.s(", 0)");
        Prec::Atom
    }

    fn select(&mut self, ctx: &Context, id: ExprId, _mode: Mode, out: &mut Out) -> Prec {
        let (pairs, last) = select_chain(ctx, id);
        out.s("Piecewise(");
        for (c, a) in pairs {
            out.s("(");
            out.node(a, Prec::Lowest, Mode::ARG);
            out.s(", ");
            out.node(c, Prec::Lowest, Mode::COND);
            out.s("), ");
        }
        out.s("(");
        out.node(last, Prec::Lowest, Mode::ARG);
        out.s(", True))");
        Prec::Atom
    }
}
