//! The WGSL (`f32`) printer; see the [module docs](super) for the conventions.

use super::c::c_like_op;
use super::{select_chain, small_int_exponent, Exp, Mode, NameCache, Out, Prec, Style, Term};
use crate::expr::{CmpOp, Context, ExprId, Fn1, Fn2, SymId};
use crate::num::Num;

pub(super) struct Wgsl<'a> {
    pub(super) names: NameCache<'a>,
}

/// The `f32` nearest to `x`, as the shortest decimal that reads back as it (`{:?}` of the
/// `f32`, which always has a `.` or an exponent), or a bit pattern for non-finite values.
fn f32_text(x: f64) -> String {
    let y = x as f32;
    if y.is_nan() {
        "bitcast<f32>(0x7fc00000u)".to_string()
    } else if y.is_infinite() {
        // Negative values reach here as magnitudes; the sign is printed by the caller.
        "bitcast<f32>(0x7f800000u)".to_string()
    } else {
        format!("{y:?}")
    }
}

impl Wgsl<'_> {
    fn call1(&mut self, name: &'static str, a: ExprId, out: &mut Out) -> Prec {
        out.call(name, &[a])
    }
}

impl Style for Wgsl<'_> {
    fn split_rational(&self) -> bool {
        false
    }

    fn symbol(&mut self, ctx: &Context, s: SymId) -> String {
        self.names.get(ctx, s)
    }

    fn literal(&mut self, n: Num, _mode: Mode, out: &mut Out) -> Prec {
        out.t(f32_text(n.to_f64()));
        Prec::Atom
    }

    fn power(&mut self, ctx: &Context, base: ExprId, exp: Exp, mode: Mode, out: &mut Out) -> Prec {
        match exp {
            Exp::Num(e) if e.to_f64() == 1.0 => super::expand(self, ctx, Term::Node(base), mode, out),
            Exp::Num(e) if e.to_f64() == 0.5 => self.call1("sqrt(", base, out),
            Exp::Num(e) => {
                let v = e.to_f64();
                if v == v.trunc() && v.is_finite() {
                    // WGSL's pow(x, y) is undefined for x < 0: integer powers avoid it.
                    if let Some(n) = small_int_exponent(e).filter(|n| (2..=4).contains(n)) {
                        for i in 0..n {
                            if i > 0 {
                                out.s(" * ");
                            }
                            out.node(base, Prec::Power, mode.num());
                        }
                        return Prec::Product;
                    }
                    let odd = v % 2.0 != 0.0;
                    if odd {
                        out.s("sign(");
                        out.node(base, Prec::Lowest, Mode::ARG);
                        out.s(") * ");
                    }
                    out.s("pow(abs(");
                    out.node(base, Prec::Lowest, Mode::ARG);
                    out.s("), ");
                    out.e(Term::Num(e), Prec::Lowest, Mode::ARG);
                    out.s(")");
                    return if odd { Prec::Product } else { Prec::Atom };
                }
                out.s("pow(");
                out.node(base, Prec::Lowest, Mode::ARG);
                out.s(", ");
                out.e(Term::Num(e), Prec::Lowest, Mode::ARG);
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
            Fn1::Abs => "abs(",
            Fn1::Sign => "sign(",
        };
        self.call1(name, a, out)
    }

    fn fn2(&mut self, _ctx: &Context, f: Fn2, a: ExprId, b: ExprId, _mode: Mode, out: &mut Out) -> Prec {
        let open = match f {
            Fn2::Atan2 => "atan2(",
            Fn2::Min => "min(",
            Fn2::Max => "max(",
        };
        out.call(open, &[a, b])
    }

    fn stumpff(&mut self, _ctx: &Context, n: u32, s: ExprId, _mode: Mode, out: &mut Out) -> Prec {
        out.call_t(format!("ocp_stumpff({n}u, "), &[s])
    }

    fn relation(&mut self, _ctx: &Context, op: CmpOp, a: ExprId, b: ExprId, out: &mut Out) -> Prec {
        out.infix(a, c_like_op(op), b)
    }

    fn cmp_number(&mut self, ctx: &Context, op: CmpOp, a: ExprId, b: ExprId, _mode: Mode, out: &mut Out) -> Prec {
        out.s("select(0.0, 1.0, ");
        self.relation(ctx, op, a, b, out);
        out.s(")");
        Prec::Atom
    }

    fn nonzero(&mut self, _ctx: &Context, c: ExprId, out: &mut Out) -> Prec {
        out.node(c, Prec::Sum, Mode::ARG);
        out.s(" != 0.0");
        Prec::Cmp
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
