//! Writes everything the emitters and printers make for the `.ocp` models of the repository into
//! one folder, so that two versions of the code generators can be compared with `diff -r`
//! (a refactor of an emitter must leave every byte as it was).
//!
//! ```text
//! cargo run --profile test -p ocp-codegen --example emit_all -- OUT_DIR [MODEL ...]
//! ```
//!
//! `MODEL` are file stems of `models/*.ocp` (`pendulum`, `panda`, …; all of them by default).
//! Per model of each file, with its default parameters: the Rust of [`ocp_codegen::rust`] (whole
//! files, and split into small parts with part crates), the problems' QP assembly and cost
//! modules, C (plain and split), WGSL (plain, split, interpreted, a test shader), the rollout
//! shaders of its problems (looped, multi-pass, interpreted), every symbolic export of
//! [`ocp_codegen::export`], and the expression printers of `ocp_cas::print` in every language on
//! the model's expressions and on a fixed corpus of generated expressions. Errors are written
//! as text where the output would be. The cache-key line of generated files (a hash of the
//! emitters' sources) is not written. All models: about 470 MB in under a minute (most of it the
//! orange arm's printed expressions).

use ocp_cas::print::{self, Lang};
use ocp_cas::{CmpOp, Context, ExprId, Fn1, Fn2};
use ocp_codegen::c::{emit_c, emit_c_with, COptions};
use ocp_codegen::cost::emit_cost_modules;
use ocp_codegen::export::{export_with, ExportOptions, Format, What};
use ocp_codegen::qp_assembly::{emit_problem_modules, QpOptions};
use ocp_codegen::rollout::{emit_rollout_shader, RolloutOptions};
use ocp_codegen::rust::{emit_model_with_parts, PartCrates, RustOptions};
use ocp_codegen::wgsl::{emit_wgsl, emit_wgsl_test_shader, WgslOptions};
use ocp_dsl::ir::Dynamics;
use ocp_dsl::kernels::{model_kernels, KernelKind, KernelOptions};
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

const LANGS: [Lang; 5] = [Lang::Rust, Lang::C, Lang::Wgsl, Lang::Latex, Lang::Sympy];

fn write(dir: &Path, name: &str, text: &str) {
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(dir.join(name), text).unwrap();
}

/// The number of nodes of `e` printed as a tree, saturating at `u64::MAX`.
fn tree_size(ctx: &Context, e: ExprId) -> u64 {
    let mut memo: HashMap<ExprId, u64> = HashMap::new();
    let mut stack = vec![(e, false)];
    while let Some((id, done)) = stack.pop() {
        if memo.contains_key(&id) {
            continue;
        }
        if done {
            let mut n = 1u64;
            ctx.node(id).for_each_child(|c| n = n.saturating_add(memo[&c]));
            memo.insert(id, n);
        } else {
            stack.push((id, true));
            ctx.node(id).for_each_child(|c| {
                if !memo.contains_key(&c) {
                    stack.push((c, false));
                }
            });
        }
    }
    memo[&e]
}

/// `exprs` in every language, with default names and with a naming hook.
fn print_all(ctx: &Context, exprs: &[(String, ExprId)]) -> String {
    let mut s = String::new();
    for lang in LANGS {
        let _ = writeln!(s, "==== {lang:?}");
        for (label, e) in exprs {
            if tree_size(ctx, *e) > 300_000 {
                let _ = writeln!(s, "{label}: (too large to print as a tree)");
                continue;
            }
            let _ = writeln!(s, "{label}: {}", print::print(ctx, *e, lang));
            let hook = |sym: ocp_cas::SymId| format!("v[{}]", sym.index());
            let _ = writeln!(s, "{label} (hook): {}", print::print_with(ctx, *e, lang, &hook));
        }
    }
    s
}

/// A deterministic corpus of expressions over every node kind.
fn corpus(ctx: &mut Context) -> Vec<(String, ExprId)> {
    let names = ["x", "y", "q[1]", "theta", "fn", "sin", "gamma", "_X", "1a", "vel_ref_2", "Omega_z", "select"];
    let syms: Vec<ExprId> = names.iter().map(|n| ctx.symbol(n)).collect();
    let mut state: u64 = 0x2545_f491_4f6c_dd1d;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    let fn1 = [Fn1::Sin, Fn1::Cos, Fn1::Tan, Fn1::Exp, Fn1::Log, Fn1::Abs, Fn1::Sign];
    let fn2 = [Fn2::Atan2, Fn2::Min, Fn2::Max];
    let cmp = [CmpOp::Lt, CmpOp::Le, CmpOp::Gt, CmpOp::Ge, CmpOp::Eq, CmpOp::Ne];
    let floats = [0.1, -2.5, 1e-300, 1e300, f64::INFINITY, f64::NEG_INFINITY, f64::NAN, 3.0, -0.0, 1e-7, 123456.789];
    let mut pool: Vec<ExprId> = syms.clone();
    let mut out = Vec::new();
    for i in 0..4000 {
        let pick = |pool: &Vec<ExprId>, r: u64| pool[(r as usize) % pool.len()];
        let r = next();
        let a = pick(&pool, next());
        let b = pick(&pool, next());
        let e = match r % 17 {
            0 => ctx.add2(a, b),
            1 => ctx.mul2(a, b),
            2 => {
                let n = (next() % 13) as i64 - 6;
                ctx.powi(a, n)
            }
            3 => {
                let q = ctx.rational((next() % 7) as i64 - 3, (next() % 4) as i64 + 1);
                ctx.pow(a, q)
            }
            4 => ctx.pow(a, b),
            5 => ctx.fn1(fn1[(next() % 7) as usize], a),
            6 => ctx.fn2(fn2[(next() % 3) as usize], a, b),
            7 => ctx.stumpff((next() % 6) as u32, a),
            8 => ctx.cmp(cmp[(next() % 6) as usize], a, b),
            9 => {
                let c = pick(&pool, next());
                ctx.select(c, a, b)
            }
            10 => {
                let k = ctx.int((next() % 11) as i64 - 5);
                ctx.mul2(k, a)
            }
            11 => {
                let k = ctx.rational((next() % 9) as i64 - 4, (next() % 5) as i64 + 1);
                ctx.add2(k, a)
            }
            12 => {
                let k = ctx.float(floats[(next() % floats.len() as u64) as usize]);
                ctx.mul2(k, a)
            }
            13 => {
                let k = ctx.float(floats[(next() % floats.len() as u64) as usize]);
                ctx.add2(k, a)
            }
            14 => {
                let f = ctx.float(floats[(next() % floats.len() as u64) as usize]);
                ctx.pow(a, f)
            }
            15 => {
                let c = ctx.cmp(cmp[(next() % 6) as usize], a, b);
                let one = ctx.int(1);
                let zero = ctx.int(0);
                ctx.select(c, one, zero)
            }
            _ => ctx.div(a, b),
        };
        if tree_size(ctx, e) <= 400 {
            pool.push(e);
            out.push((format!("e{i}"), e));
        }
        if pool.len() > 300 {
            pool.drain(names.len()..names.len() + 50);
        }
    }
    out
}

fn emit_file(out: &Path, models_dir: &Path, stem: &str) {
    let path = models_dir.join(format!("{stem}.ocp"));
    let text = std::fs::read_to_string(&path).unwrap();
    let file_name = format!("{stem}.ocp");
    let checked = ocp_dsl::check_source(&text);
    let Some(mut prog) = checked.program else {
        write(&out.join(stem), "error.txt", &format!("{:?}", checked.diagnostics));
        return;
    };
    for index in 0..prog.models.len() {
        let model = prog.models[index].clone();
        let dir = out.join(stem).join(&model.name);
        let t0 = Instant::now();
        let mk = match model_kernels(&mut prog.ctx, &model, &KernelOptions::default()) {
            Ok(mk) => mk,
            Err(e) => {
                write(&dir, "kernels_error.txt", &e.to_string());
                continue;
            }
        };
        eprintln!("{stem}/{}: kernels in {:.1} s", model.name, t0.elapsed().as_secs_f64());
        let t1 = Instant::now();

        // Rust: whole, and small parts in part crates.
        let rust = RustOptions { origin: format!("`{file_name}`"), ..Default::default() };
        let emitted = emit_model_with_parts(&mk, &rust);
        let qp = emit_problem_modules(&prog, index, &mk, &QpOptions::default(), &rust.controllers);
        let costs = emit_cost_modules(&prog, index, &rust);
        write(&dir, "model.rs", &format!("{}{qp}{costs}", emitted.model));
        let split = RustOptions {
            chunk_ops: 150,
            part_crates: Some(PartCrates { prefix: format!("{}_parts", model.name), max_ops: 2000 }),
            ..rust.clone()
        };
        let emitted = emit_model_with_parts(&mk, &split);
        write(&dir, "model_split.rs", &emitted.model);
        for c in &emitted.part_crates {
            write(&dir.join("part_crates"), &format!("{}.rs", c.name), &c.source);
        }
        let costs = emit_cost_modules(&prog, index, &split);
        write(&dir, "costs_split.rs", &costs);

        // C.
        let c = emit_c(&mk, &file_name);
        write(&dir, &c.header_name, &c.header);
        write(&dir, "model.c", &c.source);
        let c = emit_c_with(&mk, &file_name, &COptions { chunk_ops: 150 });
        write(&dir, "split.c", &c.single_file());

        // WGSL.
        let wgsl_variants = [
            ("wgsl.wgsl", WgslOptions::default()),
            (
                "wgsl_all.wgsl",
                WgslOptions { kinds: Some(mk.kernels.iter().map(|k| k.kind).collect()), ..Default::default() },
            ),
            ("wgsl_split.wgsl", WgslOptions { max_ops_per_function: 150, prefix: "m_".into(), ..Default::default() }),
            ("wgsl_interp.wgsl", WgslOptions { interpret_above_ops: 0, allow_overflow: true, ..Default::default() }),
        ];
        for (name, o) in wgsl_variants {
            match emit_wgsl(&mk, &o) {
                Ok(m) => {
                    let mut t = m.source.clone();
                    let _ = writeln!(
                        t,
                        "// functions: {:?}\n// registers: {}\n// program: {:?}",
                        m.functions, m.registers, m.program
                    );
                    write(&dir, name, &t);
                }
                Err(e) => write(&dir, name, &format!("error: {e}")),
            }
        }
        if mk.kernel(KernelKind::Xdot).is_some() || mk.kernel(KernelKind::DynamicsTerms).is_some() {
            match emit_wgsl_test_shader(&mk, KernelKind::Xdot, &WgslOptions::default()) {
                Ok((s, ni, no)) => write(&dir, "test_shader.wgsl", &format!("{s}// {ni} {no}\n")),
                Err(e) => write(&dir, "test_shader.wgsl", &format!("error: {e}")),
            }
        }

        // Rollout shaders of the model's problems.
        for p in 0..prog.problems.len() {
            if prog.problems[p].model != index {
                continue;
            }
            let pname = prog.problems[p].name.clone();
            let cost = match ocp_dsl::cost::cost_kernels(&mut prog, p) {
                Ok(c) => c,
                Err(e) => {
                    write(&dir, &format!("rollout_{pname}.txt"), &format!("cost error: {e}"));
                    continue;
                }
            };
            let variants = [
                ("looped", RolloutOptions::default()),
                ("passes", RolloutOptions { passes_above_ops: 0, ..Default::default() }),
                ("interp", RolloutOptions { interpret_above_ops: 0, ..Default::default() }),
            ];
            for (v, o) in variants {
                let text = match emit_rollout_shader(&mk, &cost, &o) {
                    Ok(r) => format!(
                        "{}// {} {} {} {} {} {} {} {} {} {} {:?}\n",
                        r.source,
                        r.nx,
                        r.nu,
                        r.np,
                        r.nr,
                        r.dof,
                        r.model_entry,
                        r.model_passes,
                        r.affine_entry,
                        r.workgroup_size,
                        r.registers,
                        r.program
                    ),
                    Err(e) => format!("error: {e}"),
                };
                write(&dir, &format!("rollout_{pname}_{v}.wgsl"), &text);
            }
        }
        eprintln!("{stem}/{}: emitters in {:.1} s", model.name, t1.elapsed().as_secs_f64());
        let t2 = Instant::now();

        // Symbolic exports.
        let formats = [Format::Sympy, Format::Latex, Format::Json, Format::C, Format::Rust];
        for what in What::ALL {
            for format in formats {
                let o = ExportOptions { source_name: Some(file_name.clone()), ..Default::default() };
                let text = match export_with(&mut prog, &model, what, format, &o) {
                    Ok(t) => t,
                    Err(e) => format!("error: {e}"),
                };
                write(&dir.join("export"), &format!("{}.{}", what.name(), format.name()), &text);
            }
        }
        eprintln!("{stem}/{}: exports in {:.1} s", model.name, t2.elapsed().as_secs_f64());

        // The expression printers on the model's own expressions.
        let mut exprs: Vec<(String, ExprId)> = Vec::new();
        if let Dynamics::FreeForm { rhs } = &model.dynamics {
            exprs.extend(rhs.iter().enumerate().map(|(i, &e)| (format!("rhs{i}"), e)));
        } else if let Ok(d) = ocp_dsl::mechanics::model_dynamics(
            &mut prog.ctx,
            &model,
            ocp_dsl::mechanics::continuum::DiscIntegration::default(),
        ) {
            for (i, row) in d.mass_matrix.iter().enumerate() {
                exprs.extend(row.iter().enumerate().map(|(j, &e)| (format!("M{i}_{j}"), e)));
            }
            exprs.extend(d.gravity.iter().enumerate().map(|(i, &e)| (format!("g{i}"), e)));
        }
        for pb in prog.problems.iter().filter(|pb| pb.model == index) {
            exprs.push((format!("{}_stage", pb.name), pb.stage_cost));
            exprs.push((format!("{}_terminal", pb.name), pb.terminal_cost));
        }
        write(&dir, "printers.txt", &print_all(&prog.ctx, &exprs));
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(out) = args.first().map(PathBuf::from) else {
        eprintln!("usage: emit_all OUT_DIR [MODEL ...]");
        std::process::exit(2);
    };
    let models_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models");
    let mut stems: Vec<String> = args[1..].to_vec();
    if stems.is_empty() {
        let mut all: Vec<String> = std::fs::read_dir(&models_dir)
            .unwrap()
            .flatten()
            .filter_map(|e| e.file_name().to_str()?.strip_suffix(".ocp").map(str::to_string))
            .collect();
        all.sort();
        stems = all;
    }
    let mut ctx = Context::new();
    let corpus = corpus(&mut ctx);
    write(&out, "corpus_printers.txt", &print_all(&ctx, &corpus));
    let mut round_trip = String::new();
    for (label, e) in &corpus {
        let text = print::sympy(&ctx, *e);
        let mut c2 = Context::new();
        let back = match ocp_cas::parse::parse_sympy(&mut c2, &text) {
            Ok(b) => print::sympy(&c2, b),
            Err(err) => format!("error: {err}"),
        };
        let _ = writeln!(round_trip, "{label}: {back}");
    }
    write(&out, "corpus_round_trip.txt", &round_trip);
    for stem in &stems {
        let t = Instant::now();
        emit_file(&out, &models_dir, stem);
        eprintln!("{stem}: {:.1} s", t.elapsed().as_secs_f64());
    }
}
