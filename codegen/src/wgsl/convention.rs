//! The calling convention of the module's functions (see the [module docs](super)): argument
//! groups as parameters, and where an input or output scalar is in them.

use ocp_dsl::kernels::Arg;

/// The WGSL array length used for a group of `len` scalars: `max(len, 1)`.
pub fn wgsl_array_len(len: usize) -> usize {
    len.max(1)
}

/// Where a register's value is read from in the current function.
pub(super) fn input_ref(inputs: &[Arg], r: usize) -> Option<String> {
    let mut off = 0usize;
    for a in inputs {
        if r < off + a.len {
            return Some(format!("{}[{}]", a.name, r - off));
        }
        off += a.len;
    }
    None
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
    let mut off = 0usize;
    for a in outputs {
        if j < off + a.len {
            return format!("(*{})[{}]", a.name, j - off);
        }
        off += a.len;
    }
    // Unreachable after the shape check.
    String::from("(*ocp_invalid)")
}
