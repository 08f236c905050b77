//! The C99 (`double`) printer; see the [module docs](super) for the conventions.

use super::engine::{apply, float_text, relation, select_chain, small_int_exponent, Exp, Mode, Out, Prec, Style, Term};
use super::spelling::{Spelling, C as SPELLING};
use crate::expr::{CmpOp, Context, ExprId, Fn1};
use crate::num::Num;

/// The C printer.
pub(super) struct C;

impl Style for C {
    fn spelling(&self) -> &'static Spelling {
        &SPELLING
    }

    fn literal(&mut self, n: Num, _mode: Mode, out: &mut Out) -> Prec {
        // `{:?}` of a `double`, or the `<math.h>` constant.
        out.t(float_text(&SPELLING, n.to_f64(), |x| format!("{x:?}")));
        Prec::Atom
    }

    fn general_power(&mut self, _ctx: &Context, base: ExprId, exp: Exp, _mode: Mode, out: &mut Out) -> Prec {
        let f = &SPELLING.builtin;
        if let Some(n) = exp.num().and_then(small_int_exponent) {
            // `pow(x, 3)`: an integer exponent as an integer literal.
            out.s(f.powi.text());
            out.s("(");
            out.node(base, Prec::Lowest, Mode::ARG);
            out.t(format!(", {n})"));
            return Prec::Atom;
        }
        apply(&SPELLING, f.pow, &[Term::Node(base), exp.term()], out)
    }

    fn custom_fn1(&mut self, _ctx: &Context, f: Fn1, a: ExprId, _mode: Mode, out: &mut Out) -> Prec {
        debug_assert_eq!(f, Fn1::Sign, "the only unary function C lacks");
        // sign(NaN) = NaN and sign(±0) = ±0 through the last branch.
        out.node(a, Prec::Sum, Mode::ARG);
        out.s(" > 0.0 ? 1.0 : ");
        out.node(a, Prec::Sum, Mode::ARG);
        out.s(" < 0.0 ? -1.0 : ");
        out.node(a, Prec::Sum, Mode::ARG);
        Prec::Lowest
    }

    fn cmp_number(&mut self, _ctx: &Context, op: CmpOp, a: ExprId, b: ExprId, _mode: Mode, out: &mut Out) -> Prec {
        relation(&SPELLING, op, a, b, out);
        out.s(" ? 1.0 : 0.0");
        Prec::Lowest
    }

    fn select(&mut self, ctx: &Context, id: ExprId, mode: Mode, out: &mut Out) -> Prec {
        // `c1 ? a : c2 ? b : d`: a chain of selects nests to the right without parentheses;
        // any other conditional operand (a comparison as a number, `sign`) is parenthesized.
        let (pairs, last) = select_chain(ctx, id);
        for (c, a) in pairs {
            out.node(c, Prec::Cmp, Mode::COND);
            out.s(" ? ");
            out.node(a, Prec::Cmp, mode.num());
            out.s(" : ");
        }
        out.node(last, Prec::Cmp, mode.num());
        Prec::Lowest
    }
}
