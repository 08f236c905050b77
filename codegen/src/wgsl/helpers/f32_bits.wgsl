// The f32 with bit pattern `b` (NaN and infinities cannot be WGSL literals).
fn ocp_f32_bits(b: u32) -> f32 {
    return bitcast<f32>(b);
}
