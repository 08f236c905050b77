let c = select(0.5f, 1.0f, st == 3u) * h;
for (var q = 0u; q < OCP_NX; q = q + 1u) {
    y[q] = x0[q] + c * kk[q];
}
