//! The SymPy printer; see the [module docs](super) for the conventions. Its output is read back
//! by [`crate::parse::parse_sympy`].

use super::engine::{apply, expand, float_text, is_half, relation, select_chain, Exp, Mode, Out, Prec, Style, Term};
use super::names;
use super::spelling::{Spelling, SYMPY as SPELLING};
use crate::expr::{CmpOp, Context, ExprId};
use crate::num::Num;

/// The SymPy printer.
pub(super) struct Sympy;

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

impl Style for Sympy {
    fn spelling(&self) -> &'static Spelling {
        &SPELLING
    }

    fn relation_at_top(&self) -> bool {
        true
    }

    fn in_denominator(&self, e: Num) -> bool {
        // `1/x**1.0` would read back as `1/x` (`x**1.0` is `x`), losing the float exponent.
        e.is_negative() && !matches!(e, Num::Float(v) if v == -1.0)
    }

    fn literal(&mut self, n: Num, _mode: Mode, out: &mut Out) -> Prec {
        match n {
            Num::Rat(r) => out.t(r.to_string()),
            Num::Float(x) => out.t(float_text(&SPELLING, x, |x| format!("{x:?}"))),
        }
        Prec::Atom
    }

    fn power(&mut self, ctx: &Context, base: ExprId, exp: Exp, mode: Mode, out: &mut Out) -> Prec {
        let f = &SPELLING.builtin;
        let e = match exp {
            Exp::Num(e) if e == Num::ONE => return expand(self, ctx, Term::Node(base), mode, out),
            Exp::Num(e) if is_half(e) => return apply(&SPELLING, f.sqrt, &[Term::Node(base)], out),
            Exp::Num(e) => Term::Num(e),
            Exp::Node(e) => Term::Node(e),
        };
        out.node(base, Prec::Atom, mode.num());
        out.s(f.pow.text());
        out.e(e, Prec::Atom, mode.num());
        Prec::Power
    }

    fn cmp_number(&mut self, _ctx: &Context, op: CmpOp, a: ExprId, b: ExprId, _mode: Mode, out: &mut Out) -> Prec {
        out.s("Piecewise((1, ");
        relation(&SPELLING, op, a, b, out);
        out.s("), (0, True))");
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
