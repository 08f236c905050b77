//! The calling convention of the module's functions (see the [module docs](super)): argument
//! groups as parameters, and where an input or output scalar is in them.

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
