// b^e as the CAS means it: integer exponents up to 64 by powering, 1/2 and -1/2 by sqrt,
// pow otherwise (NaN for negative bases).
fn ocp_pow(b: f32, e: f32) -> f32 {
    if (e == trunc(e) && abs(e) <= 64.0f) {
        return ocp_powi(b, i32(e));
    }
    if (e == 0.5f) {
        return sqrt(b);
    }
    if (e == -0.5f) {
        return 1.0f / sqrt(b);
    }
    if (b != b || e != e || b < 0.0f) {
        return ocp_f32_bits(0x7fc00000u);
    }
    if (b == 0.0f) {
        if (e > 0.0f) {
            return 0.0f;
        }
        return ocp_f32_bits(0x7f800000u);
    }
    return pow(b, e);
}
