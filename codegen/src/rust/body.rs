//! The body of one part of a kernel: its instructions as `let`s (an instruction read once is
//! written into the expression that reads it), the values it loads from and saves to the
//! scratch array, its outputs.

use super::layout::{f64_expr, LINE_WIDTH};
use crate::split::SplitPlan;
use ocp_cas::print::spelling::RUST;
use ocp_cas::tape::{Op, Reg};
use ocp_cas::{Fn1, Fn2, Tape};
use ocp_dsl::kernels::Kernel;
use std::fmt::Write;

/// How deep single-read instructions are nested into the expression that reads them.
const MAX_NESTING: u8 = 8;

/// Names of a kernel's input groups and where each input register belongs.
pub(super) struct Operands<'k> {
    kernel: &'k Kernel,
    /// The Tape's inputs (registers `0..n_inputs`).
    pub(super) n_inputs: usize,
    /// The first instruction's register (constants are `n_inputs..base`).
    pub(super) base: usize,
    input_names: Vec<(&'static str, usize)>,
}

impl<'k> Operands<'k> {
    /// The operands of `kernel`'s Tape.
    pub(super) fn new(kernel: &'k Kernel) -> Self {
        let mut input_names = Vec::new();
        for a in &kernel.inputs {
            for i in 0..a.len {
                input_names.push((a.name, i));
            }
        }
        Operands {
            kernel,
            n_inputs: kernel.tape.n_inputs(),
            base: kernel.tape.first_op_register() as usize,
            input_names,
        }
    }

    /// Whether register `r` holds a constant.
    pub(super) fn is_const(&self, r: Reg) -> bool {
        let r = r as usize;
        r >= self.n_inputs && r < self.base
    }

    /// The operand text of register `r` (values of earlier parts are loaded into locals of the
    /// same name at the top of each part).
    pub(super) fn name(&self, r: Reg) -> String {
        let r = r as usize;
        if r < self.n_inputs {
            let (g, i) = self.input_names[r];
            format!("{g}[{i}]")
        } else if r < self.base {
            format!("k{}", r - self.n_inputs)
        } else {
            format!("t{}", r - self.base)
        }
    }
}

/// The Rust expression of `op` (spelled by the Rust table of `ocp_cas::print::spelling`), its
/// operands written by `name(r, operator)` (`operator`: the operand of an arithmetic operator
/// or a method's receiver, where a compound operand needs parentheses; not a function's
/// argument).
fn expr_of(op: &Op, name: &dyn Fn(Reg, bool) -> String) -> String {
    RUST.instruction(op, name)
}

/// `let kN = R::lit(…);` for the constants `used` of a part.
pub(super) fn const_lets(s: &mut String, used: &[bool], tape: &Tape) {
    for (j, (&u, &c)) in used.iter().zip(tape.constants()).enumerate() {
        if u {
            let _ = writeln!(s, "    let k{j} = R::lit({});", f64_expr(c));
        }
    }
}

/// `Some(a)` when instruction `i` is `atan2(sin a, cos a)` — an angle wrapped into (−π, π], the
/// usual form of angle errors in costs — with its sine and cosine in `part` (so `a` is in scope):
/// emitted as `rt::wrap_angle(a)`, a reduction by 2π instead of three transcendental functions.
/// The sine and cosine stay (unused, the compiler drops them).
fn wrapped_angle(tape: &Tape, i: usize, part: &std::ops::Range<usize>) -> Option<Reg> {
    let base = tape.first_op_register() as usize;
    let Op::Fn2(Fn2::Atan2, y, x) = tape.ops()[i] else { return None };
    let def = |r: Reg| (r as usize).checked_sub(base).filter(|j| part.contains(j)).map(|j| tape.ops()[j]);
    match (def(y)?, def(x)?) {
        (Op::Fn1(Fn1::Sin, a), Op::Fn1(Fn1::Cos, b)) if a == b => Some(a),
        _ => None,
    }
}

/// The sines and cosines of `part` read only by its [`wrapped_angle`]s (not outputs, not
/// `saved` for later parts): not emitted.
fn sines_only_wrapped(tape: &Tape, part: &std::ops::Range<usize>, saved: impl Fn(usize) -> bool) -> Vec<usize> {
    let wrapped: Vec<usize> = part.clone().filter(|&i| wrapped_angle(tape, i, part).is_some()).collect();
    if wrapped.is_empty() {
        return Vec::new();
    }
    let base = tape.first_op_register() as usize;
    let mut other_reads = vec![false; tape.ops().len()];
    for (i, op) in tape.ops().iter().enumerate() {
        if wrapped.binary_search(&i).is_err() {
            op.for_each_operand(|r| {
                if let Some(j) = (r as usize).checked_sub(base) {
                    other_reads[j] = true;
                }
            });
        }
    }
    for &r in tape.outputs() {
        if let Some(j) = (r as usize).checked_sub(base) {
            other_reads[j] = true;
        }
    }
    let mut out: Vec<usize> = wrapped
        .iter()
        .flat_map(|&i| match tape.ops()[i] {
            Op::Fn2(_, y, x) => vec![y as usize - base, x as usize - base],
            _ => Vec::new(),
        })
        .filter(|&j| !other_reads[j] && !saved(j))
        .collect();
    out.sort_unstable();
    out.dedup();
    out
}

/// The statements of part `part` of a kernel: loads of earlier parts' values, its constants,
/// its instructions (saving what later parts read) and the outputs it defines.
#[allow(clippy::too_many_arguments)]
pub(super) fn body(
    s: &mut String,
    ops: &Operands,
    plan: &SplitPlan,
    part: usize,
    consts: &[bool],
    tape: &Tape,
    k: &Kernel,
    outputs: &[(usize, usize)],
) {
    for i in plan.loads(tape, part) {
        if let Some(slot) = plan.slot[i] {
            let _ = writeln!(s, "    let t{i} = w[{slot}];");
        }
    }
    const_lets(s, consts, tape);
    let base = ops.base;
    let range = plan.range(part);
    let unused = sines_only_wrapped(tape, &range, |i| plan.slot[i].is_some());
    // Outputs defined in this part.
    let mut offsets = Vec::with_capacity(k.outputs.len());
    let mut at = 0;
    for a in &k.outputs {
        offsets.push(at);
        at += a.len;
    }
    let output_regs: Vec<(usize, usize, Reg)> =
        outputs.iter().map(|&(g, j)| (g, j, tape.outputs()[offsets[g] + j])).collect();
    // How often each instruction of the part is written as an operand in it (`a * a` for a
    // square: twice). One read and no save for later parts: written into that read instead of
    // a `let` of its own, so the compiler's front end has fewer statements to check (LLVM sees
    // the same SSA).
    let local = |r: Reg| (r as usize).checked_sub(base).filter(|i| range.contains(i));
    let mut reads = vec![0u32; range.len()];
    let mut count = |r: Reg| {
        if let Some(i) = local(r) {
            reads[i - range.start] += 1;
        }
    };
    for i in range.clone() {
        if unused.contains(&i) {
            continue;
        }
        match wrapped_angle(tape, i, &range) {
            Some(a) => count(a),
            None => {
                let op = &tape.ops()[i];
                op.for_each_operand(&mut count);
                if let Op::Square(a) = op {
                    count(*a);
                }
            }
        }
    }
    for &(_, _, r) in &output_regs {
        count(r);
    }
    let pending: std::cell::RefCell<Vec<Option<(String, u8)>>> = std::cell::RefCell::new(vec![None; range.len()]);
    // What the expression being written took from `pending`, and how deep it nests.
    let taken: std::cell::RefCell<Vec<(usize, String)>> = std::cell::RefCell::new(Vec::new());
    let depth = std::cell::Cell::new(0u8);
    let operand = |r: Reg, operator: bool| -> String {
        if let Some(i) = local(r) {
            if let Some((text, d)) = pending.borrow_mut()[i - range.start].take() {
                depth.set(depth.get().max(d));
                let out = if operator { format!("({text})") } else { text.clone() };
                taken.borrow_mut().push((i, text));
                return out;
            }
        }
        ops.name(r)
    };
    // Writes `head{e};` for the expression `render()`; a line that would be too wide for
    // rustfmt gets the operands it took as `let`s of their own first.
    let line = |s: &mut String, head: &str, render: &dyn Fn() -> String| -> String {
        taken.borrow_mut().clear();
        depth.set(0);
        let e = render();
        if head.chars().count() + e.chars().count() < LINE_WIDTH {
            return e;
        }
        for (j, text) in taken.borrow_mut().drain(..) {
            let _ = writeln!(s, "    let t{j} = {text};");
        }
        depth.set(0);
        render()
    };
    for i in range.clone() {
        if unused.contains(&i) {
            continue;
        }
        let head = format!("    let t{i} = ");
        let e = line(s, &head, &|| match wrapped_angle(tape, i, &range) {
            Some(a) => format!("rt::wrap_angle({})", operand(a, false)),
            None => expr_of(&tape.ops()[i], &operand),
        });
        let saved = plan.slot[i].is_some();
        if reads[i - range.start] == 1 && !saved && depth.get() < MAX_NESTING {
            pending.borrow_mut()[i - range.start] = Some((e, depth.get() + 1));
            continue;
        }
        let _ = writeln!(s, "{head}{e};");
        if let Some(slot) = plan.slot[i] {
            let _ = writeln!(s, "    w[{slot}] = t{i};");
        }
    }
    let _ = ops.kernel;
    for &(g, j, r) in &output_regs {
        let head = format!("    {}[{j}] = ", k.outputs[g].name);
        let e = line(s, &head, &|| operand(r, false));
        let _ = writeln!(s, "{head}{e};");
    }
}
