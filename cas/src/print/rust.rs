//! The Rust (`f64`) printer; see the [module docs](super) for the conventions.

use super::engine::{apply, float_text, relation, select_chain, small_int_exponent, Exp, Mode, Out, Prec, Style, Term};
use super::spelling::{Spelling, RUST as SPELLING};
use crate::expr::{CmpOp, Context, ExprId, Fn1, Node};
use crate::num::Num;

/// The Rust printer.
pub(super) struct Rust;

/// True when the printed text of `t` has type `f64` without help from its context: symbols
/// and method or function calls. (Looks at one node only; sums and products ask their operands.)
fn self_typed(ctx: &Context, t: &Term) -> bool {
    match t {
        Term::Num(_) => false,
        Term::PowNum(..) => true,
        Term::Node(id) | Term::MulAbs(id, _) => match ctx.node(*id) {
            Node::Sym(_) | Node::Pow(..) | Node::Fn1(..) | Node::Fn2(..) | Node::Stumpff(..) => true,
            Node::Add(xs) | Node::Mul(xs) => xs.iter().any(|&x| {
                matches!(ctx.node(x), Node::Sym(_) | Node::Pow(..) | Node::Fn1(..) | Node::Fn2(..) | Node::Stumpff(..))
            }),
            _ => false,
        },
    }
}

impl Style for Rust {
    fn spelling(&self) -> &'static Spelling {
        &SPELLING
    }

    fn operand_mode(&self, ctx: &Context, operands: &[Term], mode: Mode) -> Mode {
        // Untyped literals unify with any typed operand; only an all-literal operation (say a
        // product of selects between constants) must type its literals itself.
        if mode.typed && operands.iter().any(|t| self_typed(ctx, t)) {
            Mode::ARG
        } else {
            mode.num()
        }
    }

    fn literal(&mut self, n: Num, mode: Mode, out: &mut Out) -> Prec {
        // `{:?}` of an `f64` (always has a `.` or an exponent), typed where it must be, or the
        // named constant.
        let suffix = if mode.typed { "_f64" } else { "" };
        out.t(float_text(&SPELLING, n.to_f64(), |x| format!("{x:?}{suffix}")));
        Prec::Atom
    }

    fn general_power(&mut self, _ctx: &Context, base: ExprId, exp: Exp, _mode: Mode, out: &mut Out) -> Prec {
        let f = &SPELLING.builtin;
        if let Some(n) = exp.num().and_then(small_int_exponent) {
            // `x.powi(3)`: the exponent as an integer literal.
            out.node(base, Prec::Atom, Mode::RECV);
            out.t(format!(".{}({n})", f.powi.text()));
            return Prec::Atom;
        }
        apply(&SPELLING, f.pow, &[Term::Node(base), exp.term()], out)
    }

    fn custom_fn1(&mut self, _ctx: &Context, f: Fn1, a: ExprId, _mode: Mode, out: &mut Out) -> Prec {
        debug_assert_eq!(f, Fn1::Sign, "the only unary function that is not an f64 method");
        // `f64::signum(0.0)` is 1: the CAS's sign(0) = 0 needs a test.
        out.s("{ let v: f64 = ");
        out.node(a, Prec::Lowest, Mode::ARG);
        out.s("; if v == 0.0 { 0.0 } else { v.signum() } }");
        Prec::Lowest
    }

    fn cmp_number(&mut self, _ctx: &Context, op: CmpOp, a: ExprId, b: ExprId, mode: Mode, out: &mut Out) -> Prec {
        out.s("if ");
        relation(&SPELLING, op, a, b, out);
        out.s(if mode.typed { " { 1.0_f64 } else { 0.0 }" } else { " { 1.0 } else { 0.0 }" });
        Prec::Lowest
    }

    fn select(&mut self, ctx: &Context, id: ExprId, mode: Mode, out: &mut Out) -> Prec {
        let (pairs, last) = select_chain(ctx, id);
        for (i, (c, a)) in pairs.into_iter().enumerate() {
            out.s(if i == 0 { "if " } else { " else if " });
            out.node(c, Prec::Lowest, Mode::COND);
            out.s(" { ");
            out.node(a, Prec::Lowest, mode.num());
            out.s(" }");
        }
        out.s(" else { ");
        out.node(last, Prec::Lowest, mode.num());
        out.s(" }");
        Prec::Lowest
    }
}
