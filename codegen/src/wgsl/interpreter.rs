//! A Tape run by a small WGSL interpreter instead of straight-line code, for kernels too large
//! for shader compilers: llvmpipe (Mesa's software Vulkan) had not compiled the orange arm's
//! 90k-instruction straight-line `dynamics_terms` after 14 minutes, while the interpreter's
//! shader is a few hundred lines whatever the Tape.
//!
//! # Program
//!
//! [`encode`] appends the Tape to the module's program, a `u32` array the shader reads from a
//! storage buffer (`ocp_prog`):
//!
//! ```text
//! [ instructions: 4 words each | segments: 3 words each | constants: f32 bits | outputs ]
//! ```
//!
//! An instruction is `[opcode | dst << 8, a, b, w3]`: `a`, `b` are registers (a unary operation
//! repeats `a` so every read stays in range), `w3` is the third register of `select`, the
//! exponent of `powi` (`i32` bits) or the order of the Stumpff function. Registers are numbered
//! like the Tape's — inputs, then constants, then instruction results — except that results
//! share registers by liveness: an instruction's register is reused once its last reader has
//! read it (the interpreter reads every operand before it writes), and outputs keep theirs to
//! the end. The orange arm's `dynamics_terms` needs 3 404 registers instead of 90k.
//!
//! # Segments: llvmpipe's loop limit
//!
//! llvmpipe runs both sides of every branch under lane masks and every loop body at least
//! once, and it stops *all* loops of one shader invocation, without an error, once they have
//! iterated 65 535 times together (Mesa's `LP_MAX_TGSI_LOOP_ITERATIONS`). An interpreter whose
//! `switch` holds the Stumpff function (which loops) would spend that budget within 13 000
//! instructions. So the program is cut into **segments**: a run of instructions whose helpers
//! do not loop, padded with no-ops (additions into a scratch register) to a multiple of
//! [`UNROLL`] and run [`UNROLL`] instructions per loop iteration, followed by at most one
//! *looping* instruction (`powi`, `pow`, Stumpff) run by a second `switch`. A segment is
//! `[run start, run end, looping instruction or u32::MAX]` (word offsets). The orange arm's
//! `dynamics_terms` (89 831 instructions, 170 of them looping) then costs about 18 000 loop
//! iterations per evaluation.
//!
//! # Registers
//!
//! Each invocation keeps its registers in the read-write storage buffer `ocp_regs`,
//! interleaved so that neighbouring invocations touch neighbouring words: register `k` of
//! invocation `i` is at `k · ocp_istride + ocp_ireg`. The entry point sets the private variables
//! `ocp_ireg` (its index) and `ocp_istride` (the number of invocations that may run) before the
//! first interpreted call; the buffer must hold `registers × ocp_istride` floats. The
//! declarations of both buffers and both variables are written by [`declarations`].
//!
//! The interpreter computes exactly what the straight-line code of [`crate::wgsl`] computes for
//! each instruction (same helpers), except `powi` with |n| ≤ 4, which straight-line code
//! inlines as a product and the interpreter computes by binary powering (x⁴ = (x²)² instead of
//! ((x·x)·x)·x): the two differ by an `f32` rounding at most.

use super::convention::{params, with_offsets};
use super::helpers::{self, Helper};
use ocp_cas::print::spelling::WGSL;
use ocp_cas::{CmpOp, Fn1, Fn2, Op, Reg, Tape};
use ocp_dsl::kernels::Arg;
use std::fmt::Write as _;

/// Words per instruction.
pub const WORDS_PER_OP: usize = 4;

/// Instructions per iteration of the interpreter's inner loop (see the [module docs](self)).
pub const UNROLL: usize = 16;

/// The words of a segment: run start, run end, looping instruction (or [`NO_LOOPING_OP`]).
pub const WORDS_PER_SEGMENT: usize = 3;

/// The third word of a segment without a looping instruction.
pub const NO_LOOPING_OP: u32 = u32::MAX;

/// Where one encoded Tape lies in the program, and how many registers it needs.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct EncodedTape {
    /// Word offset of the first instruction.
    pub ops: usize,
    /// Number of instructions, padding included.
    pub n_ops: usize,
    /// Word offset of the segments.
    pub segments: usize,
    /// Number of segments.
    pub n_segments: usize,
    /// Word offset of the constants.
    pub constants: usize,
    /// Number of constants.
    pub n_constants: usize,
    /// Word offset of the output registers.
    pub outputs: usize,
    /// Number of inputs (registers `0..n_inputs`).
    pub n_inputs: usize,
    /// Registers per invocation.
    pub registers: usize,
    /// The opcodes of the runs, ascending (the first `switch` has a case for each).
    pub codes: Vec<u32>,
    /// The opcodes of the looping instructions, ascending (the second `switch`).
    pub looping_codes: Vec<u32>,
}

/// The opcode of an instruction (see the interpreter's `switch`).
fn opcode(op: &Op) -> u32 {
    match *op {
        Op::Add(..) => 0,
        Op::Sub(..) => 1,
        Op::Mul(..) => 2,
        Op::Div(..) => 3,
        Op::Neg(_) => 4,
        Op::Square(_) => 5,
        Op::Recip(_) => 6,
        Op::Sqrt(_) => 7,
        Op::PowI(..) => 8,
        Op::PowF(..) => 9,
        Op::Fn1(f, _) => match f {
            Fn1::Sin => 10,
            Fn1::Cos => 11,
            Fn1::Tan => 12,
            Fn1::Exp => 13,
            Fn1::Log => 14,
            Fn1::Abs => 15,
            Fn1::Sign => 16,
        },
        Op::Fn2(f, ..) => match f {
            Fn2::Atan2 => 17,
            Fn2::Min => 18,
            Fn2::Max => 19,
        },
        Op::Stumpff(..) => 20,
        Op::Cmp(c, ..) => match c {
            CmpOp::Lt => 21,
            CmpOp::Le => 22,
            CmpOp::Gt => 23,
            CmpOp::Ge => 24,
            CmpOp::Eq => 25,
            CmpOp::Ne => 26,
        },
        Op::Select(..) => 27,
    }
}

/// An instruction of each opcode, on the registers 0 and 1 (2 the condition of `select`).
const OPS: [Op; 28] = [
    Op::Add(0, 1),
    Op::Sub(0, 1),
    Op::Mul(0, 1),
    Op::Div(0, 1),
    Op::Neg(0),
    Op::Square(0),
    Op::Recip(0),
    Op::Sqrt(0),
    Op::PowI(0, 0),
    Op::PowF(0, 1),
    Op::Fn1(Fn1::Sin, 0),
    Op::Fn1(Fn1::Cos, 0),
    Op::Fn1(Fn1::Tan, 0),
    Op::Fn1(Fn1::Exp, 0),
    Op::Fn1(Fn1::Log, 0),
    Op::Fn1(Fn1::Abs, 0),
    Op::Fn1(Fn1::Sign, 0),
    Op::Fn2(Fn2::Atan2, 0, 1),
    Op::Fn2(Fn2::Min, 0, 1),
    Op::Fn2(Fn2::Max, 0, 1),
    Op::Stumpff(0, 0),
    Op::Cmp(CmpOp::Lt, 0, 1),
    Op::Cmp(CmpOp::Le, 0, 1),
    Op::Cmp(CmpOp::Gt, 0, 1),
    Op::Cmp(CmpOp::Ge, 0, 1),
    Op::Cmp(CmpOp::Eq, 0, 1),
    Op::Cmp(CmpOp::Ne, 0, 1),
    Op::Select(2, 0, 1),
];

/// The WGSL statement of opcode `code`: `ocp_a`, `ocp_b` are the operand values, `ocp_w3` the
/// fourth word, `ocp_r` the result (every local is `ocp_`-prefixed, so no argument group's name
/// is shadowed). The expressions are those of straight-line code (`Emitter::op_text`, both
/// spelled by the WGSL table of `ocp_cas::print::spelling`), with the exponent of `powi`, the
/// order of the Stumpff function and the condition of `select` read through `ocp_w3`.
fn statement(code: u32) -> String {
    let f = &WGSL.exact;
    let e = match OPS[code as usize] {
        Op::PowI(..) => f.powi.apply(&["ocp_a", "bitcast<i32>(ocp_w3)"]),
        Op::Stumpff(..) => f.stumpff.apply(&["ocp_w3", "ocp_a"]),
        Op::Select(..) => f.select.apply(&["ocp_regs[ocp_is * ocp_w3 + ocp_ir]", "ocp_a", "ocp_b"]),
        op => WGSL.instruction(&op, &|r, _| ["ocp_a", "ocp_b"][r as usize].to_string()),
    };
    format!("ocp_r = {e};")
}

/// Whether an opcode's helper loops (`powi`, `pow`, Stumpff): such instructions end a segment.
fn loops(code: u32) -> bool {
    matches!(code, 8 | 9 | 20)
}

/// The helpers that an opcode's statement calls.
pub(crate) fn helpers_of(code: u32) -> &'static [Helper] {
    helpers::helpers_of(&OPS[code as usize])
}

/// The register of each instruction's result after liveness-based reuse (numbered after the
/// inputs and constants), and the total register count.
fn allocate(tape: &Tape) -> (Vec<Reg>, usize) {
    let first = tape.first_op_register() as usize;
    let n_ops = tape.ops().len();
    // The last instruction reading each result; outputs live past the end (n_ops).
    let mut last: Vec<Option<usize>> = vec![None; n_ops];
    for (i, op) in tape.ops().iter().enumerate() {
        op.for_each_operand(|r| {
            if let Some(l) = (r as usize).checked_sub(first).and_then(|d| last.get_mut(d)) {
                *l = Some(i);
            }
        });
    }
    for &r in tape.outputs() {
        if let Some(l) = (r as usize).checked_sub(first).and_then(|d| last.get_mut(d)) {
            *l = Some(n_ops);
        }
    }
    let mut free: Vec<Reg> = Vec::new();
    let mut next = first as Reg;
    let mut slot: Vec<Reg> = Vec::with_capacity(n_ops);
    for (i, op) in tape.ops().iter().enumerate() {
        // Operands read for the last time here free their registers first, so the result may
        // take one of them (each operand freed once, even when it is read twice).
        let mut dying = [Reg::MAX; 3];
        let mut k = 0;
        op.for_each_operand(|r| {
            let d = (r as usize).wrapping_sub(first);
            if d < i && last[d] == Some(i) && !dying[..k].contains(&slot[d]) {
                dying[k] = slot[d];
                k += 1;
            }
        });
        free.extend_from_slice(&dying[..k]);
        let s = free.pop().unwrap_or_else(|| {
            next += 1;
            next - 1
        });
        slot.push(s);
        if last[i].is_none() {
            // Read by nothing (not even an output): the register is free again at once.
            free.push(s);
        }
    }
    (slot, (next as usize).max(first))
}

/// Appends `tape` to `program` (see the [module docs](self)) as segments; `Err` names a
/// register out of range (a malformed Tape).
pub fn encode(tape: &Tape, program: &mut Vec<u32>) -> Result<EncodedTape, String> {
    let n_reg = tape.n_registers();
    let first = tape.first_op_register() as usize;
    let mut bad = tape.outputs().iter().any(|&r| r as usize >= n_reg);
    for op in tape.ops() {
        op.for_each_operand(|r| bad |= r as usize >= n_reg);
    }
    if bad {
        return Err("an operand or output is out of range".into());
    }
    let (slot, used) = allocate(tape);
    // one more register: the no-ops' scratch
    let scratch = used as Reg;
    let registers = used + 1;
    if registers >= 1 << 24 {
        return Err(format!("{registers} registers do not fit the 24-bit destination field"));
    }
    let reg = |r: Reg| if (r as usize) < first { r } else { slot[r as usize - first] };
    let word = |w: usize| u32::try_from(w).map_err(|_| "the program exceeds 2^32 words".to_string());
    let ops = program.len();
    let mut segments: Vec<u32> = Vec::new();
    let mut run = program.len();
    let mut codes = vec![opcode(&Op::Add(0, 0))];
    let mut looping_codes = Vec::new();
    // Pads the current run to a multiple of UNROLL instructions with no-ops.
    let pad = |program: &mut Vec<u32>, run: usize| {
        while !(program.len() - run).is_multiple_of(WORDS_PER_OP * UNROLL) {
            program.extend_from_slice(&[opcode(&Op::Add(0, 0)) | (scratch << 8), scratch, scratch, 0]);
        }
    };
    for (i, op) in tape.ops().iter().enumerate() {
        let mut operands = [0 as Reg; 3];
        let mut k = 0;
        op.for_each_operand(|r| {
            operands[k] = reg(r);
            k += 1;
        });
        let (a, b, w3) = match *op {
            Op::PowI(_, n) => (operands[0], operands[0], n as u32),
            Op::Stumpff(n, _) => (operands[0], operands[0], n),
            // select(c, a, b): the condition is the first operand
            Op::Select(..) => (operands[1], operands[2], operands[0]),
            _ => (operands[0], if k >= 2 { operands[1] } else { operands[0] }, 0),
        };
        let code = opcode(op);
        let words = [code | (slot[i] << 8), a, b, w3];
        if loops(code) {
            pad(program, run);
            let end = program.len();
            segments.extend_from_slice(&[word(run)?, word(end)?, word(end)?]);
            program.extend_from_slice(&words);
            run = program.len();
            looping_codes.push(code);
        } else {
            program.extend_from_slice(&words);
            codes.push(code);
        }
    }
    pad(program, run);
    segments.extend_from_slice(&[word(run)?, word(program.len())?, NO_LOOPING_OP]);
    let n_ops = (program.len() - ops) / WORDS_PER_OP;
    for v in [&mut codes, &mut looping_codes] {
        v.sort_unstable();
        v.dedup();
    }
    let seg = program.len();
    program.extend_from_slice(&segments);
    let constants = program.len();
    program.extend(tape.constants().iter().map(|&c| (c as f32).to_bits()));
    let outputs = program.len();
    program.extend(tape.outputs().iter().map(|&r| reg(r)));
    word(program.len())?;
    Ok(EncodedTape {
        ops,
        n_ops,
        segments: seg,
        n_segments: segments.len() / WORDS_PER_SEGMENT,
        constants,
        n_constants: tape.constants().len(),
        outputs,
        n_inputs: tape.n_inputs(),
        registers,
        codes,
        looping_codes,
    })
}

/// The module-level declarations the interpreted functions use: the program (`binding[0]`,
/// read-only) and register (`binding[1]`, read-write) storage buffers of group 0, and the
/// private variables the entry point sets.
pub fn declarations(bindings: [u32; 2]) -> String {
    format!(
        "// ---- Tape interpreter (ocp-codegen wgsl_interpreter.rs) ----
// The program: instructions [opcode | dst << 8, a, b, w3], constants, output registers.
@group(0) @binding({p}) var<storage, read> ocp_prog: array<u32>;
// Registers, interleaved: register k of invocation i at k * ocp_istride + ocp_ireg.
@group(0) @binding({r}) var<storage, read_write> ocp_regs: array<f32>;
// Set by the entry point before the first interpreted call.
var<private> ocp_ireg: u32;
var<private> ocp_istride: u32;

",
        p = bindings[0],
        r = bindings[1]
    )
}

/// A WGSL function `fname(ocp_pc, ocp_is, ocp_ir)` that runs the instruction at word `ocp_pc`
/// with a `switch` over `codes`.
fn step_function(fname: &str, codes: &[u32]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "fn {fname}(ocp_pc: u32, ocp_is: u32, ocp_ir: u32) {{
    let ocp_w0 = ocp_prog[ocp_pc];
    let ocp_a = ocp_regs[ocp_is * ocp_prog[ocp_pc + 1u] + ocp_ir];
    let ocp_b = ocp_regs[ocp_is * ocp_prog[ocp_pc + 2u] + ocp_ir];
    let ocp_w3 = ocp_prog[ocp_pc + 3u];
    var ocp_r: f32;
    switch (ocp_w0 & 0xffu) {{"
    );
    for &c in codes {
        let _ = writeln!(s, "        case {c}u: {{\n            {}\n        }}", statement(c));
    }
    s.push_str(
        "        default: {
            ocp_r = bitcast<f32>(0x7fc00000u);
        }
    }
    ocp_regs[ocp_is * (ocp_w0 >> 8u) + ocp_ir] = ocp_r;
}

",
    );
    s
}

/// The WGSL function `name` (the calling convention of [`crate::wgsl`]) that runs the encoded
/// Tape `enc`, with its instruction functions `ocp_step_<name>` and `ocp_looping_<name>`.
pub fn function(name: &str, inputs: &[Arg], outputs: &[Arg], enc: &EncodedTape) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "// One instruction of `{name}` (no looping helper): [opcode | dst << 8, a, b, w3] at word ocp_pc."
    );
    s.push_str(&step_function(&format!("ocp_step_{name}"), &enc.codes));
    if !enc.looping_codes.is_empty() {
        let _ = writeln!(s, "// One looping instruction of `{name}` (powi, pow, Stumpff).");
        s.push_str(&step_function(&format!("ocp_looping_{name}"), &enc.looping_codes));
    }
    let _ = writeln!(
        s,
        "// `{name}` by the Tape interpreter: {n} instructions in {g} segments from word {o}, {r} registers.",
        n = enc.n_ops,
        g = enc.n_segments,
        o = enc.ops,
        r = enc.registers
    );
    let _ = writeln!(s, "fn {name}({}) {{", params(inputs, outputs));
    s.push_str("    let ocp_ir = ocp_ireg;\n    let ocp_is = ocp_istride;\n");
    for (a, off) in with_offsets(inputs).filter(|(a, _)| a.len > 0) {
        let _ = writeln!(
            s,
            "    var ocp_in_{n} = {n};\n    for (var k = 0u; k < {l}u; k = k + 1u) {{\n        ocp_regs[ocp_is * ({off}u + k) + ocp_ir] = ocp_in_{n}[k];\n    }}",
            n = a.name,
            l = a.len
        );
    }
    if enc.n_constants > 0 {
        let _ = writeln!(
            s,
            "    for (var k = 0u; k < {nc}u; k = k + 1u) {{\n        ocp_regs[ocp_is * ({ni}u + k) + ocp_ir] = bitcast<f32>(ocp_prog[{c}u + k]);\n    }}",
            nc = enc.n_constants,
            ni = enc.n_inputs,
            c = enc.constants
        );
    }
    let _ = writeln!(
        s,
        "    for (var ocp_sg = {start}u; ocp_sg < {end}u; ocp_sg = ocp_sg + {WORDS_PER_SEGMENT}u) {{
        let ocp_hi = ocp_prog[ocp_sg + 1u];
        for (var ocp_pc = ocp_prog[ocp_sg]; ocp_pc < ocp_hi; ocp_pc = ocp_pc + {stride}u) {{",
        start = enc.segments,
        end = enc.segments + WORDS_PER_SEGMENT * enc.n_segments,
        stride = WORDS_PER_OP * UNROLL
    );
    for k in 0..UNROLL {
        let _ = writeln!(s, "            ocp_step_{name}(ocp_pc + {}u, ocp_is, ocp_ir);", WORDS_PER_OP * k);
    }
    s.push_str("        }\n");
    if !enc.looping_codes.is_empty() {
        let _ = writeln!(
            s,
            "        let ocp_lp = ocp_prog[ocp_sg + 2u];\n        if (ocp_lp != {NO_LOOPING_OP}u) {{\n            ocp_looping_{name}(ocp_lp, ocp_is, ocp_ir);\n        }}"
        );
    }
    s.push_str("    }\n");
    for (a, off) in with_offsets(outputs).filter(|(a, _)| a.len > 0) {
        let _ = writeln!(
            s,
            "    for (var k = 0u; k < {l}u; k = k + 1u) {{\n        (*{n})[k] = ocp_regs[ocp_is * ocp_prog[{o}u + k] + ocp_ir];\n    }}",
            n = a.name,
            l = a.len,
            o = enc.outputs + off
        );
    }
    s.push_str("}\n\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use ocp_cas::{numeric, Context};

    /// Runs an encoded program in `f64` the way the shader runs it in `f32` (same words, same
    /// register reuse), with the CAS's scalar semantics, so that the result can be compared
    /// bit for bit with `Tape::eval`.
    fn run(program: &[u32], enc: &EncodedTape, inputs: &[f64]) -> Vec<f64> {
        let mut r = vec![f64::NAN; enc.registers];
        r[..inputs.len()].copy_from_slice(inputs);
        for k in 0..enc.n_constants {
            r[enc.n_inputs + k] = f64::from(f32::from_bits(program[enc.constants + k]));
        }
        let mut order: Vec<usize> = Vec::new();
        for g in 0..enc.n_segments {
            let w = &program[enc.segments + WORDS_PER_SEGMENT * g..][..WORDS_PER_SEGMENT];
            assert!(((w[1] - w[0]) as usize).is_multiple_of(WORDS_PER_OP * UNROLL), "runs are padded");
            order.extend((w[0] as usize..w[1] as usize).step_by(WORDS_PER_OP));
            if w[2] != NO_LOOPING_OP {
                order.push(w[2] as usize);
            }
        }
        assert_eq!(order.len(), enc.n_ops, "the segments cover every instruction once");
        for pc in order {
            let w = &program[pc..][..WORDS_PER_OP];
            let (a, b, w3) = (r[w[1] as usize], r[w[2] as usize], w[3]);
            let fn1 = [Fn1::Sin, Fn1::Cos, Fn1::Tan, Fn1::Exp, Fn1::Log, Fn1::Abs, Fn1::Sign];
            let fn2 = [Fn2::Atan2, Fn2::Min, Fn2::Max];
            let cmp = [CmpOp::Lt, CmpOp::Le, CmpOp::Gt, CmpOp::Ge, CmpOp::Eq, CmpOp::Ne];
            let v = match w[0] & 0xff {
                0 => a + b,
                1 => a - b,
                2 => a * b,
                3 => a / b,
                4 => -a,
                5 => a * a,
                6 => 1.0 / a,
                7 => a.sqrt(),
                8 => numeric::powi(a, w3 as i32),
                9 => numeric::pow(a, b),
                c @ 10..=16 => numeric::fn1(fn1[c as usize - 10], a),
                c @ 17..=19 => numeric::fn2(fn2[c as usize - 17], a, b),
                20 => ocp_cas::arc::stumpff(w3, a),
                c @ 21..=26 => f64::from(u8::from(cmp[c as usize - 21].apply(a, b))),
                27 => {
                    if r[w3 as usize] != 0.0 {
                        a
                    } else {
                        b
                    }
                }
                c => panic!("no opcode {c}"),
            };
            r[(w[0] >> 8) as usize] = v;
        }
        (0..tape_outputs(program, enc)).map(|j| r[program[enc.outputs + j] as usize]).collect()
    }

    fn tape_outputs(program: &[u32], enc: &EncodedTape) -> usize {
        program.len() - enc.outputs
    }

    /// A Tape with long and short live ranges, repeated operands, a select, powers, an output
    /// that is an input and one that is a constant.
    fn sample() -> (Tape, Vec<f64>) {
        let mut c = Context::new();
        let x = c.symbol("x");
        let y = c.symbol("y");
        let mut v = vec![x, y];
        for i in 0..40 {
            let s = c.sin(v[i + 1]);
            let m = c.mul2(s, v[i]);
            let e = c.exp(m);
            let q = c.mul2(e, e);
            let w = c.add2(q, v[i / 3]);
            v.push(w);
        }
        let p = c.powi(v[20], 3);
        let cond = c.lt(x, y);
        let sel = c.select(cond, p, v[41]);
        let r = c.sqrt(v[30]);
        let d = c.div(r, v[35]);
        let half = c.rational(1, 2);
        let outs = [sel, d, v[40], x, half, v[2]];
        let syms = [c.as_sym(x).unwrap(), c.as_sym(y).unwrap()];
        (Tape::compile(&c, &outs, &syms).unwrap(), vec![0.3, -0.7])
    }

    /// The orange arm's right-hand side (89 831 instructions, 162 Stumpff functions), the Tape
    /// the interpreter exists for.
    #[test]
    fn the_orange_arm_runs_as_a_program() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../models/orange_arm.ocp");
        let text = std::fs::read_to_string(path).unwrap();
        let mut prog = ocp_dsl::check_source(&text).program.expect("the model checks");
        let model = prog.models[0].clone();
        let options = ocp_dsl::kernels::KernelOptions {
            jacobians: false,
            regressor: false,
            only: Some(vec![ocp_dsl::kernels::KernelKind::DynamicsTerms]),
            ..Default::default()
        };
        let mk = ocp_dsl::kernels::model_kernels(&mut prog.ctx, &model, &options).unwrap();
        let tape = &mk.kernel(ocp_dsl::kernels::KernelKind::DynamicsTerms).unwrap().tape;
        let mut program = Vec::new();
        let enc = encode(tape, &mut program).unwrap();
        // q, q̇, pressures, inputs (pressure references), parameters
        let inputs: Vec<f64> = (0..tape.n_inputs())
            .map(|i| match i {
                0..6 => 0.05 * (i as f64 - 2.5),
                6..12 => 0.1,
                _ if i < 24 + 12 => 2e5 + 1e3 * i as f64,
                _ => mk.info.param_defaults.get(i - 36).copied().unwrap_or(1.0),
            })
            .collect();
        let expected = tape.eval_vec(&inputs).unwrap();
        let got = run(&program, &enc, &inputs);
        for (j, (e, g)) in expected.iter().zip(&got).enumerate() {
            assert!((e - g).abs() <= 1e-6 * e.abs().max(1.0), "output {j}: tape {e} program {g}");
        }
        assert!(enc.registers < 4000, "{} registers", enc.registers);
        let looping: usize =
            tape.stats().by_kind.iter().filter(|(k, _)| ["powi", "powf", "stumpff"].contains(k)).map(|(_, n)| n).sum();
        assert_eq!(enc.n_segments, 1 + looping, "one segment per looping instruction, and the last");
    }

    #[test]
    fn model_kernels_run_as_programs_give_the_tape_values() {
        let text = "model arm3 { param m = 1.25 kg, l = 0.5 m\n input tau[3] in [-3, 3]\n gravity [0, -9.81, 0]
chain standard { for i in 0..3 { revolute { a = l, alpha = 0, d = 0, theta = 0, mass = m, com = [-l/2, 0, 0], inertia = [0, m*l^2/12, m*l^2/12], damping = 0.1 } } }
actuator torque(tau) }";
        let mut prog = ocp_dsl::check_source(text).program.expect("the text checks");
        let model = prog.models[0].clone();
        let mk = ocp_dsl::kernels::model_kernels(&mut prog.ctx, &model, &Default::default()).unwrap();
        let tape = &mk.kernel(ocp_dsl::kernels::KernelKind::DynamicsTerms).unwrap().tape;
        let mut program = Vec::new();
        let enc = encode(tape, &mut program).unwrap();
        let inputs: Vec<f64> = (0..tape.n_inputs()).map(|i| 0.3 + 0.17 * i as f64).collect();
        // the program's constants are the Tape's rounded to f32: evaluate the Tape on the same
        let expected = tape.eval_vec(&inputs).unwrap();
        let got = run(&program, &enc, &inputs);
        for (j, (e, g)) in expected.iter().zip(&got).enumerate() {
            assert!((e - g).abs() <= 1e-6 * e.abs().max(1.0), "output {j}: tape {e} program {g}");
        }
        assert!(enc.registers < tape.n_registers() / 2, "{} of {}", enc.registers, tape.n_registers());
    }

    #[test]
    fn every_opcode_has_its_instruction_and_statement() {
        for (c, op) in OPS.iter().enumerate() {
            assert_eq!(opcode(op) as usize, c);
        }
        assert_eq!(statement(18), "ocp_r = ocp_min(ocp_a, ocp_b);");
        assert_eq!(statement(27), "ocp_r = select(ocp_b, ocp_a, ocp_regs[ocp_is * ocp_w3 + ocp_ir] != 0.0f);");
    }

    #[test]
    fn encoded_programs_compute_what_the_tape_computes_in_fewer_registers() {
        let (tape, inputs) = sample();
        // constants are f32 in the program: compare against the Tape with f32-rounded constants
        assert!(tape.constants().iter().all(|&c| c as f32 as f64 == c), "the sample's constants are exact in f32");
        let mut program = vec![7, 7, 7];
        let enc = encode(&tape, &mut program).unwrap();
        assert_eq!(enc.ops, 3, "appended after what the program held");
        for inputs in [inputs, vec![-0.3, 0.7], vec![1.5, 0.25]] {
            let expected = tape.eval_vec(&inputs).unwrap();
            let got = run(&program, &enc, &inputs);
            for (e, g) in expected.iter().zip(&got) {
                assert!(e.to_bits() == g.to_bits(), "{expected:?} vs {got:?}");
            }
        }
        let first = tape.first_op_register() as usize;
        assert!(enc.registers < tape.n_registers(), "{} registers of {}", enc.registers, tape.n_registers());
        assert!(enc.registers > first);
        assert!(enc.codes.contains(&27) && enc.looping_codes == [8]);
        assert_eq!(enc.n_segments, 2, "one powi ends the first segment");
        assert!(enc.n_ops >= tape.ops().len());
    }
}
