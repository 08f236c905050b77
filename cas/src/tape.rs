//! Flat SSA programs ("Tapes") compiled from the DAG, and their interpreter.
//!
//! Register layout: inputs `0..n_inputs`, then constants, then one register per instruction in
//! order (instruction `i` writes register `first_op_register() + i`; operands always name earlier
//! registers). Compilation lowers n-ary sums and products into binary operations (a term with
//! coefficient −1 becomes a subtraction, negative powers become divisions), numbers every value
//! (instructions with the same operator and operands are emitted once: common-subexpression
//! elimination on top of the DAG's hash-consing), and removes instructions that no output uses.
//!
//! The interpreter evaluates all outputs in one pass over a caller-owned [`TapeWorkspace`]; it
//! allocates nothing per call. This Tape is also the input of every code generator.

use crate::expr::{CmpOp, Context, ExprId, Fn1, Fn2, Node, SymId};
use crate::num::Num;
use rustc_hash::FxHashMap;
use std::collections::BTreeMap;
use std::fmt;

/// A register index.
pub type Reg = u32;

/// One instruction; operands are registers.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug)]
pub enum Op {
    /// `a + b`
    Add(Reg, Reg),
    /// `a − b`
    Sub(Reg, Reg),
    /// `a · b`
    Mul(Reg, Reg),
    /// `a / b`
    Div(Reg, Reg),
    /// `−a`
    Neg(Reg),
    /// `a · a`
    Square(Reg),
    /// `1 / a`
    Recip(Reg),
    /// `√a`
    Sqrt(Reg),
    /// `a^n` for an integer `n` (|n| ≥ 3), as [`crate::numeric::powi`].
    PowI(Reg, i32),
    /// `a^b` for a general exponent, as [`crate::numeric::pow`].
    PowF(Reg, Reg),
    /// Unary function.
    Fn1(Fn1, Reg),
    /// Binary function.
    Fn2(Fn2, Reg, Reg),
    /// Stumpff function `c_n(a)`.
    Stumpff(u32, Reg),
    /// Comparison (1.0 or 0.0).
    Cmp(CmpOp, Reg, Reg),
    /// `select(c, a, b)`.
    Select(Reg, Reg, Reg),
}

impl Op {
    /// Short name of the operator, for statistics.
    pub fn kind(&self) -> &'static str {
        match self {
            Op::Add(..) => "add",
            Op::Sub(..) => "sub",
            Op::Mul(..) => "mul",
            Op::Div(..) => "div",
            Op::Neg(..) => "neg",
            Op::Square(..) => "square",
            Op::Recip(..) => "recip",
            Op::Sqrt(..) => "sqrt",
            Op::PowI(..) => "powi",
            Op::PowF(..) => "powf",
            Op::Fn1(f, _) => f.name(),
            Op::Fn2(f, ..) => f.name(),
            Op::Stumpff(..) => "stumpff",
            Op::Cmp(..) => "cmp",
            Op::Select(..) => "select",
        }
    }

    fn map_regs(self, mut f: impl FnMut(Reg) -> Reg) -> Op {
        match self {
            Op::Add(a, b) => Op::Add(f(a), f(b)),
            Op::Sub(a, b) => Op::Sub(f(a), f(b)),
            Op::Mul(a, b) => Op::Mul(f(a), f(b)),
            Op::Div(a, b) => Op::Div(f(a), f(b)),
            Op::Neg(a) => Op::Neg(f(a)),
            Op::Square(a) => Op::Square(f(a)),
            Op::Recip(a) => Op::Recip(f(a)),
            Op::Sqrt(a) => Op::Sqrt(f(a)),
            Op::PowI(a, n) => Op::PowI(f(a), n),
            Op::PowF(a, b) => Op::PowF(f(a), f(b)),
            Op::Fn1(g, a) => Op::Fn1(g, f(a)),
            Op::Fn2(g, a, b) => Op::Fn2(g, f(a), f(b)),
            Op::Stumpff(n, a) => Op::Stumpff(n, f(a)),
            Op::Cmp(c, a, b) => Op::Cmp(c, f(a), f(b)),
            Op::Select(c, a, b) => Op::Select(f(c), f(a), f(b)),
        }
    }

    /// Calls `f` on each operand register.
    pub fn for_each_operand(&self, mut f: impl FnMut(Reg)) {
        let _ = self.map_regs(|r| {
            f(r);
            r
        });
    }
}

/// Why a Tape could not be compiled or run.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum TapeError {
    /// An output depends on a symbol that is not among the Tape's inputs.
    UnboundSymbol(String),
    /// A slice passed to the interpreter has the wrong length.
    Dimension {
        /// What was being passed (`"inputs"` or `"outputs"`).
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Actual length.
        got: usize,
    },
}

impl fmt::Display for TapeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            TapeError::UnboundSymbol(s) => write!(f, "symbol `{s}` is used but is not an input of the tape"),
            TapeError::Dimension { what, expected, got } => {
                write!(f, "wrong number of {what}: expected {expected}, got {got}")
            }
        }
    }
}

impl std::error::Error for TapeError {}

/// A compiled, flat program computing several outputs from several inputs.
#[derive(Clone, Debug, PartialEq)]
pub struct Tape {
    inputs: Vec<SymId>,
    input_names: Vec<String>,
    constants: Vec<f64>,
    ops: Vec<Op>,
    outputs: Vec<Reg>,
    dag_nodes: usize,
}

/// Size figures of a Tape.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TapeStats {
    /// Distinct DAG nodes reachable from the outputs (before lowering).
    pub dag_nodes: usize,
    /// Number of inputs.
    pub inputs: usize,
    /// Number of distinct constants.
    pub constants: usize,
    /// Number of instructions.
    pub ops: usize,
    /// Number of outputs.
    pub outputs: usize,
    /// Instructions by operator.
    pub by_kind: BTreeMap<&'static str, usize>,
}

impl fmt::Display for TapeStats {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} DAG nodes -> {} ops ({} inputs, {} constants, {} outputs):",
            self.dag_nodes, self.ops, self.inputs, self.constants, self.outputs
        )?;
        for (k, n) in &self.by_kind {
            write!(f, " {k} {n}")?;
        }
        Ok(())
    }
}

struct Lowering<'c> {
    ctx: &'c Context,
    n_inputs: u32,
    constants: Vec<f64>,
    const_regs: FxHashMap<u64, Reg>,
    ops: Vec<Op>,
    numbering: FxHashMap<Op, Reg>,
    reg_of: FxHashMap<ExprId, Reg>,
}

impl Lowering<'_> {
    fn constant(&mut self, x: f64) -> Reg {
        let key = x.to_bits();
        if let Some(&r) = self.const_regs.get(&key) {
            return r;
        }
        let r = self.n_inputs + self.constants.len() as Reg;
        self.constants.push(x);
        self.const_regs.insert(key, r);
        r
    }

    /// Emits `op` (or reuses an identical earlier instruction). Registers of instructions are
    /// provisional here (tagged with the high bit) and fixed once the constant count is known.
    fn emit(&mut self, op: Op) -> Reg {
        if let Some(&r) = self.numbering.get(&op) {
            return r;
        }
        let r = OP_TAG | self.ops.len() as Reg;
        self.ops.push(op);
        self.numbering.insert(op, r);
        r
    }

    fn reg(&self, e: ExprId) -> Reg {
        self.reg_of[&e]
    }

    /// `b^k` for a positive integer `k`.
    fn pos_power(&mut self, b: Reg, k: i64) -> Reg {
        match k {
            1 => b,
            2 => self.emit(Op::Square(b)),
            _ => self.emit(Op::PowI(b, k as i32)),
        }
    }

    fn product(&mut self, regs: &[Reg]) -> Option<Reg> {
        let mut it = regs.iter().copied();
        let first = it.next()?;
        Some(it.fold(first, |acc, r| self.emit(Op::Mul(acc, r))))
    }

    fn lower(&mut self, id: ExprId) -> Result<Reg, TapeError> {
        let ctx = self.ctx;
        Ok(match ctx.node(id) {
            Node::Num(n) => self.constant(n.to_f64()),
            Node::Sym(_) => unreachable!("symbols are bound before lowering"),
            Node::Add(xs) => {
                let mut acc: Option<Reg> = None;
                for &t in xs.iter() {
                    let (neg, r) = match ctx.node(t) {
                        Node::Mul(fs) if ctx.as_num(fs[0]) == Some(Num::MINUS_ONE) => {
                            (true, self.mul_factors(&fs[1..], None))
                        }
                        _ => (false, self.reg(t)),
                    };
                    acc = Some(match (acc, neg) {
                        (None, false) => r,
                        (None, true) => self.emit(Op::Neg(r)),
                        (Some(a), false) => self.emit(Op::Add(a, r)),
                        (Some(a), true) => self.emit(Op::Sub(a, r)),
                    });
                }
                acc.expect("sums have at least two terms")
            }
            Node::Mul(fs) => match ctx.as_num(fs[0]) {
                Some(c) => self.mul_factors(&fs[1..], Some(c.to_f64())),
                None => self.mul_factors(fs, None),
            },
            Node::Pow(b, e) => {
                let rb = self.reg(*b);
                match ctx.as_num(*e).map(|n| (n, n.as_i64())) {
                    Some((_, Some(k))) if k > 0 && k <= 64 => self.pos_power(rb, k),
                    Some((_, Some(k))) if (-64..0).contains(&k) => {
                        let p = self.pos_power(rb, -k);
                        self.emit(Op::Recip(p))
                    }
                    Some((n, _)) if n.to_f64() == 0.5 => self.emit(Op::Sqrt(rb)),
                    Some((n, _)) if n.to_f64() == -0.5 => {
                        let s = self.emit(Op::Sqrt(rb));
                        self.emit(Op::Recip(s))
                    }
                    _ => {
                        let re = self.reg(*e);
                        self.emit(Op::PowF(rb, re))
                    }
                }
            }
            Node::Fn1(f, a) => {
                let ra = self.reg(*a);
                self.emit(Op::Fn1(*f, ra))
            }
            Node::Fn2(f, a, b) => {
                let (ra, rb) = (self.reg(*a), self.reg(*b));
                self.emit(Op::Fn2(*f, ra, rb))
            }
            Node::Stumpff(n, s) => {
                let rs = self.reg(*s);
                self.emit(Op::Stumpff(*n, rs))
            }
            Node::Cmp(op, a, b) => {
                let (ra, rb) = (self.reg(*a), self.reg(*b));
                self.emit(Op::Cmp(*op, ra, rb))
            }
            Node::Select(c, a, b) => {
                let (rc, ra, rb) = (self.reg(*c), self.reg(*a), self.reg(*b));
                self.emit(Op::Select(rc, ra, rb))
            }
        })
    }

    /// `coeff · Π factors`, with factors of negative integer power moved to a denominator.
    fn mul_factors(&mut self, fs: &[ExprId], coeff: Option<f64>) -> Reg {
        let ctx = self.ctx;
        let mut num: Vec<Reg> = Vec::with_capacity(fs.len());
        let mut den: Vec<Reg> = Vec::new();
        for &f in fs {
            if let Node::Pow(b, e) = ctx.node(f) {
                if let Some(k) = ctx.as_num(*e).and_then(|n| n.as_i64()) {
                    if (-64..0).contains(&k) {
                        let rb = self.reg(*b);
                        let p = self.pos_power(rb, -k);
                        den.push(p);
                        continue;
                    }
                }
            }
            num.push(self.reg(f));
        }
        let n = self.product(&num);
        let d = self.product(&den);
        let value = match (n, d) {
            (Some(n), Some(d)) => self.emit(Op::Div(n, d)),
            (Some(n), None) => n,
            (None, Some(d)) => {
                return match coeff {
                    Some(-1.0) => {
                        let r = self.emit(Op::Recip(d));
                        self.emit(Op::Neg(r))
                    }
                    Some(c) => {
                        let rc = self.constant(c);
                        self.emit(Op::Div(rc, d))
                    }
                    None => self.emit(Op::Recip(d)),
                };
            }
            (None, None) => return self.constant(coeff.unwrap_or(1.0)),
        };
        match coeff {
            None => value,
            Some(-1.0) => self.emit(Op::Neg(value)),
            Some(c) => {
                let rc = self.constant(c);
                self.emit(Op::Mul(rc, value))
            }
        }
    }
}

const OP_TAG: Reg = 1 << 31;

impl Tape {
    /// Compiles `outputs` as functions of `inputs` (in that order). Fails when an output uses a
    /// symbol that is not an input.
    pub fn compile(ctx: &Context, outputs: &[ExprId], inputs: &[SymId]) -> Result<Tape, TapeError> {
        let order = ctx.reachable(outputs);
        let mut low = Lowering {
            ctx,
            n_inputs: inputs.len() as Reg,
            constants: Vec::new(),
            const_regs: FxHashMap::default(),
            ops: Vec::new(),
            numbering: FxHashMap::default(),
            reg_of: FxHashMap::default(),
        };
        let input_pos: FxHashMap<SymId, Reg> = inputs.iter().enumerate().map(|(i, &s)| (s, i as Reg)).collect();
        for &id in &order {
            let r = match ctx.node(id) {
                Node::Sym(s) => {
                    *input_pos.get(s).ok_or_else(|| TapeError::UnboundSymbol(ctx.symbol_name(*s).to_string()))?
                }
                _ => low.lower(id)?,
            };
            low.reg_of.insert(id, r);
        }
        let out_regs: Vec<Reg> = outputs.iter().map(|o| low.reg_of[o]).collect();

        // Dead-code removal and final register numbering.
        let n_fixed = low.n_inputs + low.constants.len() as Reg;
        let mut live = vec![false; low.ops.len()];
        let mut stack: Vec<usize> =
            out_regs.iter().filter(|r| *r & OP_TAG != 0).map(|r| (r & !OP_TAG) as usize).collect();
        while let Some(i) = stack.pop() {
            if live[i] {
                continue;
            }
            live[i] = true;
            low.ops[i].for_each_operand(|r| {
                if r & OP_TAG != 0 {
                    stack.push((r & !OP_TAG) as usize)
                }
            });
        }
        let mut new_index = vec![Reg::MAX; low.ops.len()];
        let mut ops = Vec::with_capacity(low.ops.len());
        for (i, op) in low.ops.iter().enumerate() {
            if live[i] {
                new_index[i] = ops.len() as Reg;
                ops.push(*op);
            }
        }
        let fix = |r: Reg| if r & OP_TAG != 0 { n_fixed + new_index[(r & !OP_TAG) as usize] } else { r };
        let ops: Vec<Op> = ops.into_iter().map(|op| op.map_regs(fix)).collect();
        let outputs = out_regs.into_iter().map(fix).collect();
        Ok(Tape {
            inputs: inputs.to_vec(),
            input_names: inputs.iter().map(|&s| ctx.symbol_name(s).to_string()).collect(),
            constants: low.constants,
            ops,
            outputs,
            dag_nodes: order.len(),
        })
    }

    /// The input symbols, in register order.
    pub fn inputs(&self) -> &[SymId] {
        &self.inputs
    }

    /// The input symbols' names, in register order.
    pub fn input_names(&self) -> &[String] {
        &self.input_names
    }

    /// Constant values, held in registers `n_inputs ..`.
    pub fn constants(&self) -> &[f64] {
        &self.constants
    }

    /// The instructions; instruction `i` writes register [`Tape::first_op_register`]` + i`.
    pub fn ops(&self) -> &[Op] {
        &self.ops
    }

    /// Registers holding the outputs.
    pub fn outputs(&self) -> &[Reg] {
        &self.outputs
    }

    /// Number of inputs.
    pub fn n_inputs(&self) -> usize {
        self.inputs.len()
    }

    /// Number of outputs.
    pub fn n_outputs(&self) -> usize {
        self.outputs.len()
    }

    /// The register written by the first instruction.
    pub fn first_op_register(&self) -> Reg {
        (self.inputs.len() + self.constants.len()) as Reg
    }

    /// Total register count.
    pub fn n_registers(&self) -> usize {
        self.inputs.len() + self.constants.len() + self.ops.len()
    }

    /// Node and operation counts.
    pub fn stats(&self) -> TapeStats {
        let mut by_kind = BTreeMap::new();
        for op in &self.ops {
            *by_kind.entry(op.kind()).or_insert(0) += 1;
        }
        TapeStats {
            dag_nodes: self.dag_nodes,
            inputs: self.inputs.len(),
            constants: self.constants.len(),
            ops: self.ops.len(),
            outputs: self.outputs.len(),
            by_kind,
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::{Context, Tape};

    #[test]
    fn shared_subexpressions_are_computed_once() {
        let mut c = Context::new();
        let x = c.symbol("x");
        let y = c.symbol("y");
        let s = c.add2(x, y);
        let sn = c.sin(s);
        let f1 = c.mul2(sn, x);
        let f2 = c.mul2(sn, y);
        let ins = [c.as_sym(x).unwrap(), c.as_sym(y).unwrap()];
        let t = Tape::compile(&c, &[f1, f2], &ins).unwrap();
        let st = t.stats();
        assert_eq!(st.by_kind["sin"], 1);
        assert_eq!(st.ops, 4);
        let v = t.eval_vec(&[0.3, 0.4]).unwrap();
        assert!((v[0] - 0.7f64.sin() * 0.3).abs() < 1e-15);
        assert!((v[1] - 0.7f64.sin() * 0.4).abs() < 1e-15);
    }

    #[test]
    fn unbound_symbol_is_an_error() {
        let mut c = Context::new();
        let x = c.symbol("x");
        assert!(Tape::compile(&c, &[x], &[]).is_err());
    }
}
