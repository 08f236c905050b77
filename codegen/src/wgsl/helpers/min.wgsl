// Minimum, NaN if either argument is NaN.
fn ocp_min(a: f32, b: f32) -> f32 {
    if (a != a || b != b) {
        return a + b;
    }
    return min(a, b);
}
