for (var q = 0u; q < OCP_NX; q = q + 1u) {
    x[q] = ocp_data[OCP_OFF_X0 + q];
}
for (var l = 0u; l < OCP_NU; l = l + 1u) {
    up[l] = ocp_data[OCP_OFF_UPREV + l];
}
