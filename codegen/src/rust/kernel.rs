//! One kernel as a generic function, split into `#[inline(never)]` parts in modules (in the
//! model's file or in part crates) above the chunk size.

use super::body::{body, const_lets, Operands};
use super::layout::{call, indented, signature, LET_ELSE_WIDTH};
use crate::split::SplitPlan;
use ocp_cas::tape::Reg;
use ocp_cas::Tape;
use ocp_dsl::kernels::{Kernel, KernelKind};
use std::fmt::Write;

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
pub(super) const PARTS_PER_MODULE: usize = 8;

/// The function of kernel `k` (named after its kind), inlined into the lane code when `lanes`
/// asks for it.
pub(super) fn kernel_fn(s: &mut String, k: &Kernel, plan: &SplitPlan, lanes: bool, parts: &mut Parts) {
    let inline = lanes && k.kind == KernelKind::DynamicsTerms;
    function(s, k.kind.name(), describe(k.kind), k, plan, inline, parts);
}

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

fn tail(s: &mut String, ops: &Operands, outs: &[(usize, usize, Reg)], consts: &[bool], tape: &Tape, k: &Kernel) {
    if !consts.is_empty() {
        const_lets(s, consts, tape);
    }
    for &(g, j, r) in outs {
        let _ = writeln!(s, "    {}[{j}] = {};", k.outputs[g].name, ops.name(r));
    }
}
