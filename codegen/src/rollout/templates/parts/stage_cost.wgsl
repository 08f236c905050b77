if (ocp_cfg.feedback != 0u) {
    u = ocp_rollout_feedback(k, x, u);
}
var l: array<f32, 1>;
${stage}(x, u, up, p, r, &l);
j = j + l[0];
