//! Rust emission: one module's worth of items per model, plain straight-line code over fixed-size
//! arrays, generic over [`Real`](https://docs.rs) scalars (`f64` and `f32`), with no heap
//! allocation and no panic path in the kernels.
//!
//! Layout of the emitted items (see [`emit_model`]):
//! * constants `NAME`, `NX`, `NU`, `NP`, `DOF` (mechanical), `STATES`, `INPUTS`, `PARAMS`,
//!   `PARAM_DEFAULTS`, `INPUT_BOUNDS`, `REGRESSOR_COLUMNS`, `KERNELS`, `WORKSPACE_LEN`;
//! * one `pub fn <kernel><R: Real>(inputs: &[R; n]…, outputs: &mut [R; m]…, w: &mut [R; WORKSPACE_LEN])`
//!   per kernel of `ocp_dsl::kernels` (argument groups in the kernel's order, matrices row-major);
//! * `struct Kernels` implementing `ocp_runtime::Kernels`, `fn info()` and `fn model()` (the
//!   model as an `ocp_runtime::CompiledModel`, ready for every controller).
//!
//! Large kernels are split into private `#[inline(never)]` parts of at most
//! [`RustOptions::chunk_ops`] (1000) instructions each; values that cross parts live in the caller's
//! scratch array `w` (slots reused once dead), so compile time grows linearly with the model.
//! An instruction read once in its part and not saved for later parts is written into the
//! expression that reads it (nested at most eight deep, lines at most rustfmt's width)
//! rather than as a `let` of its own: a quarter of the orange arm's front-end (type-check) time,
//! for the same SSA in LLVM. The text is laid out as rustfmt lays it out (checked by a test), so
//! generated files pass `rustfmt --check`.

mod body;
mod items;
mod kernel;
mod layout;

pub(crate) use kernel::{function, Parts};
pub(crate) use layout::{array_lines, f64_expr, indented};

use crate::split::SplitPlan;
use items::{assembled_xdot, constants, kernels_impl, PART_CRATES_ITEM};
use kernel::{kernel_fn, PARTS_PER_MODULE};
use ocp_dsl::kernels::{KernelKind, ModelKernels};
use std::fmt::Write;

/// Options of the Rust emitter.
#[derive(Clone, Debug)]
pub struct RustOptions {
    /// Kernels above this many instructions are split into parts of at most this size. Every
    /// `let` opens a lexical scope nested in the previous one, and with debug info LLVM walks
    /// that nesting recursively: parts of a few thousand instructions overflow rustc's stack
    /// (compile generated code without debug info, as the generated crates' profiles do).
    pub chunk_ops: usize,
    /// Path of the runtime crate (`ocp_runtime`: `Real`, lanes, the model traits) in the
    /// generated code; a model's module uses nothing else.
    pub runtime: String,
    /// Path of the controllers crate (`ocp_backends`) in the generated code: only the modules of
    /// a model's problems (their compiled costs and QP assemblies) use it.
    pub controllers: String,
    /// A line naming where the code came from (printed in the header comment).
    pub origin: String,
    /// Mechanical models whose `dynamics_terms` has at most this many instructions also get
    /// `Kernels::xdot_lanes`: ẋ of `ocp_runtime::lanes::LANES` states at once on SIMD lanes (the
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
            runtime: "::ocp_runtime".into(),
            controllers: "::ocp_backends".into(),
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
    let _ = writeln!(s, "// Model `{}`: {}.", model.info.name, summary(model));
    s.push('\n');
    let _ = writeln!(s, "#[allow(unused_imports)]");
    let _ = writeln!(s, "use {rt}::lanes::{{self, Lanes}};");
    let _ = writeln!(s, "#[allow(unused_imports)]");
    let _ = writeln!(s, "use {rt}::prelude::*;");
    let _ = writeln!(s, "#[allow(unused_imports)]");
    let _ = writeln!(s, "use {rt}::rt::{{self, Real}};");
    let _ = writeln!(s, "#[allow(unused_imports)]");
    let _ = writeln!(s, "use {rt}::{{CompiledModel, KernelKind, ModelError, ModelInfo}};");
    s.push('\n');
    constants(&mut s, model, workspace_len, &crate_names);
    let terms = model.kernel(KernelKind::DynamicsTerms).filter(|_| model.info.dof.is_some());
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
                model.info.name
            );
            let _ = writeln!(t, "//! in parallel with the other part crates and called by the model's crate.");
            let _ = writeln!(t, "#![allow(clippy::all)]");
            let _ = writeln!(t, "#![forbid(unsafe_code)]");
            let _ = writeln!(t, "#![no_std]");
            t.push('\n');
            let _ = writeln!(t, "#[allow(unused_imports)]");
            let _ = writeln!(t, "use {rt}::rt::{{self, Real}};");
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
