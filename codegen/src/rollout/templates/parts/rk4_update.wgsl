for (var q = 0u; q < OCP_NX; q = q + 1u) {
    ${x}[q] = x0[q] + scale * acc[q];
}
if (ocp_cfg.scheme == 1u) {
    for (var q = 0u; q < OCP_DOF; q = q + 1u) {
        ${x}[q] = x0[q] + h * ${x}[OCP_DOF + q];
    }
}
