// -1, 0 or 1; NaN for NaN.
fn ocp_sign(x: f32) -> f32 {
    if (x > 0.0f) {
        return 1.0f;
    }
    if (x < 0.0f) {
        return -1.0f;
    }
    return x * 0.0f;
}
