//! The calling convention of the module's functions (see the [module docs](super)): argument
//! groups as parameters, where an input or output scalar is in them, and how a constant is
//! written.

use ocp_dsl::kernels::Arg;

/// The WGSL array length used for a group of `len` scalars: `max(len, 1)`.
pub fn wgsl_array_len(len: usize) -> usize {
    len.max(1)
}

/// The groups with the offset of each one's first scalar in the concatenation of all.
pub(super) fn with_offsets(groups: &[Arg]) -> impl Iterator<Item = (&Arg, usize)> {
    groups.iter().scan(0, |off, a| {
        let at = *off;
        *off += a.len;
        Some((a, at))
    })
}

/// The group holding scalar `i` of the concatenation of `groups`, and its index in the group.
fn locate(groups: &[Arg], i: usize) -> Option<(&Arg, usize)> {
    with_offsets(groups).find(|(a, off)| i < off + a.len).map(|(a, off)| (a, i - off))
}

/// Where a register's value is read from in the current function.
pub(super) fn input_ref(inputs: &[Arg], r: usize) -> Option<String> {
    locate(inputs, r).map(|(a, k)| format!("{}[{k}]", a.name))
}

/// The parameter list of a function with these argument groups (the calling convention).
pub(super) fn params(inputs: &[Arg], outputs: &[Arg]) -> String {
    inputs
        .iter()
        .map(|a| format!("{}: array<f32, {}>", a.name, wgsl_array_len(a.len)))
        .chain(outputs.iter().map(|a| format!("{}: ptr<function, array<f32, {}>>", a.name, wgsl_array_len(a.len))))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Output slot `j` as a WGSL place.
pub(super) fn output_place(outputs: &[Arg], j: usize) -> String {
    // Unreachable after the shape check.
    locate(outputs, j).map_or_else(|| String::from("(*ocp_invalid)"), |(a, k)| format!("(*{})[{k}]", a.name))
}

/// The WGSL expression of the `f32` nearest to `x`: a literal such as `1.5f`, `1e-7f` or
/// `(-2.0f)` (the shortest decimal that reads back as that `f32`; negative values in parentheses,
/// so the text can be an operand anywhere), or, for NaN and ±∞ (which WGSL literals cannot
/// express), a call `ocp_f32_bits(0x…u)` of the helper [`F32_BITS_HELPER`](super::F32_BITS_HELPER). `None` when `x` is
/// finite but overflows `f32` and `allow_overflow` is false (with it, such values become ±∞).
/// Values below the `f32` range round to zero (keeping the sign) or to a subnormal.
pub fn f32_constant(x: f64, allow_overflow: bool) -> Option<String> {
    if x.is_nan() {
        return Some("ocp_f32_bits(0x7fc00000u)".into());
    }
    let y = x as f32;
    if y.is_infinite() {
        if x.is_finite() && !allow_overflow {
            return None;
        }
        return Some(if y > 0.0 { "ocp_f32_bits(0x7f800000u)".into() } else { "ocp_f32_bits(0xff800000u)".into() });
    }
    let text = format!("{:?}f", y.abs());
    Some(if y.is_sign_negative() { format!("(-{text})") } else { text })
}
