// x^n for an integer n by binary powering.
fn ocp_powi(x: f32, n: i32) -> f32 {
    var e: u32 = u32(abs(n));
    var base = x;
    var r = 1.0f;
    loop {
        if (e == 0u) {
            break;
        }
        if ((e & 1u) == 1u) {
            r = r * base;
        }
        e = e >> 1u;
        if (e != 0u) {
            base = base * base;
        }
    }
    if (n < 0) {
        return 1.0f / r;
    }
    return r;
}
