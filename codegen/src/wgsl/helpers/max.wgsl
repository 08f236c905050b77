// Maximum, NaN if either argument is NaN.
fn ocp_max(a: f32, b: f32) -> f32 {
    if (a != a || b != b) {
        return a + b;
    }
    return max(a, b);
}
