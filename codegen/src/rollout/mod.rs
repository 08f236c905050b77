//! The GPU rollout shader: one WGSL module that evaluates the cost of every individual of a
//! population of knot-parameterized input trajectories, one invocation per individual, exactly
//! as `ocp_backends::control::NonlinearProblem` defines a rollout (in `f32`):
//!
//! ```text
//! u_k = clamp(Σ_j Φ_kj U_j)                        (input bounds; NaN → midpoint, as the CPU)
//! u_k ← clamp(u_k + K_k (x_k − x̄_k))               (feedback rollouts only, uniform `feedback` ≠ 0)
//! x_{k+1} = step(x_k, u_k)                         (`substeps` integrator steps of h = dt / substeps)
//! J = Σ_{k<T} [ℓ(x_k, u_k, u_{k−1}, p, r) + ρ ‖viol(x_{k+1})‖²] + ℓ_T(x_T, p, r),   u_{−1} = u_prev
//! ```
//!
//! A cost that is not finite (NaN, ±∞, or above the `f32` range) is written as `+∞`; the
//! rollout stops at the first step where the running sum is not finite (the CPU engine does the
//! same in `f64`). An invocation whose loops the driver stopped early (llvmpipe stops all loops
//! of one invocation after 65 535 iterations in all, silently) writes [`LOOPS_CUT_BITS`]
//! instead, and the host reports an error rather than a wrong cost.
//!
//! The module holds the model's `xdot` from [`crate::wgsl::emit_wgsl`] (for mechanical models the
//! assembled right-hand side with its `f32` Cholesky), the problem's stage and terminal cost
//! Tapes as the functions `<prefix>rollout_stage(x, u, up, p, r, l)` and
//! `<prefix>rollout_terminal(x, p, r, l)` (through [`crate::wgsl::emit_wgsl_with`], so they share
//! the kernels' calling convention and helpers), and these `ocp_rollout_*` functions and entry
//! points:
//!
//! * [`RolloutShaderSource::model_entry`] (`rollout_model`): the model's own discrete step. The
//!   integrator is chosen **at run time** by the uniform's `scheme` (0 explicit Euler,
//!   1 semi-implicit Euler — `q̇⁺ = q̇ + h q̈`, `q⁺ = q + h q̇⁺` on the first `dof` coordinates —,
//!   2 classical RK4), so one compiled pipeline serves every scheme. RK4's four stages are a loop
//!   around a single call of `xdot`: shader compilers (Mesa's NIR, for one) inline every call
//!   site, and the orange arm's `xdot` is about 100k instructions.
//! * [`RolloutShaderSource::affine_entry`] (`rollout_affine`): `x⁺ = A x + B u + w` with A, B, w
//!   read from the data buffer (EMPC's linearization); it never calls `xdot`, so its pipeline
//!   compiles in milliseconds even for large models.
//!
//! * For models whose right-hand side exceeds [`RolloutOptions::passes_above_ops`] instructions,
//!   the model step is instead `rollout_model_pass` ([`RolloutShaderSource::model_passes`]):
//!   **one dispatch per `xdot` evaluation**, `T × substeps × stages` dispatches in order, each
//!   invocation keeping its individual's `[x0, x, acc, k, u, u_prev, J]` in `ocp_state`
//!   (binding 5) between dispatches and reading the pass `(k, substep, stage)` from
//!   `ocp_phase` (binding 6, a uniform bound at a dynamic offset, one 16-byte record per pass
//!   at the adapter's uniform offset alignment). The looped entry point is then not emitted:
//!   shader compilers inline every call and spend superlinear time in loop passes over huge loop
//!   bodies. (On lavapipe even this did not rescue the orange arm as straight-line code:
//!   llvmpipe wraps each compute shader in its own invocation loop, and the 100k-instruction
//!   body took many minutes; see `ocp_backends::sampling::gpu`.)
//! * For Tapes above [`RolloutOptions::interpret_above_ops`] instructions (the orange arm's
//!   right-hand side), the function is the Tape interpreter of [`crate::wgsl_interpreter`]: a
//!   loop over the program in binding 7 with the registers in binding 8. The shader stays a
//!   few hundred lines, so even llvmpipe compiles it in about a second. Such a model still gets
//!   the multi-pass step when it is above `passes_above_ops`: llvmpipe's loop limit (65 535
//!   iterations per invocation) allows only a few interpreted evaluations per dispatch.
//!
//! Sizes `nx`, `nu`, `np`, `nr` (and the model's `dof`) are compile-time constants of the
//! module (`OCP_NX`, …); horizon, knots, step, substeps, scheme, penalty and population size
//! come from the uniform, so one shader serves any horizon and knot count.
//!
//! # Bindings (group 0, shared by both entry points)
//!
//! | binding | declaration | contents |
//! |---|---|---|
//! | 0 | `var<uniform> ocp_cfg: OcpRolloutConfig` | twelve 4-byte fields (48 bytes): `n` (individuals), `horizon` (T), `knots` (p), `substeps` (all `u32`), `scheme` (`u32`, see above), `h` (`f32`, dt / substeps), `penalty` (`f32`, ρ), `state_bounds` (`u32`, 0 skips the violation term: no finite state bound), `feedback` (`u32`, 0: open loop), three `u32` of padding |
//! | 1 | `var<storage, read> ocp_pop: array<f32>` | the population, individual-major: individual i, knot j, input l at `(i p + j) nu + l` |
//! | 2 | `var<storage, read> ocp_phi: array<f32>` | Φ, row-major `T × p` |
//! | 3 | `var<storage, read> ocp_data: array<f32>` | `[x0 (nx), u_prev (nu), params (np), references (nr), u_lo (nu), u_hi (nu), x_lo (nx), x_hi (nx), A (nx², row-major), B (nx nu, row-major), w (nx)]`, true lengths, no padding; missing bounds are ±∞; A, B, w are read by `rollout_affine` only; see [`data_layout`]; with feedback followed by x̄ (T nx) and K (T nu nx, each `nu × nx` row-major) |
//! | 4 | `var<storage, read_write> ocp_cost: array<f32>` | one cost per individual (`n` entries) |
//! | 5 | `var<storage, read_write> ocp_state: array<f32>` | multi-pass only: `4 nx + 2 nu + 1` floats per individual |
//! | 6 | `var<uniform> ocp_phase: OcpRolloutPhase` | multi-pass only: `k, substep, stage, pad` (`u32`), at a dynamic offset |
//! | 7 | `var<storage, read> ocp_prog: array<u32>` | interpreted Tapes only: [`RolloutShaderSource::program`] |
//! | 8 | `var<storage, read_write> ocp_regs: array<f32>` | interpreted Tapes only: [`RolloutShaderSource::registers`] floats per individual, interleaved (register k of individual i at `k n + i`) |
//!
//! Dispatch `ceil(n / workgroup_size)` workgroups in x; invocations with `i ≥ n` return at once.
//! Everything is `f32`; each invocation accumulates its own rollout's cost, and the host reads
//! back the `n` costs (selection of parents stays on the CPU).

mod layout;
mod shader;

pub use layout::{data_layout, DataLayout};

use crate::wgsl::{emit_wgsl_with, wgsl_array_len, WgslError, WgslOptions, WgslTapeFunction};
use ocp_dsl::cost::CostKernels;
use ocp_dsl::kernels::{Arg, KernelKind, ModelKernels};
use shader::{Callees, Widths};
use std::fmt;

/// What to emit and how.
#[derive(Clone, Debug)]
pub struct RolloutOptions {
    /// Options of the kernel emitter: `prefix`, `max_ops_per_function`, `allow_overflow`
    /// (`kinds` is ignored: the rollout needs only `xdot`).
    pub wgsl: WgslOptions,
    /// Invocations per workgroup (1 to 1024; 64 by default).
    pub workgroup_size: u32,
    /// Models whose right-hand side has more instructions than this get the model step as one
    /// dispatch per `xdot` evaluation ([`RolloutShaderSource::model_passes`]) instead of the
    /// horizon loop inside the shader (default 10 000).
    pub passes_above_ops: usize,
    /// Tapes (the model's right-hand side, a cost) with more instructions than this are run by
    /// the Tape interpreter ([`crate::wgsl_interpreter`]) rather than emitted as straight-line
    /// code (default 50 000: the orange arm's 90k-instruction `dynamics_terms`, which llvmpipe
    /// cannot compile in minutes, while the 7-link chain's 1k stay code). The choice of the
    /// model step ([`RolloutOptions::passes_above_ops`]) is independent of it. Overrides
    /// `wgsl.interpret_above_ops`.
    pub interpret_above_ops: usize,
}

impl Default for RolloutOptions {
    fn default() -> Self {
        RolloutOptions {
            wgsl: WgslOptions::default(),
            workgroup_size: 64,
            passes_above_ops: 10_000,
            interpret_above_ops: 50_000,
        }
    }
}

/// Why the rollout shader could not be emitted.
#[derive(Clone, Debug, PartialEq)]
pub enum RolloutError {
    /// The kernel emitter failed (for the model or a cost Tape).
    Wgsl(WgslError),
    /// The cost does not belong to the model (sizes differ) or an option is out of range.
    Mismatch(String),
}

impl fmt::Display for RolloutError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RolloutError::Wgsl(e) => write!(f, "{e}"),
            RolloutError::Mismatch(s) => write!(f, "rollout shader: {s}"),
        }
    }
}

impl std::error::Error for RolloutError {}

impl From<WgslError> for RolloutError {
    fn from(e: WgslError) -> Self {
        RolloutError::Wgsl(e)
    }
}

pub use ocp_runtime::gpu::{RolloutShader as RolloutShaderSource, LOOPS_CUT_BITS};

const STAGE_ARGS: [&str; 5] = ["x", "u", "up", "p", "r"];
const TERMINAL_ARGS: [&str; 3] = ["x", "p", "r"];

/// Emits the rollout shader of `model` with the cost `cost` (see the [module docs](self)).
pub fn emit_rollout_shader(
    model: &ModelKernels,
    cost: &CostKernels,
    options: &RolloutOptions,
) -> Result<RolloutShaderSource, RolloutError> {
    let (nx, nu, np, nr) = (cost.nx, cost.nu, cost.np, cost.nr);
    let sizes = [
        ("states", model.nx(), nx),
        ("inputs", model.info.inputs.len(), nu),
        ("parameters", model.info.params.len(), np),
    ];
    for (what, m, c) in sizes {
        if m != c {
            return Err(RolloutError::Mismatch(format!("the model has {m} {what}, the cost {c}")));
        }
    }
    if cost.stage.n_inputs() != cost.stage_inputs() || cost.stage.n_outputs() != 1 {
        return Err(RolloutError::Mismatch("the stage cost Tape does not take [x, u, u⁻, p, r] → [ℓ]".into()));
    }
    if cost.terminal.n_inputs() != cost.terminal_inputs() || cost.terminal.n_outputs() != 1 {
        return Err(RolloutError::Mismatch("the terminal cost Tape does not take [x, p, r] → [ℓ_T]".into()));
    }
    if !(1..=1024).contains(&options.workgroup_size) {
        return Err(RolloutError::Mismatch(format!("workgroup size {} is not in 1..=1024", options.workgroup_size)));
    }
    let dof = model.info.dof.unwrap_or(0);
    let prefix = &options.wgsl.prefix;
    let stage_name = format!("{prefix}rollout_stage");
    let terminal_name = format!("{prefix}rollout_terminal");
    let stage_in: Vec<Arg> =
        STAGE_ARGS.iter().zip([nx, nu, nu, np, nr]).map(|(&name, len)| Arg { name, len }).collect();
    let terminal_in: Vec<Arg> = TERMINAL_ARGS.iter().zip([nx, np, nr]).map(|(&name, len)| Arg { name, len }).collect();
    let out = [Arg { name: "l", len: 1 }];
    let extra = [
        WgslTapeFunction { name: &stage_name, inputs: &stage_in, outputs: &out, tape: &cost.stage },
        WgslTapeFunction { name: &terminal_name, inputs: &terminal_in, outputs: &out, tape: &cost.terminal },
    ];
    let wopts = WgslOptions {
        kinds: Some(vec![KernelKind::Xdot]),
        interpret_above_ops: options.interpret_above_ops,
        interpreter_bindings: [7, 8],
        ..options.wgsl.clone()
    };
    let module = emit_wgsl_with(model, &wopts, &extra)?;
    let xdot = module.function(KernelKind::Xdot).ok_or(WgslError::MissingKernel(KernelKind::Xdot))?;
    let xdot_name = xdot.name.clone();
    let rhs_ops = model
        .kernel(if model.info.dof.is_some() { KernelKind::DynamicsTerms } else { KernelKind::Xdot })
        .map_or(0, |k| k.tape.ops().len());
    let model_passes = rhs_ops > options.passes_above_ops;
    let interpreted = !module.program.is_empty();
    // Every entry point tells the interpreted functions where its registers are.
    let set_registers = if interpreted { "\n    ocp_ireg = i;\n    ocp_istride = ocp_cfg.n;" } else { "" };

    let lay = data_layout(nx, nu, np, nr);
    let w = Widths { x: wgsl_array_len(nx), u: wgsl_array_len(nu), p: wgsl_array_len(np), r: wgsl_array_len(nr) };
    let callees = Callees { xdot: &xdot_name, stage: &stage_name, terminal: &terminal_name };
    let mut s = module.source;
    s.push_str(&shader::common((nx, nu, np, nr, dof), &lay, w, &xdot_name, LOOPS_CUT_BITS));
    let model_entry = if model_passes { "rollout_model_pass" } else { "rollout_model" }.to_string();
    let affine_entry = "rollout_affine".to_string();
    let mut looped = vec![(&affine_entry, "ocp_rollout_affine_step(&x, u);")];
    if !model_passes {
        looped.insert(0, (&model_entry, "ocp_rollout_model_step(&x, u, p);"));
    } else {
        s.push('\n');
        s.push_str(&shader::pass_entry(&model_entry, callees, options.workgroup_size, w, set_registers));
    }
    for (entry, step) in looped {
        s.push('\n');
        s.push_str(&shader::looped_entry(entry, step, callees, options.workgroup_size, w, set_registers));
    }
    Ok(RolloutShaderSource {
        source: s,
        nx,
        nu,
        np,
        nr,
        dof,
        model_entry,
        model_passes,
        affine_entry,
        workgroup_size: options.workgroup_size,
        program: module.program,
        registers: module.registers,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use ocp_dsl::kernels::{model_kernels, KernelOptions};

    fn validate(src: &str) {
        let module = naga::front::wgsl::parse_str(src).unwrap_or_else(|e| panic!("{}", e.emit_to_string(src)));
        naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::all())
            .validate(&module)
            .unwrap_or_else(|e| panic!("{e:?}"));
    }

    fn shader(text: &str, options: &RolloutOptions) -> Result<RolloutShaderSource, RolloutError> {
        let mut prog = ocp_dsl::check_source(text).program.expect("the text checks");
        let model = prog.models[0].clone();
        let mk = model_kernels(&mut prog.ctx, &model, &KernelOptions::default()).unwrap();
        let cost = ocp_dsl::cost::cost_kernels(&mut prog, 0).unwrap();
        emit_rollout_shader(&mk, &cost, options)
    }

    const FREE: &str = "model cart { param k = 2.0\n state x, v\n input f in [-1, 1]\n der x = v\n der v = f - k*x }
problem go for cart { horizon 10\n step 0.1\n reference x_goal = 1\n minimize (x - x_goal)^2 + 0.1*(f - prev(f))^2\n terminal 10*(x - x_goal)^2\n inputs knots(3, linear) }";

    const ARM: &str = "model arm2 { param m = 1 kg, l = 0.5 m\n input tau[2] in [-3, 3]\n gravity [0, -9.81, 0]
chain standard { for i in 0..2 { revolute { a = l, alpha = 0, d = 0, theta = 0, mass = m, com = [-l/2, 0, 0], inertia = [0, m*l^2/12, m*l^2/12], damping = 0.1 } } }
actuator torque(tau) }
problem hold for arm2 { horizon 20\n step 0.01\n minimize q[0]^2 + q[1]^2 + 0.001*tau[0]^2\n terminal qd[0]^2 + qd[1]^2\n inputs knots(4, linear) }";

    #[test]
    fn free_form_and_mechanical_shaders_validate() {
        for text in [FREE, ARM] {
            let s = shader(text, &RolloutOptions::default()).unwrap();
            validate(&s.source);
            assert!(s.source.contains("fn rollout_model(") && s.source.contains("fn rollout_affine("));
            assert_eq!(s.source.matches("xdot(y, u, p, &kk)").count(), 1, "one call site of xdot");
        }
        let s = shader(ARM, &RolloutOptions::default()).unwrap();
        assert_eq!((s.nx, s.nu, s.dof, s.nr), (4, 2, 2, 0));
    }

    #[test]
    fn large_models_get_the_multi_pass_entry_point() {
        let o = RolloutOptions { passes_above_ops: 10, ..Default::default() };
        let s = shader(ARM, &o).unwrap();
        validate(&s.source);
        assert!(s.model_passes && s.model_entry == "rollout_model_pass");
        assert!(!s.source.contains("fn rollout_model("), "no looped model entry point");
        assert!(!shader(ARM, &RolloutOptions::default()).unwrap().model_passes);
    }

    #[test]
    fn interpreted_tapes_validate_in_both_model_steps() {
        for (text, passes) in [(FREE, 0), (ARM, 0), (FREE, usize::MAX), (ARM, usize::MAX)] {
            let o = RolloutOptions { interpret_above_ops: 0, passes_above_ops: passes, ..Default::default() };
            let s = shader(text, &o).unwrap();
            validate(&s.source);
            assert_eq!(s.model_passes, passes == 0);
            assert!(s.registers > 0 && !s.program.is_empty());
            assert_eq!(s.source.matches("ocp_ireg = i;").count(), 2, "both entry points set the registers");
            assert!(s.source.contains("@binding(7) var<storage, read> ocp_prog"));
            assert!(!s.source.contains("let t"), "no straight-line Tape code is left");
            // only the costs interpreted: the model stays straight-line code
            let o = RolloutOptions { interpret_above_ops: 2, ..Default::default() };
            let s2 = shader(text, &o).unwrap();
            validate(&s2.source);
        }
        let s = shader(ARM, &RolloutOptions::default()).unwrap();
        assert!(s.program.is_empty() && s.registers == 0 && !s.source.contains("ocp_prog"));
    }

    #[test]
    fn split_kernels_and_prefixes_validate() {
        let mut o = RolloutOptions::default();
        o.wgsl.prefix = "arm_".into();
        o.wgsl.max_ops_per_function = 2;
        o.workgroup_size = 32;
        let s = shader(ARM, &o).unwrap();
        validate(&s.source);
        assert!(s.source.contains("fn arm_rollout_stage_part0("), "the stage cost is split too");
        o.workgroup_size = 0;
        assert!(matches!(shader(ARM, &o), Err(RolloutError::Mismatch(_))));
    }

    #[test]
    fn every_entry_point_checks_that_its_loops_ran_to_the_end() {
        for passes in [0, usize::MAX] {
            let s = shader(ARM, &RolloutOptions { passes_above_ops: passes, ..Default::default() }).unwrap();
            assert_eq!(s.source.matches("if (!ocp_rollout_loops_intact())").count(), 2);
        }
        assert!(f32::from_bits(LOOPS_CUT_BITS).is_nan());
    }

    #[test]
    fn the_layout_is_contiguous() {
        let l = data_layout(4, 2, 3, 1);
        assert_eq!((l.x0, l.u_prev, l.params, l.references), (0, 4, 6, 9));
        assert_eq!((l.u_lo, l.u_hi, l.x_lo, l.x_hi), (10, 12, 14, 18));
        assert_eq!((l.a, l.b, l.w, l.len), (22, 38, 46, 50));
    }
}
