// ---- multi-pass model step: one xdot evaluation per dispatch (large models) ----
// Per individual, ocp_state holds [x0 (substep start), x, acc, kk, u, up, j].
const OCP_SLEN: u32 = 4u * OCP_NX + 2u * OCP_NU + 1u;

struct OcpRolloutPhase {
    k: u32,
    substep: u32,
    stage: u32,
    pad: u32,
}

@group(0) @binding(5) var<storage, read_write> ocp_state: array<f32>;
@group(0) @binding(6) var<uniform> ocp_phase: OcpRolloutPhase;

${entry_head}
    let base = i * OCP_SLEN;
    let k = ocp_phase.k;
    let sub = ocp_phase.substep;
    let st = ocp_phase.stage;
    let rk4 = ocp_cfg.scheme == 2u;
    let stages = select(1u, 4u, rk4);
    let h = ocp_cfg.h;
    let inf = bitcast<f32>(0x7f800000u);
    var p: array<f32, ${wp}>;
    var r: array<f32, ${wr}>;
    ${load_params}
    var x0: array<f32, ${wx}>;
    var x: array<f32, ${wx}>;
    var acc: array<f32, ${wx}>;
    var kk: array<f32, ${wx}>;
    var u: array<f32, ${wu}>;
    var up: array<f32, ${wu}>;
    var j = 0.0f;
    if (k == 0u && sub == 0u && st == 0u) {
        ${load_start}
    } else {
        j = ocp_state[base + 4u * OCP_NX + 2u * OCP_NU];
        if (!ocp_rollout_finite(j)) {
            return;
        }
        for (var q = 0u; q < OCP_NX; q = q + 1u) {
            x0[q] = ocp_state[base + q];
            x[q] = ocp_state[base + OCP_NX + q];
            acc[q] = ocp_state[base + 2u * OCP_NX + q];
            kk[q] = ocp_state[base + 3u * OCP_NX + q];
        }
        for (var l = 0u; l < OCP_NU; l = l + 1u) {
            u[l] = ocp_state[base + 4u * OCP_NX + l];
            up[l] = ocp_state[base + 4u * OCP_NX + OCP_NU + l];
        }
    }
    if (sub == 0u && st == 0u) {
        u = ocp_rollout_input(i, k);
        ${stage_cost}
    }
    var y: array<f32, ${wx}>;
    if (st == 0u) {
        x0 = x;
        y = x;
        for (var q = 0u; q < OCP_NX; q = q + 1u) {
            acc[q] = 0.0f;
        }
    } else {
        ${rk4_point}
    }
    ${rk4_accumulate}
    if (st + 1u == stages) {
        let scale = select(h, h / 6.0f, rk4);
        ${rk4_update}
        if (sub + 1u == ocp_cfg.substeps) {
            if (ocp_cfg.state_bounds != 0u) {
                j = j + ocp_rollout_violation(x);
            }
            up = u;
            if (!ocp_rollout_finite(j)) {
                ocp_state[base + 4u * OCP_NX + 2u * OCP_NU] = inf;
                ocp_cost[i] = inf;
                return;
            }
            if (k + 1u == ocp_cfg.horizon) {
                ${terminal_cost}
                if (!ocp_rollout_finite(j)) {
                    j = inf;
                }
                ocp_cost[i] = j;
            }
        }
    }
    for (var q = 0u; q < OCP_NX; q = q + 1u) {
        ocp_state[base + q] = x0[q];
        ocp_state[base + OCP_NX + q] = x[q];
        ocp_state[base + 2u * OCP_NX + q] = acc[q];
        ocp_state[base + 3u * OCP_NX + q] = kk[q];
    }
    for (var l = 0u; l < OCP_NU; l = l + 1u) {
        ocp_state[base + 4u * OCP_NX + l] = u[l];
        ocp_state[base + 4u * OCP_NX + OCP_NU + l] = up[l];
    }
    ocp_state[base + 4u * OCP_NX + 2u * OCP_NU] = j;
    if (!ocp_rollout_loops_intact()) {
        ocp_state[base + 4u * OCP_NX + 2u * OCP_NU] = inf;
        ocp_cost[i] = bitcast<f32>(OCP_LOOPS_CUT);
    }
}
