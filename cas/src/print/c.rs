//! The C99 (`double`) printer; see the [module docs](super) for the conventions.

use super::{select_chain, small_int_exponent, Exp, Mode, NameCache, Out, Prec, Style, Term};
use crate::expr::{CmpOp, Context, ExprId, Fn1, Fn2, SymId};
use crate::num::Num;

pub(super) struct C<'a> {
    pub(super) names: NameCache<'a>,
}

/// `{:?}` of a `double`, or the `<math.h>` constant.
fn double_text(x: f64) -> String {
    if x.is_nan() {
        "NAN".to_string()
    } else if x.is_infinite() {
        "INFINITY".to_string()
    } else {
        format!("{x:?}")
    }
}

/// The C operator of a comparison.
pub(super) fn c_like_op(op: CmpOp) -> &'static str {
    match op {
        CmpOp::Lt => " < ",
        CmpOp::Le => " <= ",
        CmpOp::Gt => " > ",
        CmpOp::Ge => " >= ",
        CmpOp::Eq => " == ",
        CmpOp::Ne => " != ",
    }
}

impl C<'_> {
    fn call1(&mut self, name: &'static str, a: ExprId, out: &mut Out) -> Prec {
        out.call(name, &[a])
    }
}

impl Style for C<'_> {
    fn symbol(&mut self, ctx: &Context, s: SymId) -> String {
        self.names.get(ctx, s)
    }

    fn literal(&mut self, n: Num, _mode: Mode, out: &mut Out) -> Prec {
        out.t(double_text(n.to_f64()));
        Prec::Atom
    }

    fn power(&mut self, ctx: &Context, base: ExprId, exp: Exp, mode: Mode, out: &mut Out) -> Prec {
        match exp {
            Exp::Num(e) if e.to_f64() == 1.0 => super::expand(self, ctx, Term::Node(base), mode, out),
            Exp::Num(e) if e.to_f64() == 0.5 => self.call1("sqrt(", base, out),
            Exp::Num(e) => {
                out.s("pow(");
                out.node(base, Prec::Lowest, Mode::ARG);
                out.s(", ");
                match small_int_exponent(e) {
                    Some(n) => out.t(n.to_string()),
                    None => out.e(Term::Num(e), Prec::Lowest, Mode::ARG),
                }
                out.s(")");
                Prec::Atom
            }
            Exp::Node(e) => out.call("pow(", &[base, e]),
        }
    }

    fn fn1(&mut self, _ctx: &Context, f: Fn1, a: ExprId, _mode: Mode, out: &mut Out) -> Prec {
        let name = match f {
            Fn1::Sin => "sin(",
            Fn1::Cos => "cos(",
            Fn1::Tan => "tan(",
            Fn1::Exp => "exp(",
            Fn1::Log => "log(",
            Fn1::Abs => "fabs(",
            Fn1::Sign => {
                // sign(NaN) = NaN and sign(±0) = ±0 through the last branch.
                out.node(a, Prec::Sum, Mode::ARG);
                out.s(" > 0.0 ? 1.0 : ");
                out.node(a, Prec::Sum, Mode::ARG);
                out.s(" < 0.0 ? -1.0 : ");
                out.node(a, Prec::Sum, Mode::ARG);
                return Prec::Lowest;
            }
        };
        self.call1(name, a, out)
    }

    fn fn2(&mut self, _ctx: &Context, f: Fn2, a: ExprId, b: ExprId, _mode: Mode, out: &mut Out) -> Prec {
        let open = match f {
            Fn2::Atan2 => "atan2(",
            Fn2::Min => "fmin(",
            Fn2::Max => "fmax(",
        };
        out.call(open, &[a, b])
    }

    fn stumpff(&mut self, _ctx: &Context, n: u32, s: ExprId, _mode: Mode, out: &mut Out) -> Prec {
        out.call_t(format!("ocp_stumpff({n}, "), &[s])
    }

    fn relation(&mut self, _ctx: &Context, op: CmpOp, a: ExprId, b: ExprId, out: &mut Out) -> Prec {
        out.infix(a, c_like_op(op), b)
    }

    fn cmp_number(&mut self, ctx: &Context, op: CmpOp, a: ExprId, b: ExprId, _mode: Mode, out: &mut Out) -> Prec {
        self.relation(ctx, op, a, b, out);
        out.s(" ? 1.0 : 0.0");
        Prec::Lowest
    }

    fn nonzero(&mut self, _ctx: &Context, c: ExprId, out: &mut Out) -> Prec {
        out.node(c, Prec::Sum, Mode::ARG);
        out.s(" != 0.0");
        Prec::Cmp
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
