// x' = [qd, qdd, rates] with M qdd = b solved by Cholesky (NaN where M is not positive definite).
fn ${name}(x: array<f32, ${wx}>, u: array<f32, ${wu}>, p: array<f32, ${wp}>, xd: ptr<function, array<f32, ${wx}>>) {
    var m: array<f32, ${lm}>;
    var b: array<f32, ${lb}>;
    var rates: array<f32, ${wr}>;
    ${pre}dynamics_terms(x, u, p, &m, &b, &rates);
    for (var j = 0u; j < ${n}u; j = j + 1u) {
        var d = m[j * ${n}u + j];
        for (var k = 0u; k < j; k = k + 1u) {
            d = d - m[j * ${n}u + k] * m[j * ${n}u + k];
        }
        if (!(d > 0.0f) || !(d <= 3.4028235e38f)) {
            d = ocp_f32_bits(0x7fc00000u);
        }
        d = sqrt(d);
        m[j * ${n}u + j] = d;
        for (var i = j + 1u; i < ${n}u; i = i + 1u) {
            var s = m[i * ${n}u + j];
            for (var k = 0u; k < j; k = k + 1u) {
                s = s - m[i * ${n}u + k] * m[j * ${n}u + k];
            }
            m[i * ${n}u + j] = s / d;
        }
    }
    for (var i = 0u; i < ${n}u; i = i + 1u) {
        var s = b[i];
        for (var k = 0u; k < i; k = k + 1u) {
            s = s - m[i * ${n}u + k] * b[k];
        }
        b[i] = s / m[i * ${n}u + i];
    }
    for (var ii = 0u; ii < ${n}u; ii = ii + 1u) {
        let i = ${n}u - 1u - ii;
        var s = b[i];
        for (var k = i + 1u; k < ${n}u; k = k + 1u) {
            s = s - m[k * ${n}u + i] * b[k];
        }
        b[i] = s / m[i * ${n}u + i];
    }
    for (var i = 0u; i < ${n}u; i = i + 1u) {
        (*xd)[i] = x[${n}u + i];
        (*xd)[${n}u + i] = b[i];
    }
    ${rates}
}
