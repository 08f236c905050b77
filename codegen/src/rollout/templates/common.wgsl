// ---- rollouts (ocp-codegen rollout.rs): one invocation per individual ----

const OCP_NX: u32 = ${nx}u;
const OCP_NU: u32 = ${nu}u;
const OCP_NP: u32 = ${np}u;
const OCP_NR: u32 = ${nr}u;
const OCP_DOF: u32 = ${dof}u;
const OCP_OFF_X0: u32 = ${x0}u;
const OCP_OFF_UPREV: u32 = ${uprev}u;
const OCP_OFF_P: u32 = ${op}u;
const OCP_OFF_R: u32 = ${or}u;
const OCP_OFF_ULO: u32 = ${ulo}u;
const OCP_OFF_UHI: u32 = ${uhi}u;
const OCP_OFF_XLO: u32 = ${xlo}u;
const OCP_OFF_XHI: u32 = ${xhi}u;
const OCP_OFF_A: u32 = ${oa}u;
const OCP_OFF_B: u32 = ${ob}u;
const OCP_OFF_W: u32 = ${ow}u;
const OCP_OFF_FB: u32 = ${ofb}u;

struct OcpRolloutConfig {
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
}

@group(0) @binding(0) var<uniform> ocp_cfg: OcpRolloutConfig;
@group(0) @binding(1) var<storage, read> ocp_pop: array<f32>;
@group(0) @binding(2) var<storage, read> ocp_phi: array<f32>;
@group(0) @binding(3) var<storage, read> ocp_data: array<f32>;
@group(0) @binding(4) var<storage, read_write> ocp_cost: array<f32>;

// The cost written when the driver cut a loop short (OCP_LOOPS_CUT_BITS, a NaN).
const OCP_LOOPS_CUT: u32 = ${cut}u;

// Whether every loop of this invocation ran to its end: llvmpipe stops all loops of an
// invocation, without an error, once they have iterated 65 535 times in all; this loop, whose
// trip count (two, as horizon >= 1) comes from the uniform, then stops after one iteration.
fn ocp_rollout_loops_intact() -> bool {
    let n = 1u + min(ocp_cfg.horizon, 1u);
    var k = 0u;
    for (; k < n; k = k + 1u) {
    }
    return k == n;
}

// Finite (neither NaN nor ±inf), tested on the bits so that no compiler assumption on floats applies.
fn ocp_rollout_finite(v: f32) -> bool {
    return (bitcast<u32>(v) & 0x7f800000u) != 0x7f800000u;
}

// v clamped into the bounds of input l; NaN becomes the midpoint of finite bounds, else 0 clamped.
fn ocp_rollout_clamp(l: u32, value: f32) -> f32 {
    let lo = ocp_data[OCP_OFF_ULO + l];
    let hi = ocp_data[OCP_OFF_UHI + l];
    var v = value;
    if (!ocp_rollout_finite(v) && (bitcast<u32>(v) & 0x007fffffu) != 0u) {
        if (ocp_rollout_finite(lo) && ocp_rollout_finite(hi)) {
            v = 0.5f * (lo + hi);
        } else {
            v = 0.0f;
        }
    }
    if (v < lo) {
        v = lo;
    }
    if (v > hi) {
        v = hi;
    }
    return v;
}

// u_k of individual i: sum_j phi[k, j] U_j (zero coefficients skipped, as on the CPU), clamped
// into the input bounds.
fn ocp_rollout_input(i: u32, k: u32) -> array<f32, ${wu}> {
    var u: array<f32, ${wu}>;
    let p = ocp_cfg.knots;
    let base = i * p * OCP_NU;
    for (var j = 0u; j < p; j = j + 1u) {
        let c = ocp_phi[k * p + j];
        if (c != 0.0f) {
            for (var l = 0u; l < OCP_NU; l = l + 1u) {
                u[l] = u[l] + c * ocp_pop[base + j * OCP_NU + l];
            }
        }
    }
    for (var l = 0u; l < OCP_NU; l = l + 1u) {
        u[l] = ocp_rollout_clamp(l, u[l]);
    }
    return u;
}

// Feedback rollouts: clamp(u + K_k (x - xbar_k)), xbar (T x nx) and K (T x nu x nx, row-major)
// following the fixed part of the data buffer.
fn ocp_rollout_feedback(k: u32, x: array<f32, ${wx}>, u: array<f32, ${wu}>) -> array<f32, ${wu}> {
    var xv = x;
    var uv = u;
    let xb = OCP_OFF_FB + k * OCP_NX;
    let kb = OCP_OFF_FB + ocp_cfg.horizon * OCP_NX + k * OCP_NU * OCP_NX;
    for (var l = 0u; l < OCP_NU; l = l + 1u) {
        var v = uv[l];
        for (var q = 0u; q < OCP_NX; q = q + 1u) {
            v = v + ocp_data[kb + l * OCP_NX + q] * (xv[q] - ocp_data[xb + q]);
        }
        uv[l] = ocp_rollout_clamp(l, v);
    }
    return uv;
}

// rho * sum of the squared distances of x outside the state bounds.
fn ocp_rollout_violation(x: array<f32, ${wx}>) -> f32 {
    var xv = x;
    var s = 0.0f;
    for (var q = 0u; q < OCP_NX; q = q + 1u) {
        let v = xv[q];
        let lo = ocp_data[OCP_OFF_XLO + q];
        let hi = ocp_data[OCP_OFF_XHI + q];
        var d = 0.0f;
        if (v < lo) {
            d = lo - v;
        } else if (v > hi) {
            d = v - hi;
        }
        s = s + d * d;
    }
    return ocp_cfg.penalty * s;
}

// One discrete step of the model: `substeps` steps of h with u held; scheme 0 Euler,
// 1 semi-implicit Euler, 2 RK4 (its stages loop around one call of xdot).
fn ocp_rollout_model_step(x: ptr<function, array<f32, ${wx}>>, u: array<f32, ${wu}>, p: array<f32, ${wp}>) {
    let h = ocp_cfg.h;
    let rk4 = ocp_cfg.scheme == 2u;
    let stages = select(1u, 4u, rk4);
    for (var s = 0u; s < ocp_cfg.substeps; s = s + 1u) {
        var x0 = *x;
        var y = x0;
        var kk: array<f32, ${wx}>;
        var acc: array<f32, ${wx}>;
        for (var st = 0u; st < stages; st = st + 1u) {
            if (st > 0u) {
                ${rk4_point}
            }
            ${rk4_accumulate}
        }
        let scale = select(h, h / 6.0f, rk4);
        var xn: array<f32, ${wx}>;
        ${rk4_update}
        *x = xn;
    }
}

// x+ = A x + B u + w (A, B, w from the data buffer).
fn ocp_rollout_affine_step(x: ptr<function, array<f32, ${wx}>>, u: array<f32, ${wu}>) {
    var xv = *x;
    var uv = u;
    var xn: array<f32, ${wx}>;
    for (var q = 0u; q < OCP_NX; q = q + 1u) {
        var s = ocp_data[OCP_OFF_W + q];
        for (var c = 0u; c < OCP_NX; c = c + 1u) {
            s = s + ocp_data[OCP_OFF_A + q * OCP_NX + c] * xv[c];
        }
        for (var l = 0u; l < OCP_NU; l = l + 1u) {
            s = s + ocp_data[OCP_OFF_B + q * OCP_NU + l] * uv[l];
        }
        xn[q] = s;
    }
    *x = xn;
}
