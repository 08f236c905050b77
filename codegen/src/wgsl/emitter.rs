//! The emitter of a module's functions: a Tape as straight-line code (split into parts above
//! [`WgslOptions::max_ops_per_function`]) or as a call of the Tape interpreter, and the
//! assembled `xdot` of a mechanical model.

use super::convention::{f32_constant, input_ref, output_place, params, wgsl_array_len};
use super::helpers::{helpers_of, Helper, Helpers};
use super::interpreter;
use super::options::{WgslError, WgslFunction, WgslOptions};
use crate::split::SplitPlan;
use crate::template::fill;
use ocp_cas::print::spelling::WGSL;
use ocp_cas::{Op, Reg, Tape};
use ocp_dsl::kernels::{Arg, Kernel, KernelKind, ModelKernels};
use std::fmt::Write as _;

/// The assembled `xdot` of a mechanical model, and its actuator-state rates.
const XDOT: &str = include_str!("templates/xdot.wgsl");
const XDOT_RATES: &str = include_str!("templates/xdot_rates.wgsl");

/// Whose code is being emitted, for error messages.
pub(super) enum Who<'a> {
    Kernel(KernelKind),
    Function(&'a str),
}

impl Who<'_> {
    fn label(&self) -> String {
        match self {
            Who::Kernel(k) => k.name().to_string(),
            Who::Function(f) => f.to_string(),
        }
    }
}

/// The functions of a module being emitted, with what they need.
pub(super) struct Emitter<'o> {
    pub(super) options: &'o WgslOptions,
    /// The helpers the functions call.
    pub(super) helpers: Helpers,
    /// The functions' text.
    pub(super) body: String,
    /// The kernel functions so far.
    pub(super) functions: Vec<WgslFunction>,
    /// The interpreter's program (empty when nothing is interpreted).
    pub(super) program: Vec<u32>,
    /// Registers per invocation of the interpreted functions.
    pub(super) registers: usize,
}

impl Emitter<'_> {
    /// The `f32` literal (or run-time expression) of a constant.
    fn constant(&mut self, who: &Who<'_>, x: f64) -> Result<String, WgslError> {
        let text = f32_constant(x, self.options.allow_overflow).ok_or_else(|| match who {
            Who::Kernel(kind) => WgslError::ConstantOverflow { kernel: *kind, value: x },
            Who::Function(f) => {
                WgslError::Function { function: f.to_string(), message: format!("constant {x:e} overflows f32") }
            }
        })?;
        if text.contains("ocp_f32_bits") {
            self.helpers.set(Helper::Bits);
        }
        Ok(text)
    }

    /// Emits `kernel` as the function `<prefix><kind>`.
    pub(super) fn kernel(&mut self, kernel: &Kernel) -> Result<(), WgslError> {
        let name = format!("{}{}", self.options.prefix, kernel.kind.name());
        let (parts, work_len) =
            self.tape_function(&Who::Kernel(kernel.kind), &name, &kernel.inputs, &kernel.outputs, &kernel.tape)?;
        self.functions.push(WgslFunction {
            kind: kernel.kind,
            name,
            inputs: kernel.inputs.clone(),
            outputs: kernel.outputs.clone(),
            parts,
            work_len,
            interpreted: kernel.tape.ops().len() > self.options.interpret_above_ops,
        });
        Ok(())
    }

    /// Emits `tape` as the function `name` with the given argument groups; returns the number of
    /// parts and the work-array length (1 and 0 for an interpreted Tape).
    pub(super) fn tape_function(
        &mut self,
        who: &Who<'_>,
        name: &str,
        inputs: &[Arg],
        outputs: &[Arg],
        tape: &Tape,
    ) -> Result<(usize, usize), WgslError> {
        let label = who.label();
        let ni: usize = inputs.iter().map(|a| a.len).sum();
        let no: usize = outputs.iter().map(|a| a.len).sum();
        if ni != tape.n_inputs() || no != tape.n_outputs() {
            return Err(WgslError::Shape(format!(
                "`{label}` has {ni} inputs and {no} outputs in its groups, its tape {} and {}",
                tape.n_inputs(),
                tape.n_outputs()
            )));
        }
        let n_reg = tape.n_registers();
        let first = tape.first_op_register() as usize;
        for op in tape.ops() {
            let mut bad = false;
            op.for_each_operand(|r| bad |= r as usize >= n_reg);
            if bad {
                return Err(WgslError::Shape(format!("`{label}` has an operand out of range")));
            }
        }
        if let Some(n) = tape.ops().iter().find_map(|op| match *op {
            Op::Stumpff(n, _) if n > ocp_cas::arc::STUMPFF_MAX_ORDER => Some(n),
            _ => None,
        }) {
            return Err(match who {
                Who::Kernel(kind) => WgslError::StumpffOrder { kernel: *kind, n },
                Who::Function(f) => WgslError::Function {
                    function: f.to_string(),
                    message: format!("uses the Stumpff function of order {n}, above the supported 64"),
                },
            });
        }
        if tape.outputs().iter().any(|&r| r as usize >= n_reg) {
            return Err(WgslError::Shape(format!("`{label}` has an output out of range")));
        }
        // Text of every non-op register.
        let mut fixed: Vec<String> = Vec::with_capacity(first);
        for r in 0..ni {
            fixed.push(input_ref(inputs, r).unwrap_or_default());
        }
        for &c in tape.constants() {
            fixed.push(self.constant(who, c)?);
        }
        let max_ops = self.options.max_ops_per_function.max(1);
        let n_ops = tape.ops().len();
        if n_ops > self.options.interpret_above_ops {
            let enc = interpreter::encode(tape, &mut self.program)
                .map_err(|e| WgslError::Shape(format!("`{label}`: {e}")))?;
            for &c in enc.codes.iter().chain(&enc.looping_codes) {
                for &h in interpreter::helpers_of(c) {
                    self.helpers.set(h);
                }
            }
            self.registers = self.registers.max(enc.registers);
            self.body.push_str(&interpreter::function(name, inputs, outputs, &enc));
            return Ok((1, 0));
        }
        let (parts, work_len) = if n_ops <= max_ops {
            let _ = writeln!(self.body, "fn {name}({}) {{", params(inputs, outputs));
            for (i, op) in tape.ops().iter().enumerate() {
                let r = first + i;
                let e = self.op_text(op, &fixed, tape);
                let _ = writeln!(self.body, "    let t{r}: f32 = {e};");
            }
            for (j, &r) in tape.outputs().iter().enumerate() {
                let v = reg_text(r as usize, &fixed, first);
                let _ = writeln!(self.body, "    {} = {v};", output_place(outputs, j));
            }
            self.body.push_str("}\n\n");
            (1, 0)
        } else {
            self.split_kernel(inputs, outputs, tape, name, &fixed, max_ops)?
        };
        Ok((parts, work_len))
    }

    fn split_kernel(
        &mut self,
        inputs: &[Arg],
        outputs: &[Arg],
        tape: &Tape,
        name: &str,
        fixed: &[String],
        max_ops: usize,
    ) -> Result<(usize, usize), WgslError> {
        let first = tape.first_op_register() as usize;
        let n_ops = tape.ops().len();
        let plan = SplitPlan::new(tape, max_ops);
        let n_parts = plan.parts();
        let n_slots = plan.slots;
        let slot: Vec<usize> = plan.slot.iter().map(|s| s.unwrap_or(usize::MAX)).collect();
        let work = n_slots.max(1);
        // Output slots by defining op.
        let mut outputs_of: Vec<Vec<usize>> = vec![Vec::new(); n_ops];
        let mut early_outputs: Vec<usize> = Vec::new();
        for (j, &r) in tape.outputs().iter().enumerate() {
            let r = r as usize;
            if r >= first {
                outputs_of[r - first].push(j);
            } else {
                early_outputs.push(j);
            }
        }
        let part_params = format!("{}, ocp_w: ptr<function, array<f32, {work}>>", params(inputs, outputs));
        for k in 0..n_parts {
            let lo = k * max_ops;
            let hi = ((k + 1) * max_ops).min(n_ops);
            let _ = writeln!(self.body, "fn {name}_part{k}({part_params}) {{");
            let loads = plan.loads(tape, k);
            for d in loads {
                let _ = writeln!(self.body, "    let t{}: f32 = (*ocp_w)[{}];", d + first, slot[d]);
            }
            for d in lo..hi {
                let r = first + d;
                let e = self.op_text(&tape.ops()[d], fixed, tape);
                let _ = writeln!(self.body, "    let t{r}: f32 = {e};");
                if slot[d] != usize::MAX {
                    let _ = writeln!(self.body, "    (*ocp_w)[{}] = t{r};", slot[d]);
                }
                for &j in &outputs_of[d] {
                    let _ = writeln!(self.body, "    {} = t{r};", output_place(outputs, j));
                }
            }
            self.body.push_str("}\n\n");
        }
        let _ = writeln!(self.body, "fn {name}({}) {{", params(inputs, outputs));
        let _ = writeln!(self.body, "    var ocp_w: array<f32, {work}>;");
        let args: Vec<&str> = inputs.iter().map(|a| a.name).chain(outputs.iter().map(|a| a.name)).collect();
        for k in 0..n_parts {
            let _ = writeln!(self.body, "    {name}_part{k}({}, &ocp_w);", args.join(", "));
        }
        for j in early_outputs {
            let r = tape.outputs()[j] as usize;
            let _ = writeln!(self.body, "    {} = {};", output_place(outputs, j), fixed[r]);
        }
        self.body.push_str("}\n\n");
        Ok((n_parts, n_slots))
    }

    fn op_text(&mut self, op: &Op, fixed: &[String], tape: &Tape) -> String {
        let first = tape.first_op_register() as usize;
        let ni = tape.n_inputs();
        // naga (like the WGSL spec) folds operations on constants at shader-creation time and
        // rejects non-finite results, so constants that are the only operands of an operation
        // are passed as bit patterns through a function call, which is not folded.
        let (mut any, mut all) = (false, true);
        op.for_each_operand(|r| {
            any = true;
            all &= (ni..first).contains(&(r as usize));
        });
        let runtime_consts = any && all;
        if runtime_consts {
            self.helpers.set(Helper::Bits);
        }
        let g = |r: Reg| {
            let r = r as usize;
            match tape.constants().get(r.wrapping_sub(ni)) {
                Some(&c) if runtime_consts => format!("ocp_f32_bits({:#010x}u)", (c as f32).to_bits()),
                _ => reg_text(r, fixed, first),
            }
        };
        if let Op::PowI(a, n) = *op {
            return self.powi_text(&g(a), n);
        }
        for &h in helpers_of(op) {
            self.helpers.set(h);
        }
        WGSL.instruction(op, &|r, _| g(r))
    }

    /// `a^n`: products up to the fourth power (WGSL's `pow` is undefined for negative bases),
    /// the helper `ocp_powi` beyond.
    fn powi_text(&mut self, a: &str, n: i32) -> String {
        let product = |n: u32| vec![a; n as usize].join(WGSL.times.text());
        match n {
            0 => "1.0f".into(),
            1 => a.to_string(),
            2..=4 => product(n as u32),
            -4..=-1 => WGSL.exact.recip.apply(&[&format!("({})", product(n.unsigned_abs()))]),
            _ => {
                self.helpers.set(Helper::Powi);
                WGSL.exact.powi.apply(&[a, &n.to_string()])
            }
        }
    }

    /// The assembled `xdot` of a mechanical model (after its `dynamics_terms`).
    pub(super) fn mechanical_xdot(&mut self, model: &ModelKernels) -> Result<(), WgslError> {
        let dt = model.kernel(KernelKind::DynamicsTerms).ok_or(WgslError::MissingKernel(KernelKind::DynamicsTerms))?;
        let n = model.info.dof.unwrap_or(0);
        let len = |name: &str, v: &[Arg]| v.iter().find(|a| a.name == name).map(|a| a.len);
        let (nx, nu, np) = (len("x", &dt.inputs), len("u", &dt.inputs), len("p", &dt.inputs));
        let (lm, lb, lr) = (len("m", &dt.outputs), len("b", &dt.outputs), len("rates", &dt.outputs));
        let (Some(nx), Some(nu), Some(np), Some(lm), Some(lb), Some(na)) = (nx, nu, np, lm, lb, lr) else {
            return Err(WgslError::Shape("`dynamics_terms` lacks an argument group".into()));
        };
        if dt.inputs.len() != 3 || dt.outputs.len() != 3 || lm != n * n || lb != n || nx != 2 * n + na || n == 0 {
            return Err(WgslError::Shape("`dynamics_terms` has unexpected sizes".into()));
        }
        self.helpers.set(Helper::Bits);
        let pre = &self.options.prefix;
        let name = format!("{pre}xdot");
        let n_str = n.to_string();
        let rates = if na > 0 {
            fill(XDOT_RATES, &[("na", &na.to_string()), ("offset", &(2 * n).to_string())])
        } else {
            String::new()
        };
        let w = |len: usize| wgsl_array_len(len).to_string();
        self.body.push_str(&fill(
            XDOT,
            &[
                ("name", &name),
                ("pre", pre),
                ("n", &n_str),
                ("wx", &w(nx)),
                ("wu", &w(nu)),
                ("wp", &w(np)),
                ("wr", &w(na)),
                ("lm", &lm.to_string()),
                ("lb", &lb.to_string()),
                ("rates", &rates),
            ],
        ));
        self.body.push('\n');
        self.functions.push(WgslFunction {
            kind: KernelKind::Xdot,
            name,
            inputs: dt.inputs.clone(),
            outputs: vec![Arg { name: "xd", len: nx }],
            parts: 1,
            work_len: 0,
            interpreted: false,
        });
        Ok(())
    }
}

fn reg_text(r: usize, fixed: &[String], first: usize) -> String {
    if r < first {
        fixed.get(r).cloned().unwrap_or_default()
    } else {
        format!("t{r}")
    }
}
