// The cost of individual i's rollout (+inf when not finite).
fn ocp_${entry}_cost(i: u32) -> f32 {
    var x: array<f32, ${wx}>;
    var up: array<f32, ${wu}>;
    var p: array<f32, ${wp}>;
    var r: array<f32, ${wr}>;
    ${load_start}
    ${load_params}
    let inf = bitcast<f32>(0x7f800000u);
    var j = 0.0f;
    for (var k = 0u; k < ocp_cfg.horizon; k = k + 1u) {
        var u = ocp_rollout_input(i, k);
        ${stage_cost}
        ${step}
        if (ocp_cfg.state_bounds != 0u) {
            j = j + ocp_rollout_violation(x);
        }
        up = u;
        if (!ocp_rollout_finite(j)) {
            return inf;
        }
    }
    ${terminal_cost}
    if (!ocp_rollout_loops_intact()) {
        return bitcast<f32>(OCP_LOOPS_CUT);
    }
    if (!ocp_rollout_finite(j)) {
        return inf;
    }
    return j;
}

${entry_head}
    ocp_cost[i] = ocp_${entry}_cost(i);
}
