//! The Tape interpreter — one, generic over the runtime's scalar ([`Real`]: `f64`, `f32`, SIMD
//! [`ocp_runtime::Lanes`]), spelled with the same runtime functions generated Rust calls
//! (`ocp_runtime::rt`), so the interpreter and generated code round identically, and a Tape can
//! run on lanes (one dispatch per instruction for [`ocp_runtime::lanes::LANES`] points).

use crate::numeric::{cmp, fn1, fn2};
use crate::tape::{Op, Tape, TapeError};
use ocp_runtime::rt::{self, Real};

/// Scratch registers of a Tape's interpreter for scalar `R` (constants preloaded); create once
/// with [`Registers::new`] (or [`Tape::workspace`] for `f64`) and reuse.
#[derive(Clone, Debug)]
pub struct Registers<R> {
    regs: Vec<R>,
}

/// The `f64` registers of [`Tape::eval`].
pub type TapeWorkspace = Registers<f64>;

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

impl Tape {
    /// A workspace for this Tape (constants preloaded).
    pub fn workspace(&self) -> TapeWorkspace {
        Registers::new(self)
    }

    /// Evaluates every output at `inputs` into `outputs`, checking the lengths (a workspace of
    /// another Tape is replaced). Allocation-free when the workspace fits.
    pub fn eval(&self, inputs: &[f64], outputs: &mut [f64], ws: &mut TapeWorkspace) -> Result<(), TapeError> {
        if inputs.len() != self.n_inputs() {
            return Err(TapeError::Dimension { what: "inputs", expected: self.n_inputs(), got: inputs.len() });
        }
        if outputs.len() != self.n_outputs() {
            return Err(TapeError::Dimension { what: "outputs", expected: self.n_outputs(), got: outputs.len() });
        }
        if ws.regs.len() != self.n_registers() {
            *ws = self.workspace();
        }
        self.eval_in(inputs, outputs, ws);
        Ok(())
    }

    /// Evaluates every output at `inputs` into `outputs` on any [`Real`]; `regs` must come from
    /// [`Registers::new`] for this Tape (the lengths are the caller's contract, checked in debug
    /// builds; [`Tape::eval`] checks them).
    #[inline]
    pub fn eval_in<R: Real>(&self, inputs: &[R], outputs: &mut [R], regs: &mut Registers<R>) {
        debug_assert_eq!(inputs.len(), self.n_inputs());
        debug_assert_eq!(outputs.len(), self.n_outputs());
        debug_assert_eq!(regs.regs.len(), self.n_registers());
        let regs = &mut regs.regs;
        regs[..inputs.len()].copy_from_slice(inputs);
        let base = self.first_op_register() as usize;
        for (i, op) in self.ops().iter().enumerate() {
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
                Op::Fn1(f, a) => fn1(f, g(a)),
                Op::Fn2(f, a, b) => fn2(f, g(a), g(b)),
                Op::Stumpff(n, a) => rt::stumpff(n, g(a)),
                Op::Cmp(c, a, b) => cmp(c, g(a), g(b)),
                Op::Select(c, a, b) => rt::select(g(c), g(a), g(b)),
            };
            regs[base + i] = v;
        }
        for (o, &r) in outputs.iter_mut().zip(self.outputs()) {
            *o = regs[r as usize];
        }
    }

    /// Convenience: evaluates into a new vector (allocates; use [`Tape::eval`] in loops).
    pub fn eval_vec(&self, inputs: &[f64]) -> Result<Vec<f64>, TapeError> {
        let mut ws = self.workspace();
        let mut out = vec![0.0; self.n_outputs()];
        self.eval(inputs, &mut out, &mut ws)?;
        Ok(out)
    }

    /// Evaluates at many points: `inputs` holds `n_points × n_inputs` values row by row and
    /// `outputs` receives `n_points × n_outputs`.
    pub fn eval_batch(&self, inputs: &[f64], outputs: &mut [f64], ws: &mut TapeWorkspace) -> Result<(), TapeError> {
        let (ni, no) = (self.n_inputs().max(1), self.n_outputs());
        let points = if self.n_inputs() == 0 { outputs.len() / no.max(1) } else { inputs.len() / ni };
        if self.n_inputs() != 0 && inputs.len() != points * ni {
            return Err(TapeError::Dimension { what: "inputs", expected: points * ni, got: inputs.len() });
        }
        if outputs.len() != points * no {
            return Err(TapeError::Dimension { what: "outputs", expected: points * no, got: outputs.len() });
        }
        for p in 0..points {
            let inp = if self.n_inputs() == 0 { &[][..] } else { &inputs[p * ni..(p + 1) * ni] };
            self.eval(inp, &mut outputs[p * no..(p + 1) * no], ws)?;
        }
        Ok(())
    }
}
