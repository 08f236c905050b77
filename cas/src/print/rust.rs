//! The Rust (`f64`) printer; see the [module docs](super) for the conventions.

use super::{select_chain, small_int_exponent, Exp, Mode, NameCache, Out, Prec, Style, Term};
use crate::expr::{CmpOp, Context, ExprId, Fn1, Fn2, Node, SymId};
use crate::num::Num;

pub(super) struct Rust<'a> {
    pub(super) names: NameCache<'a>,
}

/// `{:?}` of an `f64` (always has a `.` or an exponent), or the named constant.
fn f64_text(x: f64, typed: bool) -> String {
    if x.is_nan() {
        "f64::NAN".to_string()
    } else if x.is_infinite() {
        "f64::INFINITY".to_string()
    } else if typed {
        format!("{x:?}_f64")
    } else {
        format!("{x:?}")
    }
}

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

impl Rust<'_> {
    fn method(&mut self, recv: ExprId, name: &'static str, out: &mut Out) -> Prec {
        out.node(recv, Prec::Atom, Mode::RECV);
        out.s(name);
        Prec::Atom
    }
}

impl Style for Rust<'_> {
    fn operand_mode(&self, ctx: &Context, operands: &[Term], mode: Mode) -> Mode {
        // Untyped literals unify with any typed operand; only an all-literal operation (say a
        // product of selects between constants) must type its literals itself.
        if mode.typed && operands.iter().any(|t| self_typed(ctx, t)) {
            Mode::ARG
        } else {
            mode.num()
        }
    }

    fn symbol(&mut self, ctx: &Context, s: SymId) -> String {
        self.names.get(ctx, s)
    }

    fn literal(&mut self, n: Num, mode: Mode, out: &mut Out) -> Prec {
        out.t(f64_text(n.to_f64(), mode.typed));
        Prec::Atom
    }

    fn power(&mut self, ctx: &Context, base: ExprId, exp: Exp, mode: Mode, out: &mut Out) -> Prec {
        match exp {
            Exp::Num(e) if e.to_f64() == 1.0 => super::expand(self, ctx, Term::Node(base), mode, out),
            Exp::Num(e) => {
                if let Some(n) = small_int_exponent(e) {
                    out.node(base, Prec::Atom, Mode::RECV);
                    out.t(format!(".powi({n})"));
                } else if e.to_f64() == 0.5 {
                    out.node(base, Prec::Atom, Mode::RECV);
                    out.s(".sqrt()");
                } else {
                    out.node(base, Prec::Atom, Mode::RECV);
                    out.s(".powf(");
                    out.e(Term::Num(e), Prec::Lowest, Mode::ARG);
                    out.s(")");
                }
                Prec::Atom
            }
            Exp::Node(e) => {
                out.node(base, Prec::Atom, Mode::RECV);
                out.s(".powf(");
                out.node(e, Prec::Lowest, Mode::ARG);
                out.s(")");
                Prec::Atom
            }
        }
    }

    fn fn1(&mut self, _ctx: &Context, f: Fn1, a: ExprId, _mode: Mode, out: &mut Out) -> Prec {
        let name = match f {
            Fn1::Sin => ".sin()",
            Fn1::Cos => ".cos()",
            Fn1::Tan => ".tan()",
            Fn1::Exp => ".exp()",
            Fn1::Log => ".ln()",
            Fn1::Abs => ".abs()",
            Fn1::Sign => {
                out.s("{ let v: f64 = ");
                out.node(a, Prec::Lowest, Mode::ARG);
                out.s("; if v == 0.0 { 0.0 } else { v.signum() } }");
                return Prec::Lowest;
            }
        };
        self.method(a, name, out)
    }

    fn fn2(&mut self, _ctx: &Context, f: Fn2, a: ExprId, b: ExprId, _mode: Mode, out: &mut Out) -> Prec {
        let name = match f {
            Fn2::Atan2 => ".atan2(",
            Fn2::Min => ".min(",
            Fn2::Max => ".max(",
        };
        out.node(a, Prec::Atom, Mode::RECV);
        out.s(name);
        out.node(b, Prec::Lowest, Mode::ARG);
        out.s(")");
        Prec::Atom
    }

    fn stumpff(&mut self, _ctx: &Context, n: u32, s: ExprId, _mode: Mode, out: &mut Out) -> Prec {
        out.call_t(format!("ocp_cas::arc::stumpff({n}, "), &[s])
    }

    fn relation(&mut self, _ctx: &Context, op: CmpOp, a: ExprId, b: ExprId, out: &mut Out) -> Prec {
        out.node(a, Prec::Sum, Mode::ARG);
        out.s(match op {
            CmpOp::Lt => " < ",
            CmpOp::Le => " <= ",
            CmpOp::Gt => " > ",
            CmpOp::Ge => " >= ",
            CmpOp::Eq => " == ",
            CmpOp::Ne => " != ",
        });
        out.node(b, Prec::Sum, Mode::ARG);
        Prec::Cmp
    }

    fn cmp_number(&mut self, ctx: &Context, op: CmpOp, a: ExprId, b: ExprId, mode: Mode, out: &mut Out) -> Prec {
        out.s("if ");
        self.relation(ctx, op, a, b, out);
        out.s(if mode.typed { " { 1.0_f64 } else { 0.0 }" } else { " { 1.0 } else { 0.0 }" });
        Prec::Lowest
    }

    fn nonzero(&mut self, _ctx: &Context, c: ExprId, out: &mut Out) -> Prec {
        out.node(c, Prec::Sum, Mode::ARG);
        out.s(" != 0.0");
        Prec::Cmp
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
