// Stumpff function c_n(s) = sum_{k>=0} (-s)^k / (2k+n)!, in f32.
fn ocp_stumpff(n: u32, s: f32) -> f32 {
    if (s != s) {
        return s;
    }
    let a = abs(s);
    var t: f32;
    if (n == 0u) {
        t = 1.0f;
    } else if (n == 1u) {
        t = 4.0f;
    } else if (n == 2u) {
        t = 6.0f;
    } else {
        let m = f32(n) + 2.0f;
        t = m * m;
    }
    if (a < t) {
        // Taylor series, summed until the terms no longer change the sum.
        var term = 1.0f;
        for (var m = 2u; m <= n; m = m + 1u) {
            term = term / f32(m);
        }
        var sum = term;
        var d = f32(n);
        for (var k = 0u; k < 64u; k = k + 1u) {
            term = term * (-s) / ((d + 1.0f) * (d + 2.0f));
            d = d + 2.0f;
            sum = sum + term;
            if (abs(term) <= 3.0e-8f * abs(sum)) {
                break;
            }
        }
        return sum;
    }
    // Closed forms for c_0, c_1 or c_2, then c_{m+2} = (1/m! - c_m) / s up to c_n. For s < 0
    // every value is scaled by e^(-r/2), r = sqrt(-s), so that cosh and sinh do not overflow
    // before the division by powers of r.
    var c: f32;
    var m: u32;
    var scale = 1.0f;
    if (s > 0.0f) {
        if (s > 3.4028235e38f) {
            if (n == 0u) {
                return ocp_f32_bits(0x7fc00000u);
            }
            return 0.0f;
        }
        let r = sqrt(s);
        if (n == 0u) {
            return cos(r);
        }
        if ((n & 1u) == 1u) {
            c = sin(r) / r;
            m = 1u;
        } else {
            let h = sin(0.5f * r);
            c = 2.0f * h * h / s;
            m = 2u;
        }
    } else {
        let r = sqrt(-s);
        scale = exp(-0.5f * r);
        let hp = 0.5f * exp(0.5f * r);
        let hm = 0.5f * exp(-1.5f * r);
        if (n == 0u) {
            return (hp + hm) / scale;
        }
        if ((n & 1u) == 1u) {
            c = (hp - hm) / r;
            m = 1u;
        } else {
            c = (hp + hm - scale) / (-s);
            m = 2u;
        }
    }
    var inv_fact = 1.0f;
    for (var j = 2u; j <= m; j = j + 1u) {
        inv_fact = inv_fact / f32(j);
    }
    loop {
        if (m >= n) {
            break;
        }
        c = (inv_fact * scale - c) / s;
        inv_fact = inv_fact / (f32(m + 1u) * f32(m + 2u));
        m = m + 2u;
    }
    if (s < 0.0f) {
        // Undo the scaling in two steps, so that e^(r/2) overflows only with the result.
        let r = sqrt(-s);
        let g = exp(0.25f * r);
        return c * g * g;
    }
    return c;
}
