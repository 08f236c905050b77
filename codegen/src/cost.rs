//! Rust of the problems' costs: for every problem of a model, a module `cost_<problem>` placed
//! after the model's items, with the stage and terminal cost as functions generic over `Real`
//! (from `ocp_dsl::cost::cost_tapes`, emitted like the model's kernels) and `Cost`, their
//! `ocp_backends::control::CompiledCost`, which a `NonlinearProblem` uses in place of the
//! interpreted Tapes (on SIMD lanes in the CPU engine's batched rollouts).

use crate::rust::{function, Parts, RustOptions};
use crate::split::SplitPlan;
use ocp_cas::Tape;
use ocp_dsl::cost::cost_tapes;
use ocp_dsl::ir::Program;
use ocp_dsl::kernels::{Arg, Kernel, KernelKind};
use std::fmt::Write;

/// The `cost_<problem>` modules of the problems of model `model_index`. A problem whose cost does
/// not compile gets none (its `cost_kernels` reports the same error where it is used).
pub fn emit_cost_modules(program: &Program, model_index: usize, options: &RustOptions) -> String {
    let mut s = String::new();
    for (pi, pb) in program.problems.iter().enumerate().filter(|(_, p)| p.model == model_index) {
        if let Ok((stage, terminal)) = cost_tapes(program, pi) {
            s.push('\n');
            emit_module(&mut s, &pb.name, stage, terminal, options);
        }
    }
    s
}

/// A Tape as a one-group function `name(z) → l` (the kind is not read by `function`).
fn as_kernel(tape: Tape) -> Kernel {
    Kernel {
        kind: KernelKind::Xdot,
        inputs: vec![Arg { name: "z", len: tape.n_inputs() }],
        outputs: vec![Arg { name: "l", len: 1 }],
        tape,
    }
}

fn emit_module(s: &mut String, problem: &str, stage: Tape, terminal: Tape, options: &RustOptions) {
    let rt = options.runtime.as_str();
    let ctl = options.controllers.as_str();
    let (ks, kt) = (as_kernel(stage), as_kernel(terminal));
    let chunk = options.chunk_ops.max(1);
    let (ps, pt) = (SplitPlan::new(&ks.tape, chunk), SplitPlan::new(&kt.tape, chunk));
    let mut body = String::new();
    let _ = write!(
        body,
        "use {rt}::lanes::{{self, Lanes}};
#[allow(unused_imports)]
use {rt}::rt::{{self, Real}};

/// Scratch length of the functions below.
pub const WORKSPACE_LEN: usize = {w};

/// Length of the stage cost's input vector `[x, u, u⁻, p, r]`.
pub const STAGE_INPUTS: usize = {ns};

/// Length of the terminal cost's input vector `[x, p, r]`.
pub const TERMINAL_INPUTS: usize = {nt};

",
        w = ps.slots.max(pt.slots),
        ns = ks.tape.n_inputs(),
        nt = kt.tape.n_inputs(),
    );
    // inlined into `lanes::accelerated` (AVX2) on lanes, up to the model's lane budget
    let inline = |k: &Kernel| k.tape.ops().len() <= options.lanes_max_ops;
    function(&mut body, "stage", "the stage cost ℓ(x, u, u⁻, p, r)", &ks, &ps, inline(&ks), &mut Parts::Inline);
    body.push('\n');
    function(&mut body, "terminal", "the terminal cost ℓ_T(x, p, r)", &kt, &pt, inline(&kt), &mut Parts::Inline);
    let _ = write!(
        body,
        "
/// ℓ at `z` in any [`Real`] (NaN for a slice of the wrong length).
#[inline(always)]
pub fn stage_of<R: Real>(z: &[R]) -> R {{
    let mut l = [R::ZERO];
    let mut w = [R::ZERO; WORKSPACE_LEN];
    match rt::array::<R, STAGE_INPUTS>(\"z\", z) {{
        Ok(z) => {{
            stage(z, &mut l, &mut w);
            l[0]
        }}
        Err(_) => R::lit(f64::NAN),
    }}
}}

/// ℓ_T at `z` in any [`Real`] (NaN for a slice of the wrong length).
#[inline(always)]
pub fn terminal_of<R: Real>(z: &[R]) -> R {{
    let mut l = [R::ZERO];
    let mut w = [R::ZERO; WORKSPACE_LEN];
    match rt::array::<R, TERMINAL_INPUTS>(\"z\", z) {{
        Ok(z) => {{
            terminal(z, &mut l, &mut w);
            l[0]
        }}
        Err(_) => R::lit(f64::NAN),
    }}
}}

/// Problem `{problem}`'s cost as `{ctl}::control::CompiledCost`.
#[derive(Clone, Copy, Debug, Default)]
pub struct Cost;

impl {ctl}::control::CompiledCost for Cost {{
    fn problem(&self) -> &'static str {{
        \"{problem}\"
    }}

    fn input_lengths(&self) -> (usize, usize) {{
        (STAGE_INPUTS, TERMINAL_INPUTS)
    }}

    fn stage(&self, z: &[f64]) -> f64 {{
        stage_of(z)
    }}

    fn terminal(&self, z: &[f64]) -> f64 {{
        terminal_of(z)
    }}

    fn stage_lanes(&self, z: &[Lanes]) -> Lanes {{
        lanes::accelerated(StageLanes(z))
    }}

    fn terminal_lanes(&self, z: &[Lanes]) -> Lanes {{
        lanes::accelerated(TerminalLanes(z))
    }}
}}

/// [`stage_of`] on lanes as work for `lanes::accelerated` (compiled with the CPU's vector
/// features).
struct StageLanes<'a>(&'a [Lanes]);

impl lanes::Job for StageLanes<'_> {{
    type Output = Lanes;

    #[inline(always)]
    fn run(self) -> Lanes {{
        stage_of(self.0)
    }}
}}

/// [`terminal_of`] on lanes as work for `lanes::accelerated`.
struct TerminalLanes<'a>(&'a [Lanes]);

impl lanes::Job for TerminalLanes<'_> {{
    type Output = Lanes;

    #[inline(always)]
    fn run(self) -> Lanes {{
        terminal_of(self.0)
    }}
}}
"
    );
    let _ = writeln!(s, "/// Problem `{problem}`'s stage and terminal cost, compiled.");
    let _ = writeln!(s, "pub mod cost_{problem} {{");
    for line in body.lines() {
        if line.is_empty() {
            s.push('\n');
        } else {
            let _ = writeln!(s, "    {line}");
        }
    }
    let _ = writeln!(s, "}}");
}
