//! WGSL (`f32`) functions for the kernels of a model ([`ocp_dsl::kernels`]), for GPU rollouts
//! (one invocation per individual of a population held in storage buffers).
//!
//! # Calling convention
//!
//! Every emitted kernel is one WGSL function named after [`KernelKind::name`] (with
//! [`WgslOptions::prefix`] in front). Its parameters are the kernel's argument groups in order:
//!
//! * each **input** group `g` of `n` scalars is a value `g: array<f32, N>`;
//! * each **output** group `g` of `n` scalars is a pointer `g: ptr<function, array<f32, N>>`;
//!
//! where `N = max(n, 1)` ([`wgsl_array_len`]): WGSL has no zero-length arrays, so an empty group
//! is still passed, as a one-element array that is neither read nor written. The function returns
//! nothing. WGSL requires each pointer argument to be the address of a whole function-scope
//! variable (`&m`), and two pointer arguments of one call must not alias. For example:
//!
//! ```text
//! fn dynamics_terms(x: array<f32, 4>, u: array<f32, 2>, p: array<f32, 9>,
//!                   m: ptr<function, array<f32, 4>>, b: ptr<function, array<f32, 2>>,
//!                   rates: ptr<function, array<f32, 1>>)
//! ```
//!
//! For mechanical models, [`KernelKind::Xdot`] (requested by default) means the assembled
//! right-hand side `fn xdot(x, u, p, xd: ptr<function, array<f32, NX>>)`: it calls
//! `dynamics_terms`, factors `M` with an in-place (looped) Cholesky decomposition in `f32`,
//! solves `M q̈ = b` and writes `ẋ = [q̇, q̈, ṙ]`, mirroring `CompiledModel::xdot` and
//! `linalg::cholesky_in_place` of `ocp-backends`. Where the CPU path reports a non-positive pivot
//! as an error, the GPU path sets that pivot to NaN, so q̈ (and the rollout's cost) becomes NaN.
//!
//! # Body
//!
//! The body is the Tape as straight-line SSA: `let tN: f32 = …;` for the instruction writing
//! register `N`; inputs are read as `x[i]`, constants are inlined as `f32` literals (the shortest
//! decimal that reads back as the `f32` nearest to the Tape's `f64` constant, with an `f`
//! suffix; negative ones in parentheses). Constants that are finite in `f64` but overflow `f32`
//! are an error ([`WgslError::ConstantOverflow`]) unless [`WgslOptions::allow_overflow`] is set,
//! then they become ±∞. Non-finite values cannot be WGSL literals (a constant expression must be
//! finite), so NaN and ±∞ are produced at run time by the helper `ocp_f32_bits(bits: u32)`
//! (`bitcast<f32>` of a function argument). Constants that underflow `f32` round to zero or to an
//! `f32` subnormal (which GPUs may flush to zero); `-0.0` is written `(-0.0f)`.
//!
//! Helpers are emitted only when used, once per module:
//! `ocp_stumpff(n: u32, s: f32)` (the Stumpff function `c_n(s)`, same spelling as the WGSL
//! expression printer of `ocp-cas`; Taylor series below the switch points of
//! `ocp_cas::arc::stumpff_series_threshold`, closed forms with the upward recurrence above, and
//! values scaled by `e^{−√−s/2}` for negative `s`; relative accuracy of a few `f32` ulp away from
//! the zeros), `ocp_sign`, `ocp_min`/`ocp_max` (NaN-propagating like the CPU semantics; WGSL's
//! `min`/`max` are not), `ocp_powi(x, n)` (binary powering, used for `|n| > 4`; smaller integer
//! powers are inlined products), `ocp_pow(b, e)` (the CAS's `pow`: integer exponents by
//! `ocp_powi`, `±1/2` by `sqrt`, `pow` of WGSL otherwise, NaN for negative bases) and
//! `ocp_f32_bits`. Comparisons give `select(0.0f, 1.0f, a < b)` and `select(c, a, b)` of the Tape
//! becomes WGSL's `select(b, a, c != 0.0f)` (WGSL's argument order is false value, true value,
//! condition). GPUs do not guarantee IEEE NaN semantics (drivers may assume values are finite),
//! so the NaN handling here is best effort.
//!
//! # Large kernels
//!
//! Drivers and shader compilers struggle with functions of hundreds of thousands of statements.
//! A kernel with more than [`WgslOptions::max_ops_per_function`] instructions is split into
//! parts `<kernel>_part<k>` of at most that many instructions each, called in order by the
//! kernel function. Values computed in one part and used in a later part travel through a work
//! array `var ocp_w: array<f32, W>` of the kernel function, passed to every part as
//! `ocp_w: ptr<function, array<f32, W>>`; slots are reused once their value is dead, and
//! [`WgslFunction::work_len`] reports `W`. WGSL limits function-scope memory of a shader to
//! 8192 bytes (enforced by some implementations, e.g. Tint, not by naga), i.e. about 2000 floats
//! including the argument arrays: very large split kernels (the orange arm's `coriolis`) may
//! exceed it and then need a storage-buffer work area, which this module does not emit yet.
//!
//! Tapes above [`WgslOptions::interpret_above_ops`] instructions are not emitted as code at
//! all: a fixed interpreter function runs them from a program in a storage buffer, with the
//! registers in another ([`crate::wgsl_interpreter`]; [`WgslModule::program`] and
//! [`WgslModule::registers`] say what to bind). Shader compilers then see a few hundred lines
//! whatever the Tape's size, at the price of a slower run.
//!
//! # Extra functions
//!
//! [`emit_wgsl_with`] emits any further Tapes ([`WgslTapeFunction`], e.g. a problem's stage and
//! terminal cost for the rollout shader of [`crate::rollout`]) into the same module, with the
//! same calling convention, splitting and helpers.
//!
//! # Test shaders
//!
//! [`emit_wgsl_test_shader`] wraps one kernel in a compute entry point that evaluates it at many
//! points of a storage buffer (one invocation per point).

mod convention;
mod emitter;
mod helpers;
pub mod interpreter;
mod options;

pub use convention::{f32_constant, wgsl_array_len};
pub use options::{WgslError, WgslFunction, WgslModule, WgslOptions, WgslTapeFunction};

use convention::with_offsets;

use emitter::{Emitter, Who};
use helpers::Helpers;
use ocp_dsl::kernels::{KernelKind, ModelKernels};
use std::collections::BTreeSet;
use std::fmt::Write as _;

/// Emits the WGSL functions of `model`'s kernels (see the [module docs](self) for the
/// conventions).
pub fn emit_wgsl(model: &ModelKernels, options: &WgslOptions) -> Result<WgslModule, WgslError> {
    emit_wgsl_with(model, options, &[])
}

/// [`emit_wgsl`] plus the `extra` functions, in one module that shares the helpers. The extra
/// functions follow the kernels in the source; they are not listed in [`WgslModule::functions`]
/// (which lists kernels). A name that is not a WGSL identifier, or clashes with a kernel or
/// helper (`ocp_*`), is a [`WgslError::Function`].
pub fn emit_wgsl_with(
    model: &ModelKernels,
    options: &WgslOptions,
    extra: &[WgslTapeFunction<'_>],
) -> Result<WgslModule, WgslError> {
    check_prefix(&options.prefix)?;
    let mechanical = model.info.dof.is_some();
    let kinds: Vec<KernelKind> = match &options.kinds {
        Some(list) => {
            let mut seen = BTreeSet::new();
            let mut v = Vec::new();
            for &k in list {
                let present = if mechanical && k == KernelKind::Xdot {
                    model.kernel(KernelKind::DynamicsTerms).is_some()
                } else {
                    model.kernel(k).is_some()
                };
                if !present {
                    return Err(WgslError::MissingKernel(k));
                }
                if seen.insert(k) {
                    v.push(k);
                }
            }
            v
        }
        None => WgslOptions::DEFAULT_KINDS
            .iter()
            .copied()
            .filter(|&k| {
                if mechanical && k == KernelKind::Xdot {
                    model.kernel(KernelKind::DynamicsTerms).is_some()
                } else {
                    model.kernel(k).is_some()
                }
            })
            .collect(),
    };
    let mut em = Emitter {
        options,
        helpers: Helpers::default(),
        body: String::new(),
        functions: Vec::new(),
        program: Vec::new(),
        registers: 0,
    };
    // The assembled xdot needs dynamics_terms; emit it first if not requested.
    let needs_dt = mechanical && kinds.contains(&KernelKind::Xdot);
    let mut order: Vec<KernelKind> =
        kinds.iter().copied().filter(|&k| !(mechanical && k == KernelKind::Xdot)).collect();
    if needs_dt && !order.contains(&KernelKind::DynamicsTerms) {
        order.push(KernelKind::DynamicsTerms);
    }
    for k in order {
        let kernel = model.kernel(k).ok_or(WgslError::MissingKernel(k))?;
        em.kernel(kernel)?;
    }
    if needs_dt {
        em.mechanical_xdot(model)?;
    }
    for f in extra {
        let bad = |message: &str| WgslError::Function { function: f.name.to_string(), message: message.to_string() };
        if f.name.is_empty() || check_prefix(f.name).is_err() || f.name.starts_with("ocp_") {
            return Err(bad("not a WGSL identifier outside the reserved `ocp_` helpers"));
        }
        let taken = em.functions.iter().any(|k| {
            k.name == f.name
                || (k.parts > 1 && f.name.starts_with(&k.name) && f.name[k.name.len()..].starts_with("_part"))
        });
        if taken || extra.iter().filter(|g| g.name == f.name).count() > 1 {
            return Err(bad("the name is used twice"));
        }
        em.tape_function(&Who::Function(f.name), f.name, f.inputs, f.outputs, f.tape)?;
    }
    let mut source = String::new();
    let _ = writeln!(
        source,
        "// WGSL (f32) kernels of model `{}`, generated by ocp-codegen; do not edit.\n",
        sanitize_comment(&model.info.name)
    );
    em.helpers.write(&mut source);
    if !em.program.is_empty() {
        source.push_str(&interpreter::declarations(options.interpreter_bindings));
    }
    source.push_str(&em.body);
    Ok(WgslModule { source, functions: em.functions, program: em.program, registers: em.registers })
}

/// Emits a compute shader that evaluates kernel `kind` of `model` at many points, one invocation
/// per point, with bindings (group 0)
///
/// * `@binding(0) var<storage, read> ocp_in: array<f32>`: the inputs, point after point, each
///   point the concatenation of the kernel's input groups (true lengths, no padding);
/// * `@binding(1) var<storage, read_write> ocp_out: array<f32>`: the outputs, likewise.
///
/// The number of points is `arrayLength(&ocp_out) / n_outputs` (at least one output slot per
/// point); the entry point is `@compute @workgroup_size(64) fn main`. Only `kind` (and, for the
/// assembled xdot of a mechanical model, `dynamics_terms`) is emitted; `options.kinds` is
/// ignored, and so is `options.interpret_above_ops` (the test shader binds no interpreter
/// buffers: its kernels are straight-line code). Returns the module source and the point layout
/// `(n_inputs, n_outputs)` per point.
pub fn emit_wgsl_test_shader(
    model: &ModelKernels,
    kind: KernelKind,
    options: &WgslOptions,
) -> Result<(String, usize, usize), WgslError> {
    let opts = WgslOptions { kinds: Some(vec![kind]), interpret_above_ops: usize::MAX, ..options.clone() };
    let module = emit_wgsl(model, &opts)?;
    let f = module.function(kind).ok_or(WgslError::MissingKernel(kind))?;
    let ni: usize = f.inputs.iter().map(|a| a.len).sum();
    let no: usize = f.outputs.iter().map(|a| a.len).sum();
    let mut s = module.source.clone();
    s.push_str("\n@group(0) @binding(0) var<storage, read> ocp_in: array<f32>;\n");
    s.push_str("@group(0) @binding(1) var<storage, read_write> ocp_out: array<f32>;\n\n");
    s.push_str("@compute @workgroup_size(64)\nfn main(@builtin(global_invocation_id) gid: vec3<u32>) {\n");
    s.push_str("    let i = gid.x;\n");
    let _ = writeln!(s, "    if (i >= arrayLength(&ocp_out) / {}u) {{\n        return;\n    }}", no.max(1));
    for (a, off) in with_offsets(&f.inputs) {
        let _ = writeln!(s, "    var in_{}: array<f32, {}>;", a.name, wgsl_array_len(a.len));
        if a.len > 0 {
            let _ = writeln!(
                s,
                "    for (var k = 0u; k < {}u; k = k + 1u) {{\n        in_{}[k] = ocp_in[i * {}u + {}u + k];\n    }}",
                a.len, a.name, ni, off
            );
        }
    }
    for a in &f.outputs {
        let _ = writeln!(s, "    var out_{}: array<f32, {}>;", a.name, wgsl_array_len(a.len));
    }
    let args: Vec<String> = f
        .inputs
        .iter()
        .map(|a| format!("in_{}", a.name))
        .chain(f.outputs.iter().map(|a| format!("&out_{}", a.name)))
        .collect();
    let _ = writeln!(s, "    {}({});", f.name, args.join(", "));
    for (a, off) in with_offsets(&f.outputs).filter(|(a, _)| a.len > 0) {
        let _ = writeln!(
            s,
            "    for (var k = 0u; k < {}u; k = k + 1u) {{\n        ocp_out[i * {}u + {}u + k] = out_{}[k];\n    }}",
            a.len, no, off, a.name
        );
    }
    s.push_str("}\n");
    Ok((s, ni, no))
}

fn check_prefix(p: &str) -> Result<(), WgslError> {
    let ok = p.is_empty()
        || (p.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
            && p.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
            && !p.starts_with("__"));
    if ok {
        Ok(())
    } else {
        Err(WgslError::BadPrefix(p.to_string()))
    }
}

fn sanitize_comment(s: &str) -> String {
    s.chars().map(|c| if c.is_control() { ' ' } else { c }).collect()
}

/// The WGSL helper `ocp_f32_bits(b: u32) -> f32` used by [`f32_constant`] for non-finite values.
pub const F32_BITS_HELPER: &str = helpers::BITS;
