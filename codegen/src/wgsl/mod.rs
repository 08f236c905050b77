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

use crate::split::SplitPlan;
use crate::wgsl_interpreter;
use ocp_cas::{Fn1, Fn2, Op, Reg, Tape};
use ocp_dsl::kernels::{Arg, Kernel, KernelKind, ModelKernels};
use std::collections::BTreeSet;
use std::fmt::{self, Write as _};

/// What to emit and how.
#[derive(Clone, Debug)]
pub struct WgslOptions {
    /// Kernels to emit; `None` means [`WgslOptions::DEFAULT_KINDS`] restricted to the kernels the
    /// model has. An explicit list must name kernels the model has (for mechanical models
    /// [`KernelKind::Xdot`] is the assembled right-hand side, which needs `dynamics_terms`).
    pub kinds: Option<Vec<KernelKind>>,
    /// Prefix of every emitted kernel function (helpers `ocp_*` are not prefixed), so that
    /// several models can share a shader module.
    pub prefix: String,
    /// Kernels with more instructions than this are split into parts (at least 1).
    pub max_ops_per_function: usize,
    /// Emit constants that overflow `f32` as ±∞ instead of failing.
    pub allow_overflow: bool,
    /// Tapes with more instructions than this are run by the Tape interpreter
    /// ([`crate::wgsl_interpreter`]) instead of being emitted as straight-line code
    /// (`usize::MAX`, the default: never). The module then needs its program and register
    /// buffers bound (see [`WgslModule::program`]).
    pub interpret_above_ops: usize,
    /// Bindings (group 0) of the interpreter's program and register buffers (7 and 8, those of
    /// the rollout shader, by default).
    pub interpreter_bindings: [u32; 2],
}

impl WgslOptions {
    /// The kernels emitted by default: everything the rollout needs, without the Jacobian
    /// terms and the regressor.
    pub const DEFAULT_KINDS: [KernelKind; 6] = [
        KernelKind::Xdot,
        KernelKind::Jacobians,
        KernelKind::MassMatrix,
        KernelKind::Coriolis,
        KernelKind::Gravity,
        KernelKind::DynamicsTerms,
    ];
}

impl Default for WgslOptions {
    fn default() -> Self {
        WgslOptions {
            kinds: None,
            prefix: String::new(),
            max_ops_per_function: 20_000,
            allow_overflow: false,
            interpret_above_ops: usize::MAX,
            interpreter_bindings: [7, 8],
        }
    }
}

/// Why WGSL could not be emitted.
#[derive(Clone, Debug, PartialEq)]
pub enum WgslError {
    /// A requested kernel is not among the model's kernels.
    MissingKernel(KernelKind),
    /// A constant is finite in `f64` but overflows `f32` (see [`WgslOptions::allow_overflow`]).
    ConstantOverflow {
        /// The kernel.
        kernel: KernelKind,
        /// The constant.
        value: f64,
    },
    /// The kernel's argument groups do not match its Tape.
    Shape(String),
    /// The prefix is not a valid start of a WGSL identifier.
    BadPrefix(String),
    /// A Stumpff function of an order above `ocp_cas::arc::STUMPFF_MAX_ORDER` (the WGSL helper
    /// loops over the order, and in `f32` such orders are beyond the range anyway).
    StumpffOrder {
        /// The kernel.
        kernel: KernelKind,
        /// The order.
        n: u32,
    },
    /// An extra function of [`emit_wgsl_with`] (e.g. a cost) cannot be emitted.
    Function {
        /// The function's name.
        function: String,
        /// What is wrong with it.
        message: String,
    },
}

impl fmt::Display for WgslError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            WgslError::MissingKernel(k) => write!(f, "the model has no `{}` kernel", k.name()),
            WgslError::ConstantOverflow { kernel, value } => {
                write!(f, "constant {value:e} of `{}` overflows f32", kernel.name())
            }
            WgslError::Shape(s) => write!(f, "inconsistent kernel: {s}"),
            WgslError::BadPrefix(s) => write!(f, "`{s}` is not a valid WGSL identifier prefix"),
            WgslError::StumpffOrder { kernel, n } => {
                write!(f, "`{}` uses the Stumpff function of order {n}, above the supported 64", kernel.name())
            }
            WgslError::Function { function, message } => write!(f, "function `{function}`: {message}"),
        }
    }
}

impl std::error::Error for WgslError {}

/// One emitted kernel function.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct WgslFunction {
    /// What it computes.
    pub kind: KernelKind,
    /// The WGSL function name (prefix included).
    pub name: String,
    /// Input groups, in parameter order.
    pub inputs: Vec<Arg>,
    /// Output groups, in parameter order after the inputs.
    pub outputs: Vec<Arg>,
    /// Number of parts it was split into (1 when not split).
    pub parts: usize,
    /// Length of the work array between parts (0 when not split).
    pub work_len: usize,
    /// Whether it is run by the Tape interpreter (see [`WgslOptions::interpret_above_ops`]).
    pub interpreted: bool,
}

/// A WGSL module: source text and what it contains.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct WgslModule {
    /// The WGSL source (helpers first, then the kernels).
    pub source: String,
    /// The kernel functions, in emission order.
    pub functions: Vec<WgslFunction>,
    /// The interpreter's program (every interpreted function's Tape, see
    /// [`crate::wgsl_interpreter`]), to be uploaded to the storage buffer at
    /// `interpreter_bindings[0]`; empty when nothing is interpreted.
    pub program: Vec<u32>,
    /// Registers per invocation the interpreted functions need (0 when nothing is interpreted):
    /// the buffer at `interpreter_bindings[1]` holds `registers × ocp_istride` floats, and every
    /// entry point sets `ocp_ireg` and `ocp_istride` first.
    pub registers: usize,
}

impl WgslModule {
    /// The emitted function of kind `k`, if any.
    pub fn function(&self, k: KernelKind) -> Option<&WgslFunction> {
        self.functions.iter().find(|f| f.kind == k)
    }
}

/// The WGSL array length used for a group of `len` scalars: `max(len, 1)`.
pub fn wgsl_array_len(len: usize) -> usize {
    len.max(1)
}

/// A function emitted next to a model's kernels by [`emit_wgsl_with`]: any Tape (e.g. a problem's
/// stage or terminal cost) with the kernels' calling convention (input groups by value, output
/// groups through pointers, split into parts above [`WgslOptions::max_ops_per_function`]).
#[derive(Clone, Copy, Debug)]
pub struct WgslTapeFunction<'a> {
    /// The WGSL function name, used as given ([`WgslOptions::prefix`] is not added).
    pub name: &'a str,
    /// Input groups; their lengths add up to the Tape's inputs.
    pub inputs: &'a [Arg],
    /// Output groups; their lengths add up to the Tape's outputs.
    pub outputs: &'a [Arg],
    /// The program.
    pub tape: &'a Tape,
}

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
    let mechanical = model.dof.is_some();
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
        sanitize_comment(&model.name)
    );
    em.helpers.write(&mut source);
    if !em.program.is_empty() {
        source.push_str(&wgsl_interpreter::declarations(options.interpreter_bindings));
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
    let mut off = 0usize;
    for a in &f.inputs {
        let _ = writeln!(s, "    var in_{}: array<f32, {}>;", a.name, wgsl_array_len(a.len));
        if a.len > 0 {
            let _ = writeln!(
                s,
                "    for (var k = 0u; k < {}u; k = k + 1u) {{\n        in_{}[k] = ocp_in[i * {}u + {}u + k];\n    }}",
                a.len, a.name, ni, off
            );
        }
        off += a.len;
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
    let mut off = 0usize;
    for a in &f.outputs {
        if a.len > 0 {
            let _ = writeln!(
                s,
                "    for (var k = 0u; k < {}u; k = k + 1u) {{\n        ocp_out[i * {}u + {}u + k] = out_{}[k];\n    }}",
                a.len, no, off, a.name
            );
        }
        off += a.len;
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

/// A helper function of the module (`ocp_stumpff`, `ocp_sign`, …), for code emitted elsewhere
/// (the Tape interpreter) to ask for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Helper {
    Stumpff,
    Sign,
    Min,
    Max,
    Powi,
    Pow,
    Bits,
}

#[derive(Default)]
struct Helpers {
    stumpff: bool,
    sign: bool,
    min: bool,
    max: bool,
    powi: bool,
    pow: bool,
    bits: bool,
}

impl Helpers {
    /// Marks helper `h` as used.
    fn set(&mut self, h: Helper) {
        match h {
            Helper::Stumpff => self.stumpff = true,
            Helper::Sign => self.sign = true,
            Helper::Min => self.min = true,
            Helper::Max => self.max = true,
            Helper::Powi => self.powi = true,
            Helper::Pow => self.pow = true,
            Helper::Bits => self.bits = true,
        }
    }

    fn write(&self, s: &mut String) {
        if self.bits || self.pow || self.stumpff {
            s.push_str(HELPER_BITS);
        }
        if self.sign {
            s.push_str(HELPER_SIGN);
        }
        if self.min {
            s.push_str(HELPER_MIN);
        }
        if self.max {
            s.push_str(HELPER_MAX);
        }
        if self.powi || self.pow {
            s.push_str(HELPER_POWI);
        }
        if self.pow {
            s.push_str(HELPER_POW);
        }
        if self.stumpff {
            s.push_str(HELPER_STUMPFF);
        }
    }
}

const HELPER_BITS: &str = "\
// The f32 with bit pattern `b` (NaN and infinities cannot be WGSL literals).
fn ocp_f32_bits(b: u32) -> f32 {
    return bitcast<f32>(b);
}

";

const HELPER_SIGN: &str = "\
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

";

const HELPER_MIN: &str = "\
// Minimum, NaN if either argument is NaN.
fn ocp_min(a: f32, b: f32) -> f32 {
    if (a != a || b != b) {
        return a + b;
    }
    return min(a, b);
}

";

const HELPER_MAX: &str = "\
// Maximum, NaN if either argument is NaN.
fn ocp_max(a: f32, b: f32) -> f32 {
    if (a != a || b != b) {
        return a + b;
    }
    return max(a, b);
}

";

const HELPER_POWI: &str = "\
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

";

const HELPER_POW: &str = "\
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

";

const HELPER_STUMPFF: &str = "\
// Stumpff function c_n(s) = sum_{k>=0} (-s)^k / (2k+n)!, in f32.
fn ocp_stumpff(n: u32, s: f32) -> f32 {
    if (s != s) {
        return s;
    }
    let a = abs(s);
    var t: f32;
    if (n == 0u) {
        t = 1.0f;
    } else if (n == 1u) {
        t = 4.0f;
    } else if (n == 2u) {
        t = 6.0f;
    } else {
        let m = f32(n) + 2.0f;
        t = m * m;
    }
    if (a < t) {
        // Taylor series, summed until the terms no longer change the sum.
        var term = 1.0f;
        for (var m = 2u; m <= n; m = m + 1u) {
            term = term / f32(m);
        }
        var sum = term;
        var d = f32(n);
        for (var k = 0u; k < 64u; k = k + 1u) {
            term = term * (-s) / ((d + 1.0f) * (d + 2.0f));
            d = d + 2.0f;
            sum = sum + term;
            if (abs(term) <= 3.0e-8f * abs(sum)) {
                break;
            }
        }
        return sum;
    }
    // Closed forms for c_0, c_1 or c_2, then c_{m+2} = (1/m! - c_m) / s up to c_n. For s < 0
    // every value is scaled by e^(-r/2), r = sqrt(-s), so that cosh and sinh do not overflow
    // before the division by powers of r.
    var c: f32;
    var m: u32;
    var scale = 1.0f;
    if (s > 0.0f) {
        if (s > 3.4028235e38f) {
            if (n == 0u) {
                return ocp_f32_bits(0x7fc00000u);
            }
            return 0.0f;
        }
        let r = sqrt(s);
        if (n == 0u) {
            return cos(r);
        }
        if ((n & 1u) == 1u) {
            c = sin(r) / r;
            m = 1u;
        } else {
            let h = sin(0.5f * r);
            c = 2.0f * h * h / s;
            m = 2u;
        }
    } else {
        let r = sqrt(-s);
        scale = exp(-0.5f * r);
        let hp = 0.5f * exp(0.5f * r);
        let hm = 0.5f * exp(-1.5f * r);
        if (n == 0u) {
            return (hp + hm) / scale;
        }
        if ((n & 1u) == 1u) {
            c = (hp - hm) / r;
            m = 1u;
        } else {
            c = (hp + hm - scale) / (-s);
            m = 2u;
        }
    }
    var inv_fact = 1.0f;
    for (var j = 2u; j <= m; j = j + 1u) {
        inv_fact = inv_fact / f32(j);
    }
    loop {
        if (m >= n) {
            break;
        }
        c = (inv_fact * scale - c) / s;
        inv_fact = inv_fact / (f32(m + 1u) * f32(m + 2u));
        m = m + 2u;
    }
    if (s < 0.0f) {
        // Undo the scaling in two steps, so that e^(r/2) overflows only with the result.
        let r = sqrt(-s);
        let g = exp(0.25f * r);
        return c * g * g;
    }
    return c;
}

";

/// Whose code is being emitted, for error messages.
enum Who<'a> {
    Kernel(KernelKind),
    Function(&'a str),
}

impl Who<'_> {
    fn label(&self) -> String {
        match self {
            Who::Kernel(k) => k.name().to_string(),
            Who::Function(f) => f.to_string(),
        }
    }
}

struct Emitter<'o> {
    options: &'o WgslOptions,
    helpers: Helpers,
    body: String,
    functions: Vec<WgslFunction>,
    program: Vec<u32>,
    registers: usize,
}

/// Where a register's value is read from in the current function.
fn input_ref(inputs: &[Arg], r: usize) -> Option<String> {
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
pub(crate) fn params(inputs: &[Arg], outputs: &[Arg]) -> String {
    inputs
        .iter()
        .map(|a| format!("{}: array<f32, {}>", a.name, wgsl_array_len(a.len)))
        .chain(outputs.iter().map(|a| format!("{}: ptr<function, array<f32, {}>>", a.name, wgsl_array_len(a.len))))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Output slot `j` as a WGSL place.
fn output_place(outputs: &[Arg], j: usize) -> String {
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

impl Emitter<'_> {
    /// The `f32` literal (or run-time expression) of a constant.
    fn constant(&mut self, who: &Who<'_>, x: f64) -> Result<String, WgslError> {
        let text = f32_constant(x, self.options.allow_overflow).ok_or_else(|| match who {
            Who::Kernel(kind) => WgslError::ConstantOverflow { kernel: *kind, value: x },
            Who::Function(f) => {
                WgslError::Function { function: f.to_string(), message: format!("constant {x:e} overflows f32") }
            }
        })?;
        if text.contains("ocp_f32_bits") {
            self.helpers.bits = true;
        }
        Ok(text)
    }

    fn kernel(&mut self, kernel: &Kernel) -> Result<(), WgslError> {
        let name = format!("{}{}", self.options.prefix, kernel.kind.name());
        let (parts, work_len) =
            self.tape_function(&Who::Kernel(kernel.kind), &name, &kernel.inputs, &kernel.outputs, &kernel.tape)?;
        self.functions.push(WgslFunction {
            kind: kernel.kind,
            name,
            inputs: kernel.inputs.clone(),
            outputs: kernel.outputs.clone(),
            parts,
            work_len,
            interpreted: kernel.tape.ops().len() > self.options.interpret_above_ops,
        });
        Ok(())
    }

    /// Emits `tape` as the function `name` with the given argument groups; returns the number of
    /// parts and the work-array length (1 and 0 for an interpreted Tape).
    fn tape_function(
        &mut self,
        who: &Who<'_>,
        name: &str,
        inputs: &[Arg],
        outputs: &[Arg],
        tape: &Tape,
    ) -> Result<(usize, usize), WgslError> {
        let label = who.label();
        let ni: usize = inputs.iter().map(|a| a.len).sum();
        let no: usize = outputs.iter().map(|a| a.len).sum();
        if ni != tape.n_inputs() || no != tape.n_outputs() {
            return Err(WgslError::Shape(format!(
                "`{label}` has {ni} inputs and {no} outputs in its groups, its tape {} and {}",
                tape.n_inputs(),
                tape.n_outputs()
            )));
        }
        let n_reg = tape.n_registers();
        let first = tape.first_op_register() as usize;
        for op in tape.ops() {
            let mut bad = false;
            op.for_each_operand(|r| bad |= r as usize >= n_reg);
            if bad {
                return Err(WgslError::Shape(format!("`{label}` has an operand out of range")));
            }
        }
        if let Some(n) = tape.ops().iter().find_map(|op| match *op {
            Op::Stumpff(n, _) if n > ocp_cas::arc::STUMPFF_MAX_ORDER => Some(n),
            _ => None,
        }) {
            return Err(match who {
                Who::Kernel(kind) => WgslError::StumpffOrder { kernel: *kind, n },
                Who::Function(f) => WgslError::Function {
                    function: f.to_string(),
                    message: format!("uses the Stumpff function of order {n}, above the supported 64"),
                },
            });
        }
        if tape.outputs().iter().any(|&r| r as usize >= n_reg) {
            return Err(WgslError::Shape(format!("`{label}` has an output out of range")));
        }
        // Text of every non-op register.
        let mut fixed: Vec<String> = Vec::with_capacity(first);
        for r in 0..ni {
            fixed.push(input_ref(inputs, r).unwrap_or_default());
        }
        for &c in tape.constants() {
            fixed.push(self.constant(who, c)?);
        }
        let max_ops = self.options.max_ops_per_function.max(1);
        let n_ops = tape.ops().len();
        if n_ops > self.options.interpret_above_ops {
            let enc = wgsl_interpreter::encode(tape, &mut self.program)
                .map_err(|e| WgslError::Shape(format!("`{label}`: {e}")))?;
            for &c in enc.codes.iter().chain(&enc.looping_codes) {
                for &h in wgsl_interpreter::helpers_of(c) {
                    self.helpers.set(h);
                }
            }
            self.registers = self.registers.max(enc.registers);
            self.body.push_str(&wgsl_interpreter::function(name, inputs, outputs, &enc));
            return Ok((1, 0));
        }
        let (parts, work_len) = if n_ops <= max_ops {
            let _ = writeln!(self.body, "fn {name}({}) {{", params(inputs, outputs));
            for (i, op) in tape.ops().iter().enumerate() {
                let r = first + i;
                let e = self.op_text(op, &fixed, tape);
                let _ = writeln!(self.body, "    let t{r}: f32 = {e};");
            }
            for (j, &r) in tape.outputs().iter().enumerate() {
                let v = reg_text(r as usize, &fixed, first);
                let _ = writeln!(self.body, "    {} = {v};", output_place(outputs, j));
            }
            self.body.push_str("}\n\n");
            (1, 0)
        } else {
            self.split_kernel(inputs, outputs, tape, name, &fixed, max_ops)?
        };
        Ok((parts, work_len))
    }

    fn split_kernel(
        &mut self,
        inputs: &[Arg],
        outputs: &[Arg],
        tape: &Tape,
        name: &str,
        fixed: &[String],
        max_ops: usize,
    ) -> Result<(usize, usize), WgslError> {
        let first = tape.first_op_register() as usize;
        let n_ops = tape.ops().len();
        let plan = SplitPlan::new(tape, max_ops);
        let n_parts = plan.parts();
        let n_slots = plan.slots;
        let slot: Vec<usize> = plan.slot.iter().map(|s| s.unwrap_or(usize::MAX)).collect();
        let work = n_slots.max(1);
        // Output slots by defining op.
        let mut outputs_of: Vec<Vec<usize>> = vec![Vec::new(); n_ops];
        let mut early_outputs: Vec<usize> = Vec::new();
        for (j, &r) in tape.outputs().iter().enumerate() {
            let r = r as usize;
            if r >= first {
                outputs_of[r - first].push(j);
            } else {
                early_outputs.push(j);
            }
        }
        let part_params = format!("{}, ocp_w: ptr<function, array<f32, {work}>>", params(inputs, outputs));
        for k in 0..n_parts {
            let lo = k * max_ops;
            let hi = ((k + 1) * max_ops).min(n_ops);
            let _ = writeln!(self.body, "fn {name}_part{k}({part_params}) {{");
            let loads = plan.loads(tape, k);
            for d in loads {
                let _ = writeln!(self.body, "    let t{}: f32 = (*ocp_w)[{}];", d + first, slot[d]);
            }
            for d in lo..hi {
                let r = first + d;
                let e = self.op_text(&tape.ops()[d], fixed, tape);
                let _ = writeln!(self.body, "    let t{r}: f32 = {e};");
                if slot[d] != usize::MAX {
                    let _ = writeln!(self.body, "    (*ocp_w)[{}] = t{r};", slot[d]);
                }
                for &j in &outputs_of[d] {
                    let _ = writeln!(self.body, "    {} = t{r};", output_place(outputs, j));
                }
            }
            self.body.push_str("}\n\n");
        }
        let _ = writeln!(self.body, "fn {name}({}) {{", params(inputs, outputs));
        let _ = writeln!(self.body, "    var ocp_w: array<f32, {work}>;");
        let args: Vec<&str> = inputs.iter().map(|a| a.name).chain(outputs.iter().map(|a| a.name)).collect();
        for k in 0..n_parts {
            let _ = writeln!(self.body, "    {name}_part{k}({}, &ocp_w);", args.join(", "));
        }
        for j in early_outputs {
            let r = tape.outputs()[j] as usize;
            let _ = writeln!(self.body, "    {} = {};", output_place(outputs, j), fixed[r]);
        }
        self.body.push_str("}\n\n");
        Ok((n_parts, n_slots))
    }

    fn op_text(&mut self, op: &Op, fixed: &[String], tape: &Tape) -> String {
        let first = tape.first_op_register() as usize;
        let ni = tape.n_inputs();
        // naga (like the WGSL spec) folds operations on constants at shader-creation time and
        // rejects non-finite results, so constants that are the only operands of an operation
        // are passed as bit patterns through a function call, which is not folded.
        let (mut any, mut all) = (false, true);
        op.for_each_operand(|r| {
            any = true;
            all &= (ni..first).contains(&(r as usize));
        });
        let runtime_consts = any && all;
        if runtime_consts {
            self.helpers.bits = true;
        }
        let g = |r: Reg| {
            let r = r as usize;
            match tape.constants().get(r.wrapping_sub(ni)) {
                Some(&c) if runtime_consts => format!("ocp_f32_bits({:#010x}u)", (c as f32).to_bits()),
                _ => reg_text(r, fixed, first),
            }
        };
        match *op {
            Op::Add(a, b) => format!("{} + {}", g(a), g(b)),
            Op::Sub(a, b) => format!("{} - {}", g(a), g(b)),
            Op::Mul(a, b) => format!("{} * {}", g(a), g(b)),
            Op::Div(a, b) => format!("{} / {}", g(a), g(b)),
            Op::Neg(a) => format!("-{}", g(a)),
            Op::Square(a) => format!("{0} * {0}", g(a)),
            Op::Recip(a) => format!("1.0f / {}", g(a)),
            Op::Sqrt(a) => format!("sqrt({})", g(a)),
            Op::PowI(a, n) => self.powi_text(&g(a), n),
            Op::PowF(a, b) => {
                self.helpers.pow = true;
                format!("ocp_pow({}, {})", g(a), g(b))
            }
            Op::Fn1(f, a) => {
                let name = match f {
                    Fn1::Sin => "sin",
                    Fn1::Cos => "cos",
                    Fn1::Tan => "tan",
                    Fn1::Exp => "exp",
                    Fn1::Log => "log",
                    Fn1::Abs => "abs",
                    Fn1::Sign => {
                        self.helpers.sign = true;
                        "ocp_sign"
                    }
                };
                format!("{name}({})", g(a))
            }
            Op::Fn2(f, a, b) => {
                let name = match f {
                    Fn2::Atan2 => "atan2",
                    Fn2::Min => {
                        self.helpers.min = true;
                        "ocp_min"
                    }
                    Fn2::Max => {
                        self.helpers.max = true;
                        "ocp_max"
                    }
                };
                format!("{name}({}, {})", g(a), g(b))
            }
            Op::Stumpff(n, a) => {
                self.helpers.stumpff = true;
                format!("ocp_stumpff({n}u, {})", g(a))
            }
            Op::Cmp(c, a, b) => {
                let sym = c.symbol();
                format!("select(0.0f, 1.0f, {} {sym} {})", g(a), g(b))
            }
            Op::Select(c, a, b) => format!("select({}, {}, {} != 0.0f)", g(b), g(a), g(c)),
        }
    }

    fn powi_text(&mut self, a: &str, n: i32) -> String {
        match n {
            0 => "1.0f".into(),
            1 => a.to_string(),
            2..=4 => vec![a; n as usize].join(" * "),
            -4..=-1 => format!("1.0f / ({})", vec![a; n.unsigned_abs() as usize].join(" * ")),
            _ => {
                self.helpers.powi = true;
                format!("ocp_powi({a}, {n})")
            }
        }
    }

    fn mechanical_xdot(&mut self, model: &ModelKernels) -> Result<(), WgslError> {
        let dt = model.kernel(KernelKind::DynamicsTerms).ok_or(WgslError::MissingKernel(KernelKind::DynamicsTerms))?;
        let n = model.dof.unwrap_or(0);
        let len = |name: &str, v: &[Arg]| v.iter().find(|a| a.name == name).map(|a| a.len);
        let (nx, nu, np) = (len("x", &dt.inputs), len("u", &dt.inputs), len("p", &dt.inputs));
        let (lm, lb, lr) = (len("m", &dt.outputs), len("b", &dt.outputs), len("rates", &dt.outputs));
        let (Some(nx), Some(nu), Some(np), Some(lm), Some(lb), Some(na)) = (nx, nu, np, lm, lb, lr) else {
            return Err(WgslError::Shape("`dynamics_terms` lacks an argument group".into()));
        };
        if dt.inputs.len() != 3 || dt.outputs.len() != 3 || lm != n * n || lb != n || nx != 2 * n + na || n == 0 {
            return Err(WgslError::Shape("`dynamics_terms` has unexpected sizes".into()));
        }
        self.helpers.bits = true;
        let pre = &self.options.prefix;
        let name = format!("{pre}xdot");
        let (wx, wu, wp) = (wgsl_array_len(nx), wgsl_array_len(nu), wgsl_array_len(np));
        let b = &mut self.body;
        let _ = writeln!(
            b,
            "// x' = [qd, qdd, rates] with M qdd = b solved by Cholesky (NaN where M is not positive definite).\n\
             fn {name}(x: array<f32, {wx}>, u: array<f32, {wu}>, p: array<f32, {wp}>, xd: ptr<function, array<f32, {wx}>>) {{"
        );
        let _ = writeln!(b, "    var m: array<f32, {lm}>;\n    var b: array<f32, {lb}>;");
        let _ = writeln!(b, "    var rates: array<f32, {}>;", wgsl_array_len(na));
        let _ = writeln!(b, "    {pre}dynamics_terms(x, u, p, &m, &b, &rates);");
        let _ = writeln!(
            b,
            "    for (var j = 0u; j < {n}u; j = j + 1u) {{
        var d = m[j * {n}u + j];
        for (var k = 0u; k < j; k = k + 1u) {{
            d = d - m[j * {n}u + k] * m[j * {n}u + k];
        }}
        if (!(d > 0.0f) || !(d <= 3.4028235e38f)) {{
            d = ocp_f32_bits(0x7fc00000u);
        }}
        d = sqrt(d);
        m[j * {n}u + j] = d;
        for (var i = j + 1u; i < {n}u; i = i + 1u) {{
            var s = m[i * {n}u + j];
            for (var k = 0u; k < j; k = k + 1u) {{
                s = s - m[i * {n}u + k] * m[j * {n}u + k];
            }}
            m[i * {n}u + j] = s / d;
        }}
    }}
    for (var i = 0u; i < {n}u; i = i + 1u) {{
        var s = b[i];
        for (var k = 0u; k < i; k = k + 1u) {{
            s = s - m[i * {n}u + k] * b[k];
        }}
        b[i] = s / m[i * {n}u + i];
    }}
    for (var ii = 0u; ii < {n}u; ii = ii + 1u) {{
        let i = {n}u - 1u - ii;
        var s = b[i];
        for (var k = i + 1u; k < {n}u; k = k + 1u) {{
            s = s - m[k * {n}u + i] * b[k];
        }}
        b[i] = s / m[i * {n}u + i];
    }}
    for (var i = 0u; i < {n}u; i = i + 1u) {{
        (*xd)[i] = x[{n}u + i];
        (*xd)[{n}u + i] = b[i];
    }}"
        );
        if na > 0 {
            let _ = writeln!(
                b,
                "    for (var i = 0u; i < {na}u; i = i + 1u) {{\n        (*xd)[{}u + i] = rates[i];\n    }}",
                2 * n
            );
        }
        b.push_str("}\n\n");
        self.functions.push(WgslFunction {
            kind: KernelKind::Xdot,
            name,
            inputs: dt.inputs.clone(),
            outputs: vec![Arg { name: "xd", len: nx }],
            parts: 1,
            work_len: 0,
            interpreted: false,
        });
        Ok(())
    }
}

/// The WGSL expression of the `f32` nearest to `x`: a literal such as `1.5f`, `1e-7f` or
/// `(-2.0f)` (the shortest decimal that reads back as that `f32`; negative values in parentheses,
/// so the text can be an operand anywhere), or, for NaN and ±∞ (which WGSL literals cannot
/// express), a call `ocp_f32_bits(0x…u)` of the helper [`F32_BITS_HELPER`]. `None` when `x` is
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

/// The WGSL helper `ocp_f32_bits(b: u32) -> f32` used by [`f32_constant`] for non-finite values.
pub const F32_BITS_HELPER: &str = HELPER_BITS;

fn reg_text(r: usize, fixed: &[String], first: usize) -> String {
    if r < first {
        fixed.get(r).cloned().unwrap_or_default()
    } else {
        format!("t{r}")
    }
}
