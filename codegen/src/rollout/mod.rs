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

use crate::wgsl::{emit_wgsl_with, wgsl_array_len, WgslError, WgslOptions, WgslTapeFunction};
use ocp_dsl::cost::CostKernels;
use ocp_dsl::kernels::{Arg, KernelKind, ModelKernels};
use std::fmt::{self, Write as _};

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

/// The emitted rollout shader and what a host needs to bind it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RolloutShaderSource {
    /// The WGSL module.
    pub source: String,
    /// States.
    pub nx: usize,
    /// Inputs.
    pub nu: usize,
    /// Model parameters.
    pub np: usize,
    /// References of the cost.
    pub nr: usize,
    /// Joint coordinates of a mechanical model (used by semi-implicit Euler), 0 for free-form.
    pub dof: usize,
    /// Entry point of the model's nonlinear step.
    pub model_entry: String,
    /// Whether [`RolloutShaderSource::model_entry`] is the multi-pass entry point (one `xdot`
    /// evaluation per dispatch, see the [module docs](self)) rather than the looped one.
    pub model_passes: bool,
    /// Entry point of the affine step `x⁺ = A x + B u + w`.
    pub affine_entry: String,
    /// Invocations per workgroup.
    pub workgroup_size: u32,
    /// The Tape interpreter's program for binding 7 (empty when nothing is interpreted).
    pub program: Vec<u32>,
    /// The interpreter's registers per individual: binding 8 holds `registers × n` floats
    /// (0 when nothing is interpreted).
    pub registers: usize,
}

/// Offsets into the data buffer (binding 3), in `f32` elements.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DataLayout {
    /// x_0.
    pub x0: usize,
    /// u_{−1}.
    pub u_prev: usize,
    /// Parameters.
    pub params: usize,
    /// References.
    pub references: usize,
    /// Lower input bounds.
    pub u_lo: usize,
    /// Upper input bounds.
    pub u_hi: usize,
    /// Lower state bounds.
    pub x_lo: usize,
    /// Upper state bounds.
    pub x_hi: usize,
    /// A (row-major `nx × nx`).
    pub a: usize,
    /// B (row-major `nx × nu`).
    pub b: usize,
    /// w.
    pub w: usize,
    /// Total length of the fixed part (feedback rollouts append x̄ and K from here).
    pub len: usize,
}

/// The data buffer's layout for the given sizes (see the [module docs](self)).
pub fn data_layout(nx: usize, nu: usize, np: usize, nr: usize) -> DataLayout {
    let x0 = 0;
    let u_prev = x0 + nx;
    let params = u_prev + nu;
    let references = params + np;
    let u_lo = references + nr;
    let u_hi = u_lo + nu;
    let x_lo = u_hi + nu;
    let x_hi = x_lo + nx;
    let a = x_hi + nx;
    let b = a + nx * nx;
    let w = b + nx * nu;
    DataLayout { x0, u_prev, params, references, u_lo, u_hi, x_lo, x_hi, a, b, w, len: w + nx }
}

/// The bits of the cost an invocation writes when the driver stopped one of its loops early
/// (llvmpipe's 65 535-iteration cap per invocation): a NaN no arithmetic produces, so the host
/// can tell it from a diverging rollout and report an error.
pub const LOOPS_CUT_BITS: u32 = 0x7fc0_1c07;

const STAGE_ARGS: [&str; 5] = ["x", "u", "up", "p", "r"];
const TERMINAL_ARGS: [&str; 3] = ["x", "p", "r"];

/// Emits the rollout shader of `model` with the cost `cost` (see the [module docs](self)).
pub fn emit_rollout_shader(
    model: &ModelKernels,
    cost: &CostKernels,
    options: &RolloutOptions,
) -> Result<RolloutShaderSource, RolloutError> {
    let (nx, nu, np, nr) = (cost.nx, cost.nu, cost.np, cost.nr);
    let sizes =
        [("states", model.nx(), nx), ("inputs", model.inputs.len(), nu), ("parameters", model.params.len(), np)];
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
    let dof = model.dof.unwrap_or(0);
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
        .kernel(if model.dof.is_some() { KernelKind::DynamicsTerms } else { KernelKind::Xdot })
        .map_or(0, |k| k.tape.ops().len());
    let model_passes = rhs_ops > options.passes_above_ops;
    let interpreted = !module.program.is_empty();
    // Every entry point tells the interpreted functions where its registers are.
    let set_registers = if interpreted { "\n    ocp_ireg = i;\n    ocp_istride = ocp_cfg.n;" } else { "" };

    let lay = data_layout(nx, nu, np, nr);
    let (wx, wu, wp, wr) = (wgsl_array_len(nx), wgsl_array_len(nu), wgsl_array_len(np), wgsl_array_len(nr));
    let mut s = module.source;
    let _ = write!(
        s,
        "\
// ---- rollouts (ocp-codegen rollout.rs): one invocation per individual ----

const OCP_NX: u32 = {nx}u;
const OCP_NU: u32 = {nu}u;
const OCP_NP: u32 = {np}u;
const OCP_NR: u32 = {nr}u;
const OCP_DOF: u32 = {dof}u;
const OCP_OFF_X0: u32 = {x0}u;
const OCP_OFF_UPREV: u32 = {uprev}u;
const OCP_OFF_P: u32 = {op}u;
const OCP_OFF_R: u32 = {or}u;
const OCP_OFF_ULO: u32 = {ulo}u;
const OCP_OFF_UHI: u32 = {uhi}u;
const OCP_OFF_XLO: u32 = {xlo}u;
const OCP_OFF_XHI: u32 = {xhi}u;
const OCP_OFF_A: u32 = {oa}u;
const OCP_OFF_B: u32 = {ob}u;
const OCP_OFF_W: u32 = {ow}u;
const OCP_OFF_FB: u32 = {ofb}u;

struct OcpRolloutConfig {{
    n: u32,
    horizon: u32,
    knots: u32,
    substeps: u32,
    scheme: u32,
    h: f32,
    penalty: f32,
    state_bounds: u32,
    feedback: u32,
    pad0: u32,
    pad1: u32,
    pad2: u32,
}}

@group(0) @binding(0) var<uniform> ocp_cfg: OcpRolloutConfig;
@group(0) @binding(1) var<storage, read> ocp_pop: array<f32>;
@group(0) @binding(2) var<storage, read> ocp_phi: array<f32>;
@group(0) @binding(3) var<storage, read> ocp_data: array<f32>;
@group(0) @binding(4) var<storage, read_write> ocp_cost: array<f32>;

// The cost written when the driver cut a loop short (OCP_LOOPS_CUT_BITS, a NaN).
const OCP_LOOPS_CUT: u32 = {cut:#010x}u;

// Whether every loop of this invocation ran to its end: llvmpipe stops all loops of an
// invocation, without an error, once they have iterated 65 535 times in all; this loop, whose
// trip count (two, as horizon >= 1) comes from the uniform, then stops after one iteration.
fn ocp_rollout_loops_intact() -> bool {{
    let n = 1u + min(ocp_cfg.horizon, 1u);
    var k = 0u;
    for (; k < n; k = k + 1u) {{
    }}
    return k == n;
}}

// Finite (neither NaN nor ±inf), tested on the bits so that no compiler assumption on floats applies.
fn ocp_rollout_finite(v: f32) -> bool {{
    return (bitcast<u32>(v) & 0x7f800000u) != 0x7f800000u;
}}

// v clamped into the bounds of input l; NaN becomes the midpoint of finite bounds, else 0 clamped.
fn ocp_rollout_clamp(l: u32, value: f32) -> f32 {{
    let lo = ocp_data[OCP_OFF_ULO + l];
    let hi = ocp_data[OCP_OFF_UHI + l];
    var v = value;
    if (!ocp_rollout_finite(v) && (bitcast<u32>(v) & 0x007fffffu) != 0u) {{
        if (ocp_rollout_finite(lo) && ocp_rollout_finite(hi)) {{
            v = 0.5f * (lo + hi);
        }} else {{
            v = 0.0f;
        }}
    }}
    if (v < lo) {{
        v = lo;
    }}
    if (v > hi) {{
        v = hi;
    }}
    return v;
}}

// u_k of individual i: sum_j phi[k, j] U_j (zero coefficients skipped, as on the CPU), clamped
// into the input bounds.
fn ocp_rollout_input(i: u32, k: u32) -> array<f32, {wu}> {{
    var u: array<f32, {wu}>;
    let p = ocp_cfg.knots;
    let base = i * p * OCP_NU;
    for (var j = 0u; j < p; j = j + 1u) {{
        let c = ocp_phi[k * p + j];
        if (c != 0.0f) {{
            for (var l = 0u; l < OCP_NU; l = l + 1u) {{
                u[l] = u[l] + c * ocp_pop[base + j * OCP_NU + l];
            }}
        }}
    }}
    for (var l = 0u; l < OCP_NU; l = l + 1u) {{
        u[l] = ocp_rollout_clamp(l, u[l]);
    }}
    return u;
}}

// Feedback rollouts: clamp(u + K_k (x - xbar_k)), xbar (T x nx) and K (T x nu x nx, row-major)
// following the fixed part of the data buffer.
fn ocp_rollout_feedback(k: u32, x: array<f32, {wx}>, u: array<f32, {wu}>) -> array<f32, {wu}> {{
    var xv = x;
    var uv = u;
    let xb = OCP_OFF_FB + k * OCP_NX;
    let kb = OCP_OFF_FB + ocp_cfg.horizon * OCP_NX + k * OCP_NU * OCP_NX;
    for (var l = 0u; l < OCP_NU; l = l + 1u) {{
        var v = uv[l];
        for (var q = 0u; q < OCP_NX; q = q + 1u) {{
            v = v + ocp_data[kb + l * OCP_NX + q] * (xv[q] - ocp_data[xb + q]);
        }}
        uv[l] = ocp_rollout_clamp(l, v);
    }}
    return uv;
}}

// rho * sum of the squared distances of x outside the state bounds.
fn ocp_rollout_violation(x: array<f32, {wx}>) -> f32 {{
    var xv = x;
    var s = 0.0f;
    for (var q = 0u; q < OCP_NX; q = q + 1u) {{
        let v = xv[q];
        let lo = ocp_data[OCP_OFF_XLO + q];
        let hi = ocp_data[OCP_OFF_XHI + q];
        var d = 0.0f;
        if (v < lo) {{
            d = lo - v;
        }} else if (v > hi) {{
            d = v - hi;
        }}
        s = s + d * d;
    }}
    return ocp_cfg.penalty * s;
}}

// One discrete step of the model: `substeps` steps of h with u held; scheme 0 Euler,
// 1 semi-implicit Euler, 2 RK4 (its stages loop around one call of xdot).
fn ocp_rollout_model_step(x: ptr<function, array<f32, {wx}>>, u: array<f32, {wu}>, p: array<f32, {wp}>) {{
    let h = ocp_cfg.h;
    let rk4 = ocp_cfg.scheme == 2u;
    let stages = select(1u, 4u, rk4);
    for (var s = 0u; s < ocp_cfg.substeps; s = s + 1u) {{
        var x0 = *x;
        var y = x0;
        var kk: array<f32, {wx}>;
        var acc: array<f32, {wx}>;
        for (var st = 0u; st < stages; st = st + 1u) {{
            if (st > 0u) {{
                let c = select(0.5f, 1.0f, st == 3u) * h;
                for (var q = 0u; q < OCP_NX; q = q + 1u) {{
                    y[q] = x0[q] + c * kk[q];
                }}
            }}
            {xdot_name}(y, u, p, &kk);
            let w = select(1.0f, 2.0f, st == 1u || st == 2u);
            for (var q = 0u; q < OCP_NX; q = q + 1u) {{
                acc[q] = acc[q] + w * kk[q];
            }}
        }}
        let scale = select(h, h / 6.0f, rk4);
        var xn: array<f32, {wx}>;
        for (var q = 0u; q < OCP_NX; q = q + 1u) {{
            xn[q] = x0[q] + scale * acc[q];
        }}
        if (ocp_cfg.scheme == 1u) {{
            for (var q = 0u; q < OCP_DOF; q = q + 1u) {{
                xn[q] = x0[q] + h * xn[OCP_DOF + q];
            }}
        }}
        *x = xn;
    }}
}}

// x+ = A x + B u + w (A, B, w from the data buffer).
fn ocp_rollout_affine_step(x: ptr<function, array<f32, {wx}>>, u: array<f32, {wu}>) {{
    var xv = *x;
    var uv = u;
    var xn: array<f32, {wx}>;
    for (var q = 0u; q < OCP_NX; q = q + 1u) {{
        var s = ocp_data[OCP_OFF_W + q];
        for (var c = 0u; c < OCP_NX; c = c + 1u) {{
            s = s + ocp_data[OCP_OFF_A + q * OCP_NX + c] * xv[c];
        }}
        for (var l = 0u; l < OCP_NU; l = l + 1u) {{
            s = s + ocp_data[OCP_OFF_B + q * OCP_NU + l] * uv[l];
        }}
        xn[q] = s;
    }}
    *x = xn;
}}
",
        x0 = lay.x0,
        uprev = lay.u_prev,
        op = lay.params,
        or = lay.references,
        ulo = lay.u_lo,
        uhi = lay.u_hi,
        xlo = lay.x_lo,
        xhi = lay.x_hi,
        oa = lay.a,
        ob = lay.b,
        ow = lay.w,
        ofb = lay.len,
        cut = LOOPS_CUT_BITS,
    );
    let model_entry = if model_passes { "rollout_model_pass" } else { "rollout_model" }.to_string();
    let affine_entry = "rollout_affine".to_string();
    let mut looped = vec![(&affine_entry, "ocp_rollout_affine_step(&x, u);")];
    if !model_passes {
        looped.insert(0, (&model_entry, "ocp_rollout_model_step(&x, u, p);"));
    } else {
        write_pass_entry(
            &mut s,
            [&model_entry, &xdot_name, &stage_name, &terminal_name],
            options.workgroup_size,
            (wx, wu, wp, wr),
            set_registers,
        );
    }
    for (entry, step) in looped {
        let _ = write!(
            s,
            "
// The cost of individual i's rollout (+inf when not finite).
fn ocp_{entry}_cost(i: u32) -> f32 {{
    var x: array<f32, {wx}>;
    var up: array<f32, {wu}>;
    var p: array<f32, {wp}>;
    var r: array<f32, {wr}>;
    for (var q = 0u; q < OCP_NX; q = q + 1u) {{
        x[q] = ocp_data[OCP_OFF_X0 + q];
    }}
    for (var l = 0u; l < OCP_NU; l = l + 1u) {{
        up[l] = ocp_data[OCP_OFF_UPREV + l];
    }}
    for (var q = 0u; q < OCP_NP; q = q + 1u) {{
        p[q] = ocp_data[OCP_OFF_P + q];
    }}
    for (var q = 0u; q < OCP_NR; q = q + 1u) {{
        r[q] = ocp_data[OCP_OFF_R + q];
    }}
    let inf = bitcast<f32>(0x7f800000u);
    var j = 0.0f;
    for (var k = 0u; k < ocp_cfg.horizon; k = k + 1u) {{
        var u = ocp_rollout_input(i, k);
        if (ocp_cfg.feedback != 0u) {{
            u = ocp_rollout_feedback(k, x, u);
        }}
        var l: array<f32, 1>;
        {stage_name}(x, u, up, p, r, &l);
        j = j + l[0];
        {step}
        if (ocp_cfg.state_bounds != 0u) {{
            j = j + ocp_rollout_violation(x);
        }}
        up = u;
        if (!ocp_rollout_finite(j)) {{
            return inf;
        }}
    }}
    var lt: array<f32, 1>;
    {terminal_name}(x, p, r, &lt);
    j = j + lt[0];
    if (!ocp_rollout_loops_intact()) {{
        return bitcast<f32>(OCP_LOOPS_CUT);
    }}
    if (!ocp_rollout_finite(j)) {{
        return inf;
    }}
    return j;
}}

@compute @workgroup_size({wg})
fn {entry}(@builtin(global_invocation_id) gid: vec3<u32>) {{
    let i = gid.x;
    if (i >= ocp_cfg.n) {{
        return;
    }}{set_registers}
    ocp_cost[i] = ocp_{entry}_cost(i);
}}
",
            wg = options.workgroup_size,
        );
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

/// The multi-pass model step: one dispatch per `xdot` evaluation, state kept per individual in
/// `ocp_state` (binding 5), the pass in `ocp_phase` (binding 6, a uniform at a dynamic offset).
/// `names` are the entry point's and the called functions' names (`xdot`, stage and terminal
/// cost); `set_registers` the statements that place the interpreter's registers.
fn write_pass_entry(
    s: &mut String,
    [entry, xdot, stage, terminal]: [&str; 4],
    wg: u32,
    (wx, wu, wp, wr): (usize, usize, usize, usize),
    set_registers: &str,
) {
    let _ = write!(
        s,
        "
// ---- multi-pass model step: one xdot evaluation per dispatch (large models) ----
// Per individual, ocp_state holds [x0 (substep start), x, acc, kk, u, up, j].
const OCP_SLEN: u32 = 4u * OCP_NX + 2u * OCP_NU + 1u;

struct OcpRolloutPhase {{
    k: u32,
    substep: u32,
    stage: u32,
    pad: u32,
}}

@group(0) @binding(5) var<storage, read_write> ocp_state: array<f32>;
@group(0) @binding(6) var<uniform> ocp_phase: OcpRolloutPhase;

@compute @workgroup_size({wg})
fn {entry}(@builtin(global_invocation_id) gid: vec3<u32>) {{
    let i = gid.x;
    if (i >= ocp_cfg.n) {{
        return;
    }}{set_registers}
    let base = i * OCP_SLEN;
    let k = ocp_phase.k;
    let sub = ocp_phase.substep;
    let st = ocp_phase.stage;
    let rk4 = ocp_cfg.scheme == 2u;
    let stages = select(1u, 4u, rk4);
    let h = ocp_cfg.h;
    let inf = bitcast<f32>(0x7f800000u);
    var p: array<f32, {wp}>;
    var r: array<f32, {wr}>;
    for (var q = 0u; q < OCP_NP; q = q + 1u) {{
        p[q] = ocp_data[OCP_OFF_P + q];
    }}
    for (var q = 0u; q < OCP_NR; q = q + 1u) {{
        r[q] = ocp_data[OCP_OFF_R + q];
    }}
    var x0: array<f32, {wx}>;
    var x: array<f32, {wx}>;
    var acc: array<f32, {wx}>;
    var kk: array<f32, {wx}>;
    var u: array<f32, {wu}>;
    var up: array<f32, {wu}>;
    var j = 0.0f;
    if (k == 0u && sub == 0u && st == 0u) {{
        for (var q = 0u; q < OCP_NX; q = q + 1u) {{
            x[q] = ocp_data[OCP_OFF_X0 + q];
        }}
        for (var l = 0u; l < OCP_NU; l = l + 1u) {{
            up[l] = ocp_data[OCP_OFF_UPREV + l];
        }}
    }} else {{
        j = ocp_state[base + 4u * OCP_NX + 2u * OCP_NU];
        if (!ocp_rollout_finite(j)) {{
            return;
        }}
        for (var q = 0u; q < OCP_NX; q = q + 1u) {{
            x0[q] = ocp_state[base + q];
            x[q] = ocp_state[base + OCP_NX + q];
            acc[q] = ocp_state[base + 2u * OCP_NX + q];
            kk[q] = ocp_state[base + 3u * OCP_NX + q];
        }}
        for (var l = 0u; l < OCP_NU; l = l + 1u) {{
            u[l] = ocp_state[base + 4u * OCP_NX + l];
            up[l] = ocp_state[base + 4u * OCP_NX + OCP_NU + l];
        }}
    }}
    if (sub == 0u && st == 0u) {{
        u = ocp_rollout_input(i, k);
        if (ocp_cfg.feedback != 0u) {{
            u = ocp_rollout_feedback(k, x, u);
        }}
        var l: array<f32, 1>;
        {stage}(x, u, up, p, r, &l);
        j = j + l[0];
    }}
    var y: array<f32, {wx}>;
    if (st == 0u) {{
        x0 = x;
        y = x;
        for (var q = 0u; q < OCP_NX; q = q + 1u) {{
            acc[q] = 0.0f;
        }}
    }} else {{
        let c = select(0.5f, 1.0f, st == 3u) * h;
        for (var q = 0u; q < OCP_NX; q = q + 1u) {{
            y[q] = x0[q] + c * kk[q];
        }}
    }}
    {xdot}(y, u, p, &kk);
    let w = select(1.0f, 2.0f, st == 1u || st == 2u);
    for (var q = 0u; q < OCP_NX; q = q + 1u) {{
        acc[q] = acc[q] + w * kk[q];
    }}
    if (st + 1u == stages) {{
        let scale = select(h, h / 6.0f, rk4);
        for (var q = 0u; q < OCP_NX; q = q + 1u) {{
            x[q] = x0[q] + scale * acc[q];
        }}
        if (ocp_cfg.scheme == 1u) {{
            for (var q = 0u; q < OCP_DOF; q = q + 1u) {{
                x[q] = x0[q] + h * x[OCP_DOF + q];
            }}
        }}
        if (sub + 1u == ocp_cfg.substeps) {{
            if (ocp_cfg.state_bounds != 0u) {{
                j = j + ocp_rollout_violation(x);
            }}
            up = u;
            if (!ocp_rollout_finite(j)) {{
                ocp_state[base + 4u * OCP_NX + 2u * OCP_NU] = inf;
                ocp_cost[i] = inf;
                return;
            }}
            if (k + 1u == ocp_cfg.horizon) {{
                var lt: array<f32, 1>;
                {terminal}(x, p, r, &lt);
                j = j + lt[0];
                if (!ocp_rollout_finite(j)) {{
                    j = inf;
                }}
                ocp_cost[i] = j;
            }}
        }}
    }}
    for (var q = 0u; q < OCP_NX; q = q + 1u) {{
        ocp_state[base + q] = x0[q];
        ocp_state[base + OCP_NX + q] = x[q];
        ocp_state[base + 2u * OCP_NX + q] = acc[q];
        ocp_state[base + 3u * OCP_NX + q] = kk[q];
    }}
    for (var l = 0u; l < OCP_NU; l = l + 1u) {{
        ocp_state[base + 4u * OCP_NX + l] = u[l];
        ocp_state[base + 4u * OCP_NX + OCP_NU + l] = up[l];
    }}
    ocp_state[base + 4u * OCP_NX + 2u * OCP_NU] = j;
    if (!ocp_rollout_loops_intact()) {{
        ocp_state[base + 4u * OCP_NX + 2u * OCP_NU] = inf;
        ocp_cost[i] = bitcast<f32>(OCP_LOOPS_CUT);
    }}
}}
"
    );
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
