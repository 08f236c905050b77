${xdot}(y, u, p, &kk);
let w = select(1.0f, 2.0f, st == 1u || st == 2u);
for (var q = 0u; q < OCP_NX; q = q + 1u) {
    acc[q] = acc[q] + w * kk[q];
}
