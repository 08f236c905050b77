//! Rust emission: one module's worth of items per model, plain straight-line code over fixed-size
//! arrays, generic over [`Real`](https://docs.rs) scalars (`f64` and `f32`), with no heap
//! allocation and no panic path in the kernels.
//!
//! Layout of the emitted items (see [`emit_model`]):
//! * constants `NAME`, `NX`, `NU`, `NP`, `DOF` (mechanical), `STATES`, `INPUTS`, `PARAMS`,
//!   `PARAM_DEFAULTS`, `INPUT_BOUNDS`, `REGRESSOR_COLUMNS`, `KERNELS`, `WORKSPACE_LEN`;
//! * one `pub fn <kernel><R: Real>(inputs: &[R; n]…, outputs: &mut [R; m]…, w: &mut [R; WORKSPACE_LEN])`
//!   per kernel of `ocp_dsl::kernels` (argument groups in the kernel's order, matrices row-major);
//! * `struct Kernels` implementing `ocp_backends::Kernels`, `fn info()` and `fn model()` (the
//!   model as an `ocp_backends::CompiledModel`, ready for every controller).
//!
//! Large kernels are split into private `#[inline(never)]` parts of at most
//! [`RustOptions::chunk_ops`] (1000) instructions each; values that cross parts live in the caller's
//! scratch array `w` (slots reused once dead), so compile time grows linearly with the model.
//! An instruction read once in its part and not saved for later parts is written into the
//! expression that reads it (nested at most [`MAX_NESTING`] deep, lines at most rustfmt's width)
//! rather than as a `let` of its own: a quarter of the orange arm's front-end (type-check) time,
//! for the same SSA in LLVM. The text is laid out as rustfmt lays it out (checked by a test), so
//! generated files pass `rustfmt --check`.

use crate::split::SplitPlan;
use ocp_cas::print::spelling::RUST;
use ocp_cas::tape::{Op, Reg};
use ocp_cas::{Fn1, Fn2, Tape};
use ocp_dsl::kernels::{Kernel, KernelKind, ModelKernels};
use std::fmt::Write;

/// Options of the Rust emitter.
#[derive(Clone, Debug)]
pub struct RustOptions {
    /// Kernels above this many instructions are split into parts of at most this size. Every
    /// `let` opens a lexical scope nested in the previous one, and with debug info LLVM walks
    /// that nesting recursively: parts of a few thousand instructions overflow rustc's stack
    /// (compile generated code without debug info, as the generated crates' profiles do).
    pub chunk_ops: usize,
    /// Path of the runtime crate in the generated code.
    pub runtime: String,
    /// A line naming where the code came from (printed in the header comment).
    pub origin: String,
    /// Mechanical models whose `dynamics_terms` has at most this many instructions also get
    /// `Kernels::xdot_lanes`: ẋ of `ocp_backends::lanes::LANES` states at once on SIMD lanes (the
    /// CPU rollout engine's batched path). Larger models leave it out, since the lane instance
    /// of a huge kernel costs minutes of compile time.
    pub lanes_max_ops: usize,
    /// Part crates for the parts of large split kernels ([`emit_model_with_parts`]; `None`: every
    /// part in the model's own file).
    pub part_crates: Option<PartCrates>,
}

impl Default for RustOptions {
    fn default() -> Self {
        RustOptions {
            chunk_ops: 1000,
            runtime: "::ocp_backends".into(),
            origin: String::new(),
            lanes_max_ops: 12_000,
            part_crates: None,
        }
    }
}

/// Where a standalone crate (`ocp build`) puts the parts of its large kernels: in crates of their
/// own, which cargo compiles in parallel, each for `f64` (its parts' machine code is made there,
/// not in the model's crate). rustc type-checks one crate on one thread, so a model whose kernels
/// are all in one file keeps one core busy for most of its build; the orange arm's crate builds
/// in about 0.6 of the time in three part crates on two cores.
#[derive(Clone, Debug, PartialEq)]
pub struct PartCrates {
    /// Crate names: this prefix and a number (`orange_arm_parts0`, …).
    pub prefix: String,
    /// When the parts of the model's split kernels total more than this many instructions, they
    /// go to part crates of at most this many each (a module of parts is never divided).
    pub max_ops: usize,
}

/// The Rust of a model: its file, and the part crates its kernels call (see [`PartCrates`]).
#[derive(Clone, Debug, PartialEq)]
pub struct EmittedModel {
    /// The model's items.
    pub model: String,
    /// The part crates, in the order the kernels call them.
    pub part_crates: Vec<PartCrate>,
}

/// One part crate: its name and the text of its `src/lib.rs`.
#[derive(Clone, Debug, PartialEq)]
pub struct PartCrate {
    /// Crate name (a Rust identifier).
    pub name: String,
    /// The text of its `lib.rs`.
    pub source: String,
}

/// Where the parts of a split kernel go.
pub(crate) enum Parts<'a> {
    /// Modules `<kernel>_parts<g>` after the kernel, in the same file.
    Inline,
    /// Module `g` of the kernel in part crate `crate_of[g]`, whose text so far is `texts[…]`.
    Crates { crate_of: &'a [usize], names: &'a [String], texts: &'a mut [String] },
}

/// The parts of a split kernel are emitted in modules of this many: rustc puts a module's
/// functions in one codegen unit, so the parts of one module are optimized on one thread. (A
/// synthetic 50k-instruction kernel: 7.1 s in one module against 3.4 s in modules of 8 parts, on
/// two cores at opt-level 2; the orange arm's `ocp build` crate at opt-level 3, 1.3 cores busy
/// instead of 1.)
const PARTS_PER_MODULE: usize = 8;

/// Appends `text` with every non-empty line indented by `indent`.
pub(crate) fn indented(s: &mut String, indent: &str, text: &str) {
    for line in text.lines() {
        if line.is_empty() {
            s.push('\n');
        } else {
            let _ = writeln!(s, "{indent}{line}");
        }
    }
}

/// rustfmt's default line width (generated files carry no rustfmt.toml of their own).
const WIDTH: usize = 100;
/// rustfmt's default `array_width` and `fn_call_width` (60 % of the line width): longer array
/// literals and argument lists are broken over lines.
const ARRAY_WIDTH: usize = 60;

/// The Rust items of `model` (to be placed in a module of their own), every part in this one
/// text (`options.part_crates` is not read; see [`emit_model_with_parts`]).
pub fn emit_model(model: &ModelKernels, options: &RustOptions) -> String {
    emit_model_with_parts(model, &RustOptions { part_crates: None, ..options.clone() }).model
}

/// The part crate of each module of each split kernel of `plans` (`None`: no part crates, as
/// the options ask for none or the parts are small enough to stay with the model).
fn assign_part_crates(plans: &[SplitPlan], options: &RustOptions) -> Option<Vec<Vec<usize>>> {
    let max = options.part_crates.as_ref()?.max_ops.max(1);
    let modules: Vec<Vec<usize>> = plans
        .iter()
        .map(|p| {
            if !p.is_split() {
                return Vec::new();
            }
            (0..p.parts())
                .step_by(PARTS_PER_MODULE)
                .map(|first| (first..(first + PARTS_PER_MODULE).min(p.parts())).map(|q| p.range(q).len()).sum())
                .collect()
        })
        .collect();
    if modules.iter().flatten().sum::<usize>() <= max {
        return None;
    }
    let (mut at, mut load) = (0, 0);
    Some(
        modules
            .iter()
            .map(|ops| {
                ops.iter()
                    .map(|&n| {
                        if load > 0 && load + n > max {
                            at += 1;
                            load = 0;
                        }
                        load += n;
                        at
                    })
                    .collect()
            })
            .collect(),
    )
}

/// The Rust items of `model` and, when `options.part_crates` asks for them and its split
/// kernels are large enough, the part crates that hold their parts.
pub fn emit_model_with_parts(model: &ModelKernels, options: &RustOptions) -> EmittedModel {
    let rt = options.runtime.as_str();
    let mut plans: Vec<SplitPlan> =
        model.kernels.iter().map(|k| SplitPlan::new(&k.tape, options.chunk_ops.max(1))).collect();
    let workspace_len = plans.iter().map(|p| p.slots).max().unwrap_or(0);
    let assignment = assign_part_crates(&plans, options);
    let crate_names: Vec<String> = match (&assignment, &options.part_crates) {
        (Some(a), Some(pc)) => {
            let n = a.iter().flatten().max().map_or(0, |&m| m + 1);
            (0..n).map(|i| format!("{}{i}", pc.prefix)).collect()
        }
        _ => Vec::new(),
    };
    let mut crate_texts = vec![String::new(); crate_names.len()];
    let mut s = String::new();
    let origin = if options.origin.is_empty() { String::new() } else { format!(" from {}", options.origin) };
    let _ = writeln!(s, "// @generated by ocp-codegen {}{origin}. Do not edit.", env!("CARGO_PKG_VERSION"));
    let _ = writeln!(s, "// Model `{}`: {}.", model.name, summary(model));
    s.push('\n');
    let _ = writeln!(s, "#[allow(unused_imports)]");
    let _ = writeln!(s, "use {rt}::lanes::{{self, Lanes}};");
    let _ = writeln!(s, "#[allow(unused_imports)]");
    let _ = writeln!(s, "use {rt}::runtime::{{self as rt, Real}};");
    let _ = writeln!(s, "#[allow(unused_imports)]");
    let _ = writeln!(s, "use {rt}::{{CompiledModel, KernelKind, ModelError, ModelInfo}};");
    s.push('\n');
    constants(&mut s, model, workspace_len, &crate_names);
    let terms = model.kernel(KernelKind::DynamicsTerms).filter(|_| model.dof.is_some());
    let assembled = terms.is_some();
    let lanes = terms.is_some_and(|k| k.tape.ops().len() <= options.lanes_max_ops);
    for (i, (k, plan)) in model.kernels.iter().zip(plans.iter_mut()).enumerate() {
        s.push('\n');
        let mut parts = match &assignment {
            Some(a) => Parts::Crates { crate_of: &a[i], names: &crate_names, texts: &mut crate_texts },
            None => Parts::Inline,
        };
        kernel_fn(&mut s, k, plan, lanes, &mut parts);
    }
    if assembled {
        s.push('\n');
        assembled_xdot(&mut s, lanes);
    }
    s.push('\n');
    kernels_impl(&mut s, model, rt, assembled, lanes);
    let n = crate_names.len();
    let part_crates = crate_names
        .into_iter()
        .zip(crate_texts)
        .enumerate()
        .map(|(i, (name, modules))| {
            let mut t = String::new();
            let _ = writeln!(t, "// @generated by ocp-codegen {}{origin}. Do not edit.", env!("CARGO_PKG_VERSION"));
            let _ = writeln!(
                t,
                "//! Part crate {} of {n} of model `{}`: parts of its split kernels in `f64`, compiled",
                i + 1,
                model.name
            );
            let _ = writeln!(t, "//! in parallel with the other part crates and called by the model's crate.");
            let _ = writeln!(t, "#![allow(clippy::all)]");
            let _ = writeln!(t, "#![forbid(unsafe_code)]");
            t.push('\n');
            let _ = writeln!(t, "#[allow(unused_imports)]");
            let _ = writeln!(t, "use {rt}::runtime::{{self as rt, Real}};");
            t.push('\n');
            let _ = writeln!(t, "/// Length of the model's scratch array `w` (its `WORKSPACE_LEN`).");
            let _ = writeln!(t, "pub const WORKSPACE_LEN: usize = {workspace_len};");
            t.push('\n');
            let _ = writeln!(t, "/// The scalar of this crate's code.");
            let _ = writeln!(t, "type R = f64;");
            t.push_str(&modules);
            PartCrate { name, source: t }
        })
        .collect();
    EmittedModel { model: s, part_crates }
}

/// The part crates a file emitted by [`emit_model_with_parts`] calls, read back from its
/// `PART_CRATES` constant (empty when it has none).
pub fn part_crates_of(code: &str) -> Vec<String> {
    let Some(at) = code.find(PART_CRATES_ITEM) else { return Vec::new() };
    let rest = &code[at + PART_CRATES_ITEM.len()..];
    let list = rest.split("];").next().unwrap_or("");
    list.split(',').map(|n| n.trim().trim_matches('"').to_string()).filter(|n| !n.is_empty()).collect()
}

/// The head of the `PART_CRATES` item (what [`part_crates_of`] looks for).
const PART_CRATES_ITEM: &str = "pub const PART_CRATES: &[&str] = &[";

/// `xdot` of a mechanical model: `dynamics_terms`, then the Cholesky solve of `ocp_backends`
/// (`#[inline(always)]` with `lanes`, as they are then compiled inside `lanes::accelerated`).
fn assembled_xdot(s: &mut String, lanes: bool) {
    let inline = if lanes { "#[inline(always)]\n" } else { "" };
    s.push_str(&format!(
        "/// `ẋ = [q̇, M⁻¹ b, ṙ]`: `dynamics_terms`, then `M q̈ = b` solved by Cholesky in fixed-size
/// arrays. Fails only when M is not positive definite at this state (or holds NaN).
{inline}pub fn xdot<R: Real>(
    x: &[R; NX],
    u: &[R; NU],
    p: &[R; NP],
    xdot: &mut [R; NX],
    w: &mut [R; WORKSPACE_LEN],
) -> Result<(), ModelError> {{
    let mut m = [R::ZERO; DOF * DOF];
    let mut b = [R::ZERO; DOF];
    let mut rates = [R::ZERO; NX - 2 * DOF];
    dynamics_terms(x, u, p, &mut m, &mut b, &mut rates, w);
    rt::assemble_xdot(x, &mut m, &mut b, &rates, xdot)
}}

/// [`xdot`] on slices (checked against the model's sizes), in any [`Real`].
{inline}pub fn xdot_checked<R: Real>(
    x: &[R],
    u: &[R],
    p: &[R],
    out: &mut [R],
    w: &mut [R],
) -> Result<(), ModelError> {{
    let w = rt::array_mut::<R, WORKSPACE_LEN>(\"workspace\", w)?;
    let (x, u, p) = (rt::array(\"x\", x)?, rt::array(\"u\", u)?, rt::array(\"p\", p)?);
    self::xdot(x, u, p, rt::array_mut(\"xdot\", out)?, w)
}}
"
    ));
}

fn summary(model: &ModelKernels) -> String {
    let ops: usize = model.kernels.iter().map(|k| k.tape.ops().len()).sum();
    let mut t = format!(
        "{} states, {} inputs, {} parameters, {} kernels, {ops} instructions",
        model.nx(),
        model.nu(),
        model.np(),
        model.kernels.len()
    );
    for (k, why) in &model.omitted {
        let _ = write!(t, "; `{}` left out ({why})", k.name());
    }
    t
}

// ---------------------------------------------------------------- constants

fn constants(s: &mut String, model: &ModelKernels, workspace_len: usize, part_crates: &[String]) {
    let item = |s: &mut String, doc: &str, head: &str, value: &str| {
        let _ = writeln!(s, "/// {doc}");
        let _ = writeln!(s, "{head} = {value};");
    };
    item(s, "Model name.", "pub const NAME: &str", &string_lit(&model.name));
    item(s, "Number of states.", "pub const NX: usize", &model.nx().to_string());
    item(s, "Number of inputs.", "pub const NU: usize", &model.nu().to_string());
    item(s, "Number of parameters.", "pub const NP: usize", &model.np().to_string());
    if let Some(n) = model.dof {
        item(
            s,
            "Joint coordinates (the states are q, then q̇, then actuator states).",
            "pub const DOF: usize",
            &n.to_string(),
        );
    }
    item(
        s,
        "Length of the scratch array `w` every kernel takes (values shared by the parts of a split kernel).",
        "pub const WORKSPACE_LEN: usize",
        &workspace_len.to_string(),
    );
    let strs = |v: &[String]| v.iter().map(|x| string_lit(x)).collect::<Vec<_>>();
    array_item(s, "State names in order.", "pub const STATES: &[&str] = &", &strs(&model.states));
    array_item(s, "Input names in order.", "pub const INPUTS: &[&str] = &", &strs(&model.inputs));
    array_item(s, "Parameter names in order.", "pub const PARAMS: &[&str] = &", &strs(&model.params));
    let defaults: Vec<String> = model.param_defaults.iter().map(|&x| f64_expr(x)).collect();
    array_item(s, "Default parameter values (SI units).", "pub const PARAM_DEFAULTS: [f64; NP] = ", &defaults);
    let bounds: Vec<String> =
        model.input_bounds.iter().map(|&(lo, hi)| format!("({}, {})", f64_expr(lo), f64_expr(hi))).collect();
    array_item(s, "Bounds of each input (±∞ where none).", "pub const INPUT_BOUNDS: [(f64, f64); NU] = ", &bounds);
    array_item(
        s,
        "Names of the regressor's columns (empty without a regressor).",
        "pub const REGRESSOR_COLUMNS: &[&str] = &",
        &strs(&model.regressor_columns),
    );
    let kinds: Vec<String> = model.kernels.iter().map(|k| format!("KernelKind::{:?}", k.kind)).collect();
    array_item(s, "The kernels this model provides.", "pub const KERNELS: &[KernelKind] = &", &kinds);
    if !part_crates.is_empty() {
        array_item(
            s,
            "The part crates that hold the parts of the split kernels (compiled there for `f64`).",
            &PART_CRATES_ITEM[..PART_CRATES_ITEM.len() - 1],
            &strs(part_crates),
        );
    }
}

/// `head[items];` laid out as rustfmt does: one line if it fits, else rustfmt's "mixed" layout
/// for short items and one item per line otherwise.
fn array_item(s: &mut String, doc: &str, head: &str, items: &[String]) {
    let _ = writeln!(s, "/// {doc}");
    let bracketed = format!("[{}]", items.join(", "));
    let one_line = format!("{head}{bracketed};");
    if one_line.len() <= WIDTH && bracketed.chars().count() <= ARRAY_WIDTH {
        let _ = writeln!(s, "{one_line}");
        return;
    }
    let _ = writeln!(s, "{head}[");
    if items.iter().all(|i| i.len() <= 10) {
        let mut line = String::from("   ");
        for item in items {
            if line.len() + 1 + item.len() + 1 > WIDTH {
                let _ = writeln!(s, "{line}");
                line = String::from("   ");
            }
            line.push(' ');
            line.push_str(item);
            line.push(',');
        }
        let _ = writeln!(s, "{line}");
    } else {
        for item in items {
            let _ = writeln!(s, "    {item},");
        }
    }
    let _ = writeln!(s, "];");
}

fn string_lit(x: &str) -> String {
    format!("{x:?}")
}

/// An `f64` constant as a Rust expression that reads back bit for bit.
pub(crate) fn f64_expr(x: f64) -> String {
    if x.is_nan() {
        "f64::NAN".into()
    } else if x == f64::INFINITY {
        "f64::INFINITY".into()
    } else if x == f64::NEG_INFINITY {
        "f64::NEG_INFINITY".into()
    } else {
        let t = format!("{x:?}");
        if t.contains(['.', 'e', 'E']) {
            t
        } else {
            format!("{t}.0")
        }
    }
}

// ---------------------------------------------------------------- kernels

/// Names of a kernel's input groups and where each input register belongs.
struct Operands<'k> {
    kernel: &'k Kernel,
    n_inputs: usize,
    base: usize,
    input_names: Vec<(&'static str, usize)>,
}

impl<'k> Operands<'k> {
    fn new(kernel: &'k Kernel) -> Self {
        let mut input_names = Vec::new();
        for a in &kernel.inputs {
            for i in 0..a.len {
                input_names.push((a.name, i));
            }
        }
        Operands {
            kernel,
            n_inputs: kernel.tape.n_inputs(),
            base: kernel.tape.first_op_register() as usize,
            input_names,
        }
    }

    fn is_const(&self, r: Reg) -> bool {
        let r = r as usize;
        r >= self.n_inputs && r < self.base
    }

    /// The operand text of register `r` (values of earlier parts are loaded into locals of the
    /// same name at the top of each part).
    fn name(&self, r: Reg) -> String {
        let r = r as usize;
        if r < self.n_inputs {
            let (g, i) = self.input_names[r];
            format!("{g}[{i}]")
        } else if r < self.base {
            format!("k{}", r - self.n_inputs)
        } else {
            format!("t{}", r - self.base)
        }
    }
}

/// The Rust expression of `op` (spelled by the Rust table of `ocp_cas::print::spelling`), its
/// operands written by `name(r, operator)` (`operator`: the operand of an arithmetic operator
/// or a method's receiver, where a compound operand needs parentheses; not a function's
/// argument).
fn expr_of(op: &Op, name: &dyn Fn(Reg, bool) -> String) -> String {
    RUST.instruction(op, name)
}

/// `head(params) {` on one line if it fits in the width at `indent`, else one parameter a line.
fn signature(s: &mut String, indent: &str, head: &str, params: &[String], tail: &str) {
    let one = format!("{indent}{head}({}){tail} {{", params.join(", "));
    if one.len() <= WIDTH {
        let _ = writeln!(s, "{one}");
        return;
    }
    let _ = writeln!(s, "{indent}{head}(");
    for p in params {
        let _ = writeln!(s, "{indent}    {p},");
    }
    let _ = writeln!(s, "{indent}){tail} {{");
}

/// `name(args);` at `indent`, laid out as rustfmt does.
fn call(s: &mut String, indent: &str, name: &str, args: &[String]) {
    let one = format!("{indent}{name}({});", args.join(", "));
    if one.len() <= WIDTH && args.join(", ").chars().count() <= ARRAY_WIDTH {
        let _ = writeln!(s, "{one}");
        return;
    }
    let _ = writeln!(s, "{indent}{name}(");
    for a in args {
        let _ = writeln!(s, "{indent}    {a},");
    }
    let _ = writeln!(s, "{indent});");
}

fn kernel_fn(s: &mut String, k: &Kernel, plan: &SplitPlan, lanes: bool, parts: &mut Parts) {
    let inline = lanes && k.kind == KernelKind::DynamicsTerms;
    function(s, k.kind.name(), describe(k.kind), k, plan, inline, parts);
}

/// The function `name` computing `k`'s Tape (`what` is its doc line); `k.kind` is not read, so
/// other Tapes (a problem's cost) are emitted through it too.
///
/// `inline`: the function is called on lanes inside `lanes::accelerated` (AVX2) and should be
/// compiled there, so it is `#[inline(always)]` — unless it is split into parts (more than
/// `RustOptions::chunk_ops` instructions), which stay `#[inline(never)]` to bound LLVM's work
/// per function (and so run without the vector features). The parts go where `parts` says.
pub(crate) fn function(
    s: &mut String,
    name: &str,
    what: &str,
    k: &Kernel,
    plan: &SplitPlan,
    inline: bool,
    parts: &mut Parts,
) {
    let tape = &k.tape;
    let ops = Operands::new(k);
    let split = plan.is_split();
    // a split function stays split, parts `#[inline(never)]`: inlining its parts into one lane
    // function multiplied the release build time of the models crate
    let inline = inline && !split;
    // Which input groups and which constants each part reads.
    let n_parts = plan.parts();
    let mut group_used = vec![vec![false; k.inputs.len()]; n_parts + 1];
    let mut const_used = vec![vec![false; tape.constants().len()]; n_parts + 1];
    let group_of = |r: usize| {
        let mut at = 0;
        for (g, a) in k.inputs.iter().enumerate() {
            if r < at + a.len {
                return g;
            }
            at += a.len;
        }
        0
    };
    let mut op_outputs: Vec<Vec<(usize, usize)>> = vec![Vec::new(); n_parts];
    let mut tail_outputs: Vec<(usize, usize, Reg)> = Vec::new();
    {
        let mut at = 0;
        for (g, a) in k.outputs.iter().enumerate() {
            for j in 0..a.len {
                let r = tape.outputs()[at + j];
                let ru = r as usize;
                if ru >= ops.base {
                    let i = ru - ops.base;
                    op_outputs[plan.part_of(i)].push((g, j));
                } else {
                    tail_outputs.push((g, j, r));
                }
            }
            at += a.len;
        }
    }
    for p in 0..n_parts {
        for op in &tape.ops()[plan.range(p)] {
            op.for_each_operand(|r| {
                let ru = r as usize;
                if ru < ops.n_inputs {
                    group_used[p][group_of(ru)] = true;
                } else if ops.is_const(r) {
                    const_used[p][ru - ops.n_inputs] = true;
                }
            });
        }
    }
    for &(_, _, r) in &tail_outputs {
        let ru = r as usize;
        if ru < ops.n_inputs {
            group_used[n_parts][group_of(ru)] = true;
        } else {
            const_used[n_parts][ru - ops.n_inputs] = true;
        }
    }
    let outputs_written_in = |p: usize| -> Vec<bool> {
        let mut w = vec![false; k.outputs.len()];
        for &(g, _) in &op_outputs[p] {
            w[g] = true;
        }
        w
    };
    let params = |inputs_used: &[bool], outputs_used: &[bool], w_used: bool| -> Vec<String> {
        let mut v: Vec<String> = k
            .inputs
            .iter()
            .zip(inputs_used)
            .map(|(a, &u)| format!("{}{}: &[R; {}]", if u { "" } else { "_" }, a.name, a.len))
            .collect();
        v.extend(
            k.outputs
                .iter()
                .zip(outputs_used)
                .map(|(a, &u)| format!("{}{}: &mut [R; {}]", if u { "" } else { "_" }, a.name, a.len)),
        );
        v.push(format!("{}w: &mut [R; WORKSPACE_LEN]", if w_used { "" } else { "_" }));
        v
    };
    let doc_args = |groups: &[ocp_dsl::kernels::Arg]| {
        groups.iter().map(|a| format!("{}[{}]", a.name, a.len)).collect::<Vec<_>>().join(", ")
    };
    // The public function.
    let where_parts = match parts {
        Parts::Crates { crate_of, names, .. } if split => {
            let mut used: Vec<&str> = crate_of.iter().map(|&c| names[c].as_str()).collect();
            used.dedup();
            let list: Vec<String> = used.iter().map(|n| format!("`{n}`")).collect();
            format!(" compiled in {}", list.join(", "))
        }
        _ => String::new(),
    };
    let _ = writeln!(
        s,
        "/// `{name}({}) → {}`: {} ({} instructions{}).",
        doc_args(&k.inputs),
        doc_args(&k.outputs),
        what,
        tape.ops().len(),
        if split { format!(", in {n_parts} parts{where_parts}") } else { String::new() }
    );
    if split {
        let mut in_used = group_used[n_parts].clone();
        let mut out_used: Vec<bool> = vec![false; k.outputs.len()];
        for &(g, _, _) in &tail_outputs {
            out_used[g] = true;
        }
        // The public function passes everything to its parts.
        for u in in_used.iter_mut() {
            *u = true;
        }
        for u in out_used.iter_mut() {
            *u = true;
        }
        let all = params(&in_used, &out_used, true);
        signature(s, "", &format!("pub fn {name}<R: Real>"), &all, "");
        let names: Vec<String> = k
            .inputs
            .iter()
            .map(|a| a.name.to_string())
            .chain(k.outputs.iter().map(|a| a.name.to_string()))
            .chain(["w".to_string()])
            .collect();
        match parts {
            Parts::Inline => {
                for p in 0..n_parts {
                    call(s, "    ", &format!("{name}_parts{}::{name}_part{p}", p / PARTS_PER_MODULE), &names);
                }
                tail(s, &ops, &tail_outputs, &const_used[n_parts], tape, k);
                let _ = writeln!(s, "}}");
            }
            Parts::Crates { crate_of, names: crates, .. } => {
                f64_dispatch(s, name, k, &names);
                let _ = writeln!(s, "}}");
                s.push('\n');
                let _ =
                    writeln!(s, "/// [`{name}`] in `f64`: the parts in the part crates, then the outputs they leave.");
                let _ = writeln!(s, "mod {name}_f64 {{");
                let _ = writeln!(s, "    #[allow(unused_imports)]");
                let _ = writeln!(s, "    use super::*;");
                s.push('\n');
                let _ = writeln!(s, "    type R = f64;");
                s.push('\n');
                signature(s, "    ", "pub(super) fn run", &all, "");
                let mut text = String::new();
                for (g, &c) in crate_of.iter().enumerate() {
                    call(&mut text, "    ", &format!("::{}::{name}_parts{g}::run", crates[c]), &names);
                }
                tail(&mut text, &ops, &tail_outputs, &const_used[n_parts], tape, k);
                indented(s, "    ", &text);
                let _ = writeln!(s, "    }}");
                let _ = writeln!(s, "}}");
            }
        }
        for (g, first) in (0..n_parts).step_by(PARTS_PER_MODULE).enumerate() {
            let last = (first + PARTS_PER_MODULE).min(n_parts) - 1;
            let in_crate = matches!(parts, Parts::Crates { .. });
            let mut m = String::new();
            m.push('\n');
            if in_crate {
                let _ = writeln!(
                    m,
                    "/// Parts {first} to {last} of `{name}`, called in order by [`run`]({name}_parts{g}::run)."
                );
                let _ = writeln!(m, "pub mod {name}_parts{g} {{");
            } else {
                let _ = writeln!(m, "/// Parts {first} to {last} of [`{name}`].");
                let _ = writeln!(m, "mod {name}_parts{g} {{");
            }
            let _ = writeln!(m, "    #[allow(unused_imports)]");
            let _ = writeln!(m, "    use super::*;");
            if in_crate {
                m.push('\n');
                let _ = writeln!(m, "    /// Parts {first} to {last} in order.");
                signature(&mut m, "    ", "pub fn run", &all, "");
                for p in first..=last {
                    call(&mut m, "        ", &format!("{name}_part{p}"), &names);
                }
                let _ = writeln!(m, "    }}");
            }
            for p in first..=last {
                m.push('\n');
                let _ = writeln!(m, "    #[inline(never)]");
                let w_used = plan.range(p).any(|i| plan.slot[i].is_some()) || !plan.loads(tape, p).is_empty();
                let head = if in_crate {
                    format!("fn {name}_part{p}")
                } else {
                    format!("pub(super) fn {name}_part{p}<R: Real>")
                };
                signature(&mut m, "    ", &head, &params(&group_used[p], &outputs_written_in(p), w_used), "");
                let mut text = String::new();
                body(&mut text, &ops, plan, p, &const_used[p], tape, k, &op_outputs[p]);
                indented(&mut m, "    ", &text);
                let _ = writeln!(m, "    }}");
            }
            let _ = writeln!(m, "}}");
            match parts {
                Parts::Inline => s.push_str(&m),
                Parts::Crates { crate_of, texts, .. } => texts[crate_of[g]].push_str(&m),
            }
        }
    } else {
        let mut out_used = outputs_written_in(0);
        for &(g, _, _) in &tail_outputs {
            out_used[g] = true;
        }
        let mut in_used = group_used[0].clone();
        for (u, t) in in_used.iter_mut().zip(&group_used[1]) {
            *u |= *t;
        }
        let mut consts = const_used[0].clone();
        for (u, t) in consts.iter_mut().zip(&const_used[1]) {
            *u |= *t;
        }
        if inline {
            let _ = writeln!(s, "#[inline(always)]");
        }
        signature(s, "", &format!("pub fn {name}<R: Real>"), &params(&in_used, &out_used, false), "");
        body(s, &ops, plan, 0, &consts, tape, k, &op_outputs[0]);
        tail(s, &ops, &tail_outputs, &[], tape, k);
        let _ = writeln!(s, "}}");
    }
}

/// The body of a kernel whose parts are in part crates: in `f64` the `f64` code (the branch is
/// decided at compile time, so the model's crate compiles nothing else for `f64`); in any other
/// [`Real`] the same code value by value ([`Real::WIDTH`] of them: one for `f32`, one per SIMD
/// lane), rounded back. `args` are the names of the kernel's arguments, `w` last.
fn f64_dispatch(s: &mut String, name: &str, k: &Kernel, args: &[String]) {
    let _ = writeln!(s, "    if R::IS_F64 {{");
    let groups = k.inputs.iter().map(|a| (a, false)).chain(k.outputs.iter().map(|a| (a, true)));
    for a in args {
        let view = if a == "w" || k.outputs.iter().any(|o| o.name == *a) { "as_f64s_mut" } else { "as_f64s" };
        let one = format!("let Some({a}) = R::{view}({a}) else {{ return }};");
        if one.chars().count() <= LET_ELSE_WIDTH {
            let _ = writeln!(s, "        {one}");
        } else {
            let _ = writeln!(s, "        let Some({a}) = R::{view}({a}) else {{");
            let _ = writeln!(s, "            return;");
            let _ = writeln!(s, "        }};");
        }
    }
    call(s, "        ", &format!("{name}_f64::run"), args);
    let _ = writeln!(s, "    }} else {{");
    let _ = writeln!(s, "        for l in 0..R::WIDTH {{");
    let mut lane_args = Vec::new();
    for (a, out) in groups {
        if out {
            let _ = writeln!(s, "            let mut {}_l = [0.0; {}];", a.name, a.len);
            lane_args.push(format!("&mut {}_l", a.name));
        } else {
            let _ = writeln!(s, "            let {0}_l = rt::lane({0}, l);", a.name);
            lane_args.push(format!("&{}_l", a.name));
        }
    }
    let _ = writeln!(s, "            let mut w_l = [0.0; WORKSPACE_LEN];");
    lane_args.push("&mut w_l".into());
    call(s, "            ", &format!("{name}_f64::run"), &lane_args);
    for a in &k.outputs {
        let _ = writeln!(s, "            rt::set_lane({0}, l, &{0}_l);", a.name);
    }
    let _ = writeln!(s, "        }}");
    let _ = writeln!(s, "    }}");
}

/// rustfmt's `single_line_let_else_max_width` (half the line width by default): longer
/// `let … else { return };` statements are broken over three lines.
const LET_ELSE_WIDTH: usize = 50;

fn describe(kind: KernelKind) -> &'static str {
    match kind {
        KernelKind::Xdot => "ẋ = f(x, u, p)",
        KernelKind::Jacobians => "ẋ, A = ∂f/∂x and B = ∂f/∂u (row-major)",
        KernelKind::MassMatrix => "the mass matrix M(q) (row-major)",
        KernelKind::Coriolis => "the Coriolis and centrifugal torques C(q, q̇) q̇",
        KernelKind::Gravity => "g(q), the torque that holds the robot",
        KernelKind::DynamicsTerms => "M(q), b = τ − C q̇ − g − D q̇ − K q and the actuator-state rates",
        KernelKind::JacobianTerms => "∂r/∂x, ∂r/∂u of r = b − M(q) q̈ and ∂ṙ/∂x, ∂ṙ/∂u of the actuator rates",
        KernelKind::Regressor => "the regressor Y and the parameter-free part f₀ of M q̈_r + C q̇_r + g + D q̇ + K q",
    }
}

fn const_lets(s: &mut String, used: &[bool], tape: &Tape) {
    for (j, (&u, &c)) in used.iter().zip(tape.constants()).enumerate() {
        if u {
            let _ = writeln!(s, "    let k{j} = R::lit({});", f64_expr(c));
        }
    }
}

/// `Some(a)` when instruction `i` is `atan2(sin a, cos a)` — an angle wrapped into (−π, π], the
/// usual form of angle errors in costs — with its sine and cosine in `part` (so `a` is in scope):
/// emitted as `rt::wrap_angle(a)`, a reduction by 2π instead of three transcendental functions.
/// The sine and cosine stay (unused, the compiler drops them).
fn wrapped_angle(tape: &Tape, i: usize, part: &std::ops::Range<usize>) -> Option<Reg> {
    let base = tape.first_op_register() as usize;
    let Op::Fn2(Fn2::Atan2, y, x) = tape.ops()[i] else { return None };
    let def = |r: Reg| (r as usize).checked_sub(base).filter(|j| part.contains(j)).map(|j| tape.ops()[j]);
    match (def(y)?, def(x)?) {
        (Op::Fn1(Fn1::Sin, a), Op::Fn1(Fn1::Cos, b)) if a == b => Some(a),
        _ => None,
    }
}

/// The sines and cosines of `part` read only by its [`wrapped_angle`]s (not outputs, not
/// `saved` for later parts): not emitted.
fn sines_only_wrapped(tape: &Tape, part: &std::ops::Range<usize>, saved: impl Fn(usize) -> bool) -> Vec<usize> {
    let wrapped: Vec<usize> = part.clone().filter(|&i| wrapped_angle(tape, i, part).is_some()).collect();
    if wrapped.is_empty() {
        return Vec::new();
    }
    let base = tape.first_op_register() as usize;
    let mut other_reads = vec![false; tape.ops().len()];
    for (i, op) in tape.ops().iter().enumerate() {
        if wrapped.binary_search(&i).is_err() {
            op.for_each_operand(|r| {
                if let Some(j) = (r as usize).checked_sub(base) {
                    other_reads[j] = true;
                }
            });
        }
    }
    for &r in tape.outputs() {
        if let Some(j) = (r as usize).checked_sub(base) {
            other_reads[j] = true;
        }
    }
    let mut out: Vec<usize> = wrapped
        .iter()
        .flat_map(|&i| match tape.ops()[i] {
            Op::Fn2(_, y, x) => vec![y as usize - base, x as usize - base],
            _ => Vec::new(),
        })
        .filter(|&j| !other_reads[j] && !saved(j))
        .collect();
    out.sort_unstable();
    out.dedup();
    out
}

#[allow(clippy::too_many_arguments)]
fn body(
    s: &mut String,
    ops: &Operands,
    plan: &SplitPlan,
    part: usize,
    consts: &[bool],
    tape: &Tape,
    k: &Kernel,
    outputs: &[(usize, usize)],
) {
    for i in plan.loads(tape, part) {
        if let Some(slot) = plan.slot[i] {
            let _ = writeln!(s, "    let t{i} = w[{slot}];");
        }
    }
    const_lets(s, consts, tape);
    let base = ops.base;
    let range = plan.range(part);
    let unused = sines_only_wrapped(tape, &range, |i| plan.slot[i].is_some());
    // Outputs defined in this part.
    let mut offsets = Vec::with_capacity(k.outputs.len());
    let mut at = 0;
    for a in &k.outputs {
        offsets.push(at);
        at += a.len;
    }
    let output_regs: Vec<(usize, usize, Reg)> =
        outputs.iter().map(|&(g, j)| (g, j, tape.outputs()[offsets[g] + j])).collect();
    // How often each instruction of the part is written as an operand in it (`a * a` for a
    // square: twice). One read and no save for later parts: written into that read instead of
    // a `let` of its own, so the compiler's front end has fewer statements to check (LLVM sees
    // the same SSA).
    let local = |r: Reg| (r as usize).checked_sub(base).filter(|i| range.contains(i));
    let mut reads = vec![0u32; range.len()];
    let mut count = |r: Reg| {
        if let Some(i) = local(r) {
            reads[i - range.start] += 1;
        }
    };
    for i in range.clone() {
        if unused.contains(&i) {
            continue;
        }
        match wrapped_angle(tape, i, &range) {
            Some(a) => count(a),
            None => {
                let op = &tape.ops()[i];
                op.for_each_operand(&mut count);
                if let Op::Square(a) = op {
                    count(*a);
                }
            }
        }
    }
    for &(_, _, r) in &output_regs {
        count(r);
    }
    let pending: std::cell::RefCell<Vec<Option<(String, u8)>>> = std::cell::RefCell::new(vec![None; range.len()]);
    // What the expression being written took from `pending`, and how deep it nests.
    let taken: std::cell::RefCell<Vec<(usize, String)>> = std::cell::RefCell::new(Vec::new());
    let depth = std::cell::Cell::new(0u8);
    let operand = |r: Reg, operator: bool| -> String {
        if let Some(i) = local(r) {
            if let Some((text, d)) = pending.borrow_mut()[i - range.start].take() {
                depth.set(depth.get().max(d));
                let out = if operator { format!("({text})") } else { text.clone() };
                taken.borrow_mut().push((i, text));
                return out;
            }
        }
        ops.name(r)
    };
    // Writes `head{e};` for the expression `render()`; a line that would be too wide for
    // rustfmt gets the operands it took as `let`s of their own first.
    let line = |s: &mut String, head: &str, render: &dyn Fn() -> String| -> String {
        taken.borrow_mut().clear();
        depth.set(0);
        let e = render();
        if head.chars().count() + e.chars().count() < LINE_WIDTH {
            return e;
        }
        for (j, text) in taken.borrow_mut().drain(..) {
            let _ = writeln!(s, "    let t{j} = {text};");
        }
        depth.set(0);
        render()
    };
    for i in range.clone() {
        if unused.contains(&i) {
            continue;
        }
        let head = format!("    let t{i} = ");
        let e = line(s, &head, &|| match wrapped_angle(tape, i, &range) {
            Some(a) => format!("rt::wrap_angle({})", operand(a, false)),
            None => expr_of(&tape.ops()[i], &operand),
        });
        let saved = plan.slot[i].is_some();
        if reads[i - range.start] == 1 && !saved && depth.get() < MAX_NESTING {
            pending.borrow_mut()[i - range.start] = Some((e, depth.get() + 1));
            continue;
        }
        let _ = writeln!(s, "{head}{e};");
        if let Some(slot) = plan.slot[i] {
            let _ = writeln!(s, "    w[{slot}] = t{i};");
        }
    }
    let _ = ops.kernel;
    for &(g, j, r) in &output_regs {
        let head = format!("    {}[{j}] = ", k.outputs[g].name);
        let e = line(s, &head, &|| operand(r, false));
        let _ = writeln!(s, "{head}{e};");
    }
}

/// Widest line (with its `;`) the bodies are written in: rustfmt's 100, less the indent of a
/// split kernel's parts.
const LINE_WIDTH: usize = 95;

/// How deep single-read instructions are nested into the expression that reads them.
const MAX_NESTING: u8 = 8;

fn tail(s: &mut String, ops: &Operands, outs: &[(usize, usize, Reg)], consts: &[bool], tape: &Tape, k: &Kernel) {
    if !consts.is_empty() {
        const_lets(s, consts, tape);
    }
    for &(g, j, r) in outs {
        let _ = writeln!(s, "    {}[{j}] = {};", k.outputs[g].name, ops.name(r));
    }
}

// ---------------------------------------------------------------- trait impl

fn kernels_impl(s: &mut String, model: &ModelKernels, rt: &str, assembled: bool, lanes: bool) {
    let dof = if model.dof.is_some() { "Some(DOF)" } else { "None" };
    let mut fast = String::new();
    if assembled {
        fast.push_str(
            "
    fn xdot(
        &self,
        x: &[f64],
        u: &[f64],
        p: &[f64],
        xdot: &mut [f64],
        ws: &mut Vec<f64>,
    ) -> Option<Result<(), ModelError>> {
        Some(xdot_checked(x, u, p, xdot, ws))
    }
",
        );
    }
    if lanes {
        fast.push_str(
            "
    fn has_lanes(&self) -> bool {
        true
    }

    fn xdot_lanes(
        &self,
        x: &[Lanes],
        u: &[Lanes],
        p: &[Lanes],
        xdot: &mut [Lanes],
        ws: &mut Vec<Lanes>,
    ) -> Option<Result<(), ModelError>> {
        ws.resize(WORKSPACE_LEN, Lanes::ZERO);
        Some(lanes::accelerated(XdotLanes { x, u, p, xdot, ws }))
    }
",
        );
        s.push_str(
            "/// [`xdot_checked`] on lanes as work for `lanes::accelerated`, which compiles it with the
/// CPU's vector features (everything it calls is `#[inline(always)]`).
struct XdotLanes<'a> {
    x: &'a [Lanes],
    u: &'a [Lanes],
    p: &'a [Lanes],
    xdot: &'a mut [Lanes],
    ws: &'a mut [Lanes],
}

impl lanes::Job for XdotLanes<'_> {
    type Output = Result<(), ModelError>;

    #[inline(always)]
    fn run(self) -> Result<(), ModelError> {
        xdot_checked(self.x, self.u, self.p, self.xdot, self.ws)
    }
}

",
        );
    }
    let _ = write!(
        s,
        "/// Names, sizes and defaults of the model.
pub fn info() -> ModelInfo {{
    ModelInfo {{
        name: NAME.to_string(),
        states: rt::strings(STATES),
        inputs: rt::strings(INPUTS),
        params: rt::strings(PARAMS),
        param_defaults: PARAM_DEFAULTS.to_vec(),
        input_bounds: INPUT_BOUNDS.to_vec(),
        dof: {dof},
        regressor_columns: rt::strings(REGRESSOR_COLUMNS),
        kernels: KERNELS.to_vec(),
    }}
}}

/// The model, ready for every controller of `ocp_backends`.
pub fn model() -> CompiledModel<Kernels> {{
    CompiledModel::new(Kernels)
}}

/// The compiled kernels of the model, as `ocp_backends::Kernels`.
#[derive(Clone, Copy, Debug, Default)]
pub struct Kernels;

impl {rt}::Kernels for Kernels {{
    type Workspace = Vec<f64>;

    fn info(&self) -> ModelInfo {{
        info()
    }}

    fn workspace(&self) -> Vec<f64> {{
        vec![0.0; WORKSPACE_LEN]
    }}
{fast}
    fn run(
        &self,
        kind: KernelKind,
        inputs: &[&[f64]],
        outputs: &mut [&mut [f64]],
        ws: &mut Vec<f64>,
    ) -> Result<(), ModelError> {{
        self::run::<f64>(kind, inputs, outputs, ws)
    }}
}}

/// Runs kernel `kind` on slices (checked against the kernel's argument sizes) in any [`Real`];
/// `w` must hold `WORKSPACE_LEN` scalars.
pub fn run<R: Real>(
    kind: KernelKind,
    inputs: &[&[R]],
    outputs: &mut [&mut [R]],
    w: &mut [R],
) -> Result<(), ModelError> {{
    let w = rt::array_mut::<R, WORKSPACE_LEN>(\"workspace\", w)?;
    match kind {{
"
    );
    for k in &model.kernels {
        let name = k.kind.name();
        let ins: Vec<String> = (0..k.inputs.len()).map(|i| format!("i{i}")).collect();
        let outs: Vec<String> = (0..k.outputs.len()).map(|i| format!("o{i}")).collect();
        let _ = writeln!(s, "        KernelKind::{:?} => {{", k.kind);
        for (names, what, n) in [(&ins, "inputs", ins.len()), (&outs, "outputs", outs.len())] {
            let _ = writeln!(s, "            let [{}] = {what} else {{", names.join(", "));
            let _ = writeln!(s, "                return Err(rt::arity({what}.len(), {n}));");
            let _ = writeln!(s, "            }};");
        }
        let mut args: Vec<String> = k
            .inputs
            .iter()
            .zip(&ins)
            .map(|(a, i)| format!("rt::array({:?}, {i})?", a.name))
            .chain(k.outputs.iter().zip(&outs).map(|(a, o)| format!("rt::array_mut({:?}, {o})?", a.name)))
            .collect();
        args.push("w".into());
        call(s, "            ", &format!("self::{name}::<R>"), &args);
        let _ = writeln!(s, "            Ok(())");
        let _ = writeln!(s, "        }}");
    }
    let _ = write!(
        s,
        "        _ => Err(ModelError::Unsupported {{
            model: NAME.to_string(),
            what: kind.name(),
        }}),
    }}
}}
"
    );
}
