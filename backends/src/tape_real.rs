//! The Tape interpreter over any [`Real`]: the instruction semantics of `ocp_cas::Tape::eval`,
//! spelled with the runtime functions generated Rust calls (`crate::runtime`), so that a Tape can
//! be evaluated on SIMD lanes ([`crate::lanes::Lanes`]: one dispatch per instruction for
//! [`crate::lanes::LANES`] points). For `f64` it rounds exactly as `Tape::eval` (tested).

use crate::runtime::{self as rt, Real};
use ocp_cas::tape::Op;
use ocp_cas::{CmpOp, Fn1, Fn2, Tape};

/// Registers of [`eval`] for one Tape (constants preloaded).
#[derive(Clone, Debug)]
pub struct Registers<R> {
    regs: Vec<R>,
}

impl<R: Real> Registers<R> {
    /// Registers for `tape`.
    pub fn new(tape: &Tape) -> Registers<R> {
        let mut regs = vec![R::ZERO; tape.n_registers()];
        let n = tape.n_inputs();
        for (r, &c) in regs[n..].iter_mut().zip(tape.constants()) {
            *r = R::lit(c);
        }
        Registers { regs }
    }
}

/// Evaluates every output of `tape` at `inputs` into `outputs`; `regs` must come from
/// [`Registers::new`] for this Tape (the lengths are the caller's contract, checked in debug
/// builds).
#[inline]
pub fn eval<R: Real>(tape: &Tape, inputs: &[R], outputs: &mut [R], regs: &mut Registers<R>) {
    debug_assert_eq!(inputs.len(), tape.n_inputs());
    debug_assert_eq!(outputs.len(), tape.n_outputs());
    debug_assert_eq!(regs.regs.len(), tape.n_registers());
    let regs = &mut regs.regs;
    regs[..inputs.len()].copy_from_slice(inputs);
    let base = tape.first_op_register() as usize;
    for (i, op) in tape.ops().iter().enumerate() {
        let g = |r: u32| regs[r as usize];
        let v = match *op {
            Op::Add(a, b) => g(a) + g(b),
            Op::Sub(a, b) => g(a) - g(b),
            Op::Mul(a, b) => g(a) * g(b),
            Op::Div(a, b) => g(a) / g(b),
            Op::Neg(a) => -g(a),
            Op::Square(a) => {
                let x = g(a);
                x * x
            }
            Op::Recip(a) => R::ONE / g(a),
            Op::Sqrt(a) => g(a).sqrt(),
            Op::PowI(a, n) => rt::powi(g(a), n),
            Op::PowF(a, b) => rt::pow(g(a), g(b)),
            Op::Fn1(f, a) => {
                let x = g(a);
                match f {
                    Fn1::Sin => x.sin(),
                    Fn1::Cos => x.cos(),
                    Fn1::Tan => x.tan(),
                    Fn1::Exp => x.exp(),
                    Fn1::Log => x.ln(),
                    Fn1::Abs => x.abs(),
                    Fn1::Sign => rt::sign(x),
                }
            }
            Op::Fn2(f, a, b) => match f {
                Fn2::Atan2 => g(a).atan2(g(b)),
                Fn2::Min => rt::min(g(a), g(b)),
                Fn2::Max => rt::max(g(a), g(b)),
            },
            Op::Stumpff(n, a) => rt::stumpff(n, g(a)),
            Op::Cmp(c, a, b) => {
                let (x, y) = (g(a), g(b));
                match c {
                    CmpOp::Lt => rt::lt(x, y),
                    CmpOp::Le => rt::le(x, y),
                    CmpOp::Gt => rt::gt(x, y),
                    CmpOp::Ge => rt::ge(x, y),
                    CmpOp::Eq => rt::eq(x, y),
                    CmpOp::Ne => rt::ne(x, y),
                }
            }
            Op::Select(c, a, b) => rt::select(g(c), g(a), g(b)),
        };
        regs[base + i] = v;
    }
    for (o, &r) in outputs.iter_mut().zip(tape.outputs()) {
        *o = regs[r as usize];
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lanes::{Lanes, LANES};
    use ocp_cas::Context;

    /// A Tape with every kind of instruction: wrapped angle errors, piecewise terms, powers.
    fn tape() -> Tape {
        let mut c = Context::new();
        let (x, y) = (c.symbol("x"), c.symbol("y"));
        let s = c.sin(x);
        let co = c.cos(y);
        let w = c.atan2(s, co);
        let sq = c.mul2(w, w);
        let d = c.div(x, y);
        let e = c.exp(d);
        let half = c.rational(1, 2);
        let p = c.pow(y, half);
        let ab = c.abs(x);
        let lt = c.lt(x, y);
        let sel = c.select(lt, e, p);
        let mn = c.min(ab, sq);
        let three = c.int(3);
        let cube = c.pow(x, three);
        let sum = c.add(&[sq, sel, mn, cube]);
        let ins = [c.as_sym(x).unwrap(), c.as_sym(y).unwrap()];
        Tape::compile(&c, &[sum, w], &ins).unwrap()
    }

    #[test]
    fn f64_rounds_as_the_cas_interpreter_and_lanes_agree_with_it() {
        let t = tape();
        let pts = [(0.3, 1.7), (-2.0, 0.5), (4.0, 2.0), (1e-3, 3.0), (-0.7, 0.9), (2.5, -1.2), (0.0, 1.0), (3.0, 3.0)];
        let mut r64 = Registers::<f64>::new(&t);
        let mut ws = t.workspace();
        let mut lanes_in = vec![Lanes::ZERO; 2];
        let mut want = vec![[0.0; 2]; pts.len()];
        for (k, &(x, y)) in pts.iter().enumerate() {
            let mut o = [0.0; 2];
            eval(&t, &[x, y], &mut o, &mut r64);
            let mut o_ref = [0.0; 2];
            t.eval(&[x, y], &mut o_ref, &mut ws).unwrap();
            for j in 0..2 {
                assert!(o[j].to_bits() == o_ref[j].to_bits() || (o[j].is_nan() && o_ref[j].is_nan()), "{x} {y}");
            }
            want[k] = o_ref;
        }
        let mut rl = Registers::<Lanes>::new(&t);
        for (c, chunk) in pts.chunks(LANES).enumerate() {
            for (l, &(x, y)) in chunk.iter().enumerate() {
                lanes_in[0].0[l] = x;
                lanes_in[1].0[l] = y;
            }
            let mut o = [Lanes::ZERO; 2];
            eval(&t, &lanes_in, &mut o, &mut rl);
            for l in 0..chunk.len() {
                for j in 0..2 {
                    let w = want[c * LANES + l][j];
                    assert!(
                        (o[j].0[l] - w).abs() <= 1e-14 * (1.0 + w.abs()) || (w.is_nan() && o[j].0[l].is_nan()),
                        "lane {l}: {} vs {w}",
                        o[j].0[l]
                    );
                }
            }
        }
    }
}
