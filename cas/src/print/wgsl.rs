//! The WGSL (`f32`) printer; see the [module docs](super) for the conventions.

use super::engine::{apply, float_text, relation, select_chain, small_int_exponent, Exp, Mode, Out, Prec, Style, Term};
use super::spelling::{Spelling, WGSL as SPELLING};
use crate::expr::{CmpOp, Context, ExprId, Fn1};
use crate::num::Num;

/// The WGSL printer.
pub(super) struct Wgsl;

impl Style for Wgsl {
    fn spelling(&self) -> &'static Spelling {
        &SPELLING
    }

    fn split_rational(&self) -> bool {
        false
    }

    fn literal(&mut self, n: Num, _mode: Mode, out: &mut Out) -> Prec {
        // The `f32` nearest to the number, as the shortest decimal that reads back as it (`{:?}`
        // of the `f32`, which always has a `.` or an exponent), or a bit pattern for non-finite
        // values (negative ones reach here as magnitudes: the sign is printed by the caller).
        let y = n.to_f64() as f32;
        out.t(float_text(&SPELLING, f64::from(y), |_| format!("{y:?}")));
        Prec::Atom
    }

    fn general_power(&mut self, _ctx: &Context, base: ExprId, exp: Exp, mode: Mode, out: &mut Out) -> Prec {
        let f = &SPELLING.builtin;
        let integer = exp.num().filter(|e| e.to_f64() == e.to_f64().trunc() && e.to_f64().is_finite());
        let Some(e) = integer else {
            return apply(&SPELLING, f.pow, &[Term::Node(base), exp.term()], out);
        };
        // WGSL's pow(x, y) is undefined for x < 0: integer powers avoid it.
        if let Some(n) = small_int_exponent(e).filter(|n| (2..=4).contains(n)) {
            for i in 0..n {
                if i > 0 {
                    out.s(SPELLING.times.text());
                }
                out.node(base, Prec::Power, mode.num());
            }
            return Prec::Product;
        }
        // `sign(x) * pow(abs(x), n)` for odd `n`, `pow(abs(x), n)` for even ones.
        let odd = e.to_f64() % 2.0 != 0.0;
        if odd {
            apply(&SPELLING, f.fn1(Fn1::Sign), &[Term::Node(base)], out);
            out.s(SPELLING.times.text());
        }
        out.s(f.pow.text());
        out.s("(");
        apply(&SPELLING, f.fn1(Fn1::Abs), &[Term::Node(base)], out);
        out.s(", ");
        out.e(Term::Num(e), Prec::Lowest, Mode::ARG);
        out.s(")");
        if odd {
            Prec::Product
        } else {
            Prec::Atom
        }
    }

    fn cmp_number(&mut self, _ctx: &Context, op: CmpOp, a: ExprId, b: ExprId, _mode: Mode, out: &mut Out) -> Prec {
        out.s("select(0.0, 1.0, ");
        relation(&SPELLING, op, a, b, out);
        out.s(")");
        Prec::Atom
    }

    fn select(&mut self, ctx: &Context, id: ExprId, _mode: Mode, out: &mut Out) -> Prec {
        // select(c1, a1, select(c2, a2, d)) is select(select(d, a2, c2), a1, c1).
        let (pairs, last) = select_chain(ctx, id);
        for _ in 0..pairs.len() {
            out.s("select(");
        }
        out.node(last, Prec::Lowest, Mode::ARG);
        for &(c, a) in pairs.iter().rev() {
            out.s(", ");
            out.node(a, Prec::Lowest, Mode::ARG);
            out.s(", ");
            out.node(c, Prec::Lowest, Mode::COND);
            out.s(")");
        }
        Prec::Atom
    }
}
