for (var q = 0u; q < OCP_NP; q = q + 1u) {
    p[q] = ocp_data[OCP_OFF_P + q];
}
for (var q = 0u; q < OCP_NR; q = q + 1u) {
    r[q] = ocp_data[OCP_OFF_R + q];
}
