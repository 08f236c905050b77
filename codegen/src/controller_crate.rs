//! `ocp build`: a standalone Rust crate for one model (and, when the file has one, its problem),
//! written to a folder and built offline against the workspace's crates by path: `ocp-runtime`
//! alone for a model without a problem (a light crate that also builds `no_std`), and
//! `ocp-backends` besides when a problem's compiled cost and QP assembly come with it.
//!
//! Layout: `Cargo.toml` (its own `[workspace]`, release profile tuned for large generated code),
//! `rustfmt.toml` (rustfmt's defaults),
//! `src/model.rs` (the generated kernels, see [`crate::rust`]), `src/lib.rs` (the model as an
//! `ocp_runtime::CompiledModel`, the problem's horizon, step, bounds, parameterization and solver
//! as constants, and a fixed-step RK4 plant step), `examples/simulate.rs` and `tests/model.rs`
//! (the model's Jacobians against central differences of its ẋ, and RK4's fourth order).
//! A model whose split kernels are large puts their parts in part crates under `parts/`
//! (see [`crate::rust::PartCrates`]), path dependencies that cargo compiles in parallel.
//! An unchanged model keeps its `src/model.rs` and part crates (cache key), so rebuilding the
//! crate is free.

use crate::generate::{generate_cached, GenerateError, Request};
use ocp_dsl::ir::{InputParameterization, Problem, SettingValue};
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// What to write.
#[derive(Clone, Debug)]
pub struct CrateSpec {
    /// The `.ocp` file.
    pub file: PathBuf,
    /// The model (default: the problem's model, or the file's only model).
    pub model: Option<String>,
    /// The problem (default: the first problem of the model, if any).
    pub problem: Option<String>,
    /// `const` overrides.
    pub consts: Vec<(String, f64)>,
    /// Output folder.
    pub out: PathBuf,
    /// The folder of the `ocp-backends` crate the generated crate depends on when it has a problem.
    pub backends: PathBuf,
    /// The folder of the `ocp-runtime` crate every generated crate depends on.
    pub runtime: PathBuf,
    /// Kernels to build.
    pub kernels: ocp_dsl::kernels::KernelOptions,
    /// Part crates of at most this many instructions once the split kernels are larger (0: none;
    /// default [`PART_CRATE_OPS`]).
    pub part_crate_ops: usize,
    /// Kernels above this many instructions are split into parts of at most this size
    /// ([`crate::RustOptions::chunk_ops`]).
    pub chunk_ops: usize,
    /// Budget of the symbolic derivations above the elaborated program (`None`:
    /// [`ocp_dsl::DEFAULT_NODE_LIMIT`]).
    pub symbolic_nodes: Option<usize>,
}

/// Default size of a part crate, in instructions: the orange arm's kernels (37.8k instructions)
/// go into three, which build in about 0.6 of the time of one crate on two cores.
pub const PART_CRATE_OPS: usize = 16_000;

/// What was written.
#[derive(Clone, Debug)]
pub struct CrateReport {
    /// Package name.
    pub package: String,
    /// Model name.
    pub model: String,
    /// Problem name, if one was wired in.
    pub problem: Option<String>,
    /// Files written (unchanged files are not rewritten and not listed).
    pub written: Vec<PathBuf>,
    /// Whether `src/model.rs` was regenerated (false: the cached file was still valid).
    pub regenerated: bool,
}

/// `xdot_lanes` (rollouts four at a time on SIMD lanes) in crates written by `ocp build` only for
/// models whose `dynamics_terms` has at most this many instructions (the workspace's generated
/// models allow 12k): compile time is the crate user's.
pub const STANDALONE_LANES_MAX_OPS: usize = 5_000;

/// Writes the crate described by `spec`.
pub fn write_controller_crate(spec: &CrateSpec) -> Result<CrateReport, GenerateError> {
    let shown = spec.file.display().to_string();
    let source = std::fs::read_to_string(&spec.file).map_err(|e| GenerateError::io(shown.clone(), e))?;
    let checked = ocp_dsl::check_source_with(&source, &spec.consts);
    let Some(program) = checked.program else {
        return Err(GenerateError::Diagnostics { path: shown, source, diagnostics: checked.diagnostics });
    };
    let available: Vec<String> = program.models.iter().map(|m| m.name.clone()).collect();
    let problem: Option<&Problem> = match &spec.problem {
        Some(name) => Some(program.problem(name).ok_or_else(|| GenerateError::NoModel {
            path: shown.clone(),
            wanted: Some(format!("problem {name}")),
            available: program.problems.iter().map(|p| format!("problem {}", p.name)).collect(),
        })?),
        None => None,
    };
    let model_name = match (&spec.model, problem) {
        (Some(m), _) => m.clone(),
        (None, Some(p)) => program.models[p.model].name.clone(),
        (None, None) if available.len() == 1 => available[0].clone(),
        (None, None) => {
            return Err(GenerateError::NoModel { path: shown, wanted: None, available });
        }
    };
    let Some(model_index) = program.models.iter().position(|m| m.name == model_name) else {
        return Err(GenerateError::NoModel { path: shown, wanted: Some(model_name), available });
    };
    let problem = problem.or_else(|| program.problems.iter().find(|p| p.model == model_index));
    if let Some(p) = problem {
        if p.model != model_index {
            return Err(GenerateError::NoModel {
                path: shown,
                wanted: Some(format!("problem {} for model {model_name}", p.name)),
                available: vec![format!("problem {} is for model {}", p.name, program.models[p.model].name)],
            });
        }
    }
    let request = Request {
        consts: spec.consts.clone(),
        symbolic_nodes: spec.symbolic_nodes,
        model: Some(model_name.clone()),
        module: Some("model".into()),
        kernels: spec.kernels.clone(),
        model_only: problem.is_none(),
        // A standalone crate is built by its user: the SIMD-lane instance of a large model
        // (the orange arm's 10k-instruction dynamics: 86 s of LLVM in a release build, against
        // 2 s for the rest) is left out above STANDALONE_LANES_MAX_OPS.
        rust: crate::RustOptions {
            chunk_ops: spec.chunk_ops,
            lanes_max_ops: STANDALONE_LANES_MAX_OPS,
            part_crates: (spec.part_crate_ops > 0).then(|| crate::rust::PartCrates {
                prefix: format!("{model_name}_parts"),
                max_ops: spec.part_crate_ops,
            }),
            ..crate::RustOptions::default()
        },
        ..Request::default()
    };
    let src_dir = spec.out.join("src");
    for d in [&spec.out, &src_dir, &spec.out.join("examples"), &spec.out.join("tests")] {
        std::fs::create_dir_all(d).map_err(|e| io(d, e))?;
    }
    let generated = generate_cached(&spec.file, &request, Some(&src_dir))?;
    let Some((mut model_code, mut regenerated)) = generated.into_iter().next() else {
        return Err(GenerateError::NoModel { path: shown, wanted: Some(model_name), available });
    };
    let parts_dir = spec.out.join("parts");
    let key = model_code.code.lines().next().unwrap_or("").to_string();
    let names_of = |m: &crate::GeneratedModel, fresh: bool| -> Vec<String> {
        if fresh {
            m.part_crates.iter().map(|c| c.name.clone()).collect()
        } else {
            crate::rust::part_crates_of(&m.code)
        }
    };
    let part_names = names_of(&model_code, regenerated);
    let parts_intact = part_names.iter().all(|n: &String| {
        std::fs::read_to_string(parts_dir.join(n).join("src").join("lib.rs")).is_ok_and(|t| t.starts_with(&key))
    });
    if !regenerated && !parts_intact {
        // The model file is current but a part crate is missing or stale: derive again.
        let fresh = crate::generate::generate(&shown, &source, &request)?;
        let Some(m) = fresh.into_iter().next() else {
            return Err(GenerateError::NoModel { path: shown, wanted: Some(model_name), available });
        };
        model_code = m;
        regenerated = true;
    }
    let package = format!("{}-controller", model_name.replace('_', "-"));
    let mut written = Vec::new();
    let mut put = |path: PathBuf, text: &str| -> Result<(), GenerateError> {
        if std::fs::read_to_string(&path).ok().as_deref() != Some(text) {
            std::fs::write(&path, text).map_err(|e| io(&path, e))?;
            written.push(path);
        }
        Ok(())
    };
    if regenerated {
        // The cache-key line stays first (that is what `generate_cached` checks), the crate-level
        // allow after it.
        let (key, rest) = model_code.code.split_once('\n').unwrap_or((&model_code.code, ""));
        put(src_dir.join("model.rs"), &format!("{key}\n#![allow(clippy::all)]\n{rest}"))?;
        for c in &model_code.part_crates {
            let dir = parts_dir.join(&c.name);
            let src = dir.join("src");
            std::fs::create_dir_all(&src).map_err(|e| io(&src, e))?;
            put(dir.join("Cargo.toml"), &part_cargo_toml(&c.name, &model_name, &spec.runtime))?;
            put(src.join("lib.rs"), &c.source)?;
        }
    }
    let part_names = names_of(&model_code, regenerated);
    remove_stale_part_crates(&parts_dir, &part_names)?;
    let backends = problem.is_some().then_some(spec.backends.as_path());
    put(spec.out.join("Cargo.toml"), &cargo_toml(&package, &spec.runtime, backends, &part_names))?;
    // rustfmt's defaults, whatever folder the crate sits in (rustfmt otherwise reads the nearest
    // enclosing rustfmt.toml).
    put(
        spec.out.join("rustfmt.toml"),
        "# rustfmt defaults: the generated sources are laid out for them.\nedition = \"2021\"\n",
    )?;
    put(src_dir.join("lib.rs"), &lib_rs(&model_name, &shown, problem, &spec.consts))?;
    put(spec.out.join("examples").join("simulate.rs"), &example_rs(&package))?;
    if problem.is_some() {
        // The problem's settings, cost and scenarios are read from the file itself at run time.
        put(spec.out.join("model.ocp"), &source)?;
        put(spec.out.join("examples").join("closed_loop.rs"), &closed_loop_example_rs(&package))?;
        put(spec.out.join("examples").join("step.rs"), &step_example_rs(&package))?;
    }
    let mechanical = model_code.code.contains("\npub const DOF: usize = ");
    put(spec.out.join("tests").join("model.rs"), &test_rs(&package, mechanical))?;
    Ok(CrateReport { package, model: model_name, problem: problem.map(|p| p.name.clone()), written, regenerated })
}

fn io(path: &Path, e: std::io::Error) -> GenerateError {
    GenerateError::io(path.display().to_string(), e)
}

/// Removes the part crates under `parts` that `ocp build` wrote (their `lib.rs` starts with a
/// cache key) and the model no longer calls; anything else there is left alone.
fn remove_stale_part_crates(parts: &Path, keep: &[String]) -> Result<(), GenerateError> {
    let Ok(entries) = std::fs::read_dir(parts) else { return Ok(()) };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().to_string();
        let generated = std::fs::read_to_string(e.path().join("src").join("lib.rs"))
            .is_ok_and(|t| t.starts_with("// ocp-cache-key: "));
        if generated && !keep.contains(&name) {
            std::fs::remove_dir_all(e.path()).map_err(|err| io(&e.path(), err))?;
        }
    }
    Ok(())
}

/// The `[package]` of a generated crate and its dependency on `ocp-runtime` (the manifest's
/// first tables, shared by the model's crate and its part crates), without `std`: the model's
/// crate turns it on in its default feature `std`.
fn package_and_runtime(name: &str, runtime: &Path) -> String {
    format!(
        r#"[package]
name = "{name}"
version = "0.1.0"
edition = "2021"
publish = false

[dependencies]
ocp-runtime = {{ path = {runtime:?}, default-features = false }}
"#,
        runtime = runtime.display().to_string()
    )
}

fn part_cargo_toml(name: &str, model: &str, runtime: &Path) -> String {
    format!(
        "# @generated by `ocp build`: parts of the kernels of model `{model}` (rewritten with the model).\n{}",
        package_and_runtime(name, runtime)
    )
}

fn cargo_toml(package: &str, runtime: &Path, backends: Option<&Path>, parts: &[String]) -> String {
    let part_deps: String = parts.iter().map(|n| format!("{n} = {{ path = \"parts/{n}\" }}\n")).collect();
    let backends_dep = match backends {
        Some(b) => format!(
            "# The problem's compiled cost and QP assembly implement the controllers' traits.\n\
             ocp-backends = {{ path = {:?}, default-features = false }}\n",
            b.display().to_string()
        ),
        None => String::new(),
    };
    let features = match backends {
        Some(_) => "# The controllers need `std`.\n[features]\ndefault = [\"std\"]\nstd = [\"ocp-runtime/std\"]\n",
        None => {
            "# Without `std` (`--no-default-features`) the crate is `no_std` + `alloc`: the kernels take\n\
             # their elementary functions from `libm`.\n[features]\ndefault = [\"std\"]\nstd = [\"ocp-runtime/std\"]\n"
        }
    };
    let mut part_profiles = String::new();
    if !parts.is_empty() {
        part_profiles.push_str(
            "\n# The part crates build in parallel with each other: one codegen unit each (no local\n\
             # ThinLTO pass; the orange arm's crate builds in about 0.9 of the time, at the same speed).\n",
        );
        for n in parts {
            let _ = write!(part_profiles, "[profile.release.package.{n}]\ncodegen-units = 1\n");
        }
    }
    let head = package_and_runtime(package, runtime);
    format!(
        r#"# @generated by `ocp build`. Edit freely; `ocp build` rewrites only files it generated.
{head}{backends_dep}{part_deps}
{features}
# Standalone: not a member of any enclosing workspace (the part crates under `parts/`, if any,
# are members as path dependencies inside it, and share its profiles).
[workspace]

# Generated kernels are long straight-line functions: no debug info, many codegen units (the
# kernels' parts come in modules of 8, so the units can take them in parallel).
[profile.release]
debug = false
codegen-units = 16
{part_profiles}
[profile.dev]
debug = false

[profile.test]
opt-level = 1
"#
    )
}

/// One line if it fits rustfmt's width, else one item per line.
fn array_const(s: &mut String, doc: &str, head: &str, items: &[String]) {
    let _ = writeln!(s, "    /// {doc}");
    let one = format!("    {head}[{}];", items.join(", "));
    if one.len() <= 100 {
        let _ = writeln!(s, "{one}");
    } else {
        let _ = writeln!(s, "    {head}[");
        for i in items {
            let _ = writeln!(s, "        {i},");
        }
        let _ = writeln!(s, "    ];");
    }
}

fn problem_module(p: &Problem) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "\n/// The problem `{}` of the `.ocp` file, as configured there.", p.name);
    let _ = writeln!(s, "pub mod problem {{");
    let _ = writeln!(s, "    /// Problem name.\n    pub const NAME: &str = {:?};", p.name);
    let _ = writeln!(s, "    /// Horizon T (steps).\n    pub const HORIZON: usize = {};", p.horizon);
    let _ = writeln!(s, "    /// Step length (s).\n    pub const STEP: f64 = {};", crate::rust::f64_expr(p.step));
    let (kind, count) = match p.parameterization {
        InputParameterization::Full => ("full", p.horizon),
        InputParameterization::LinearKnots(n) => ("knots(linear)", n),
        InputParameterization::CubicKnots(n) => ("knots(cubic)", n),
        InputParameterization::Hold(n) => ("hold", n),
    };
    let _ = writeln!(s, "    /// Input parameterization over the horizon.\n    pub const INPUTS: &str = {kind:?};");
    let _ = writeln!(
        s,
        "    /// Free input vectors (knots or blocks; T for `full`).\n    pub const KNOTS: usize = {count};"
    );
    let bounds = |b: &[(f64, f64)]| -> Vec<String> {
        b.iter().map(|&(lo, hi)| format!("({}, {})", crate::rust::f64_expr(lo), crate::rust::f64_expr(hi))).collect()
    };
    array_const(
        &mut s,
        "Input bounds (the model's, tightened by the problem's).",
        "pub const INPUT_BOUNDS: &[(f64, f64)] = &",
        &bounds(&p.input_bounds),
    );
    array_const(
        &mut s,
        "State bounds (±∞ where none).",
        "pub const STATE_BOUNDS: &[(f64, f64)] = &",
        &bounds(&p.state_bounds),
    );
    let _ = writeln!(
        s,
        "    /// Solver: `qp`, `empc`, `nempc`, `mppi` or `ddp`.\n    pub const SOLVER: &str = {:?};",
        p.solver.kind
    );
    let args: Vec<String> = p.solver.args.iter().map(|a| format!("{a:?}")).collect();
    array_const(&mut s, "Positional solver options.", "pub const SOLVER_ARGS: &[&str] = &", &args);
    let settings: Vec<String> = p
        .solver
        .settings
        .iter()
        .map(|(k, v)| {
            let v = match v {
                SettingValue::Number(x) => format!("{x}"),
                other => format!("{other:?}"),
            };
            format!("({k:?}, {v:?})")
        })
        .collect();
    array_const(
        &mut s,
        "Named solver settings as written.",
        "pub const SOLVER_SETTINGS: &[(&str, &str)] = &",
        &settings,
    );
    let _ = writeln!(s, "}}");
    s
}

fn lib_rs(model: &str, file: &str, problem: Option<&Problem>, consts: &[(String, f64)]) -> String {
    let problem_doc = match problem {
        Some(p) => format!(
            "//! The problem `{}` is in [`problem`] (horizon, step, bounds, input parameterization and\n\
             //! solver as written in the file); [`controller`] builds its controller (`{}`) on the\n\
             //! compiled model and the compiled cost, [`simulate`] runs it in closed loop under the\n\
             //! file's scenario.\n",
            p.name, p.solver.kind
        ),
        None => String::new(),
    };
    let mut problem_mod = problem.map(problem_module).unwrap_or_default();
    if let Some(p) = problem {
        problem_mod.push_str(&controller_items(p, consts));
    }
    format!(
        r#"//! Controller crate for model `{model}`, generated by `ocp build` from `{file}`.
//!
//! [`model`] holds the compiled kernels (plain allocation-free Rust, generic over `f64`/`f32`;
//! the parts of large kernels live in the part crates under `parts/`, compiled there for `f64`,
//! which other scalars run value by value);
//! [`compiled`] wraps them as an `ocp_runtime::CompiledModel`, the interface every controller of
//! `ocp-backends` runs on; [`rk4_step`] advances the plant by one fixed step.
{problem_doc}
#![cfg_attr(not(feature = "std"), no_std)]
#![forbid(unsafe_code)]

extern crate alloc;

/// The generated kernels (rewritten by `ocp build` when the model changes; do not edit).
pub mod model;

use ocp_runtime::integrate::{{Integrator, Scheme}};
use ocp_runtime::{{CompiledModel, Model, ModelError}};

/// The model, ready for controllers.
pub fn compiled() -> CompiledModel<model::Kernels> {{
    model::model()
}}

/// One classical Runge–Kutta step of length `dt` from `x` with the input `u` held (the RK4 of
/// `ocp_runtime::integrate`; this convenience allocates its scratch, so keep an `Integrator`
/// in loops).
pub fn rk4_step<M: Model>(
    m: &M,
    x: &[f64],
    u: &[f64],
    p: &[f64],
    dt: f64,
    x_next: &mut [f64],
    ws: &mut M::Workspace,
) -> Result<(), ModelError> {{
    Integrator::new(Scheme::Rk4, x.len()).step(m, x, u, p, dt, x_next, ws)
}}
{problem_mod}"#
    )
}

/// The items of a crate with a problem that control: the file's text, [`controller`] and
/// [`simulate`] through `ocp_backends::setup` (the same construction as `ocp plan` and
/// `ocp simulate`), on the compiled model and the compiled cost.
fn controller_items(p: &Problem, consts: &[(String, f64)]) -> String {
    let consts: Vec<String> = consts.iter().map(|(n, v)| format!("({n:?}, {})", crate::rust::f64_expr(*v))).collect();
    let consts = if consts.is_empty() { "&[]".to_string() } else { format!("&[{}]", consts.join(", ")) };
    let name = &p.name;
    format!(
        r#"
/// The `.ocp` file the crate was generated from: the problem's settings, cost and scenarios are
/// read from it when a controller is built.
pub const SOURCE: &str = include_str!("../model.ocp");

/// The `const` overrides the crate was generated with.
pub const CONSTS: &[(&str, f64)] = {consts};

/// The problem's cost, compiled (what the sampling solvers evaluate).
pub use model::cost_{name}::Cost;

pub use ocp_backends::control::{{ControlStep, Controller, MpcStatus}};
pub use ocp_backends::setup::{{Outcome, Overrides, QpOverrides, RunOptions, SetupError}};

/// The checked program of [`SOURCE`] and the index of the problem `{name}` in it.
pub fn program() -> Result<(ocp_backends::setup::Program, usize), SetupError> {{
    let program = ocp_backends::setup::checked("model.ocp", SOURCE, CONSTS)?;
    let pi = ocp_backends::setup::problem_index(&program, problem::NAME)?;
    Ok((program, pi))
}}

/// The problem's controller ([`problem::SOLVER`], with the file's settings) on the compiled model
/// and, for the sampling solvers, the compiled cost, steering towards the problem's default
/// references: `control(x)` gives the input to apply, its status and the plan;
/// `set_references`, `set_goal_state`, `set_last_input` and `reset` as for every controller.
pub fn controller() -> Result<Box<dyn Controller>, SetupError> {{
    controller_with(&Overrides::default(), &QpOverrides::default())
}}

/// [`controller`] with overrides of the solver's settings (`qp` for QP MPC).
pub fn controller_with(o: &Overrides, qp: &QpOverrides) -> Result<Box<dyn Controller>, SetupError> {{
    let (mut program, pi) = program()?;
    let params = model::PARAM_DEFAULTS.to_vec();
    let references = ocp_backends::setup::default_references(&program, pi);
    let model = std::sync::Arc::new(compiled());
    let built = if problem::SOLVER == "qp" {{
        ocp_backends::setup::qp(&mut program, pi, params, references, qp, model)?
    }} else {{
        let mut o = o.clone();
        if o.compiled_cost.is_none() {{
            o.compiled_cost = Some(std::sync::Arc::new(Cost));
        }}
        ocp_backends::setup::nonlinear(
            &mut program,
            pi,
            problem::SOLVER,
            params,
            references,
            &o,
            model,
            ocp_backends::setup::cpu_engine,
        )?
    }};
    Ok(built.controller)
}}

/// Runs the problem in closed loop under the file's scenario `scenario` (default: the problem's
/// first; without one, 5 s from rest), the compiled model as plant (RK4 at the scenario's rate,
/// with its mismatch and disturbances) and in the controller: the trajectory and Table 4.3's
/// metrics ([`Outcome::table`] prints them).
pub fn simulate(scenario: Option<&str>) -> Result<Outcome, SetupError> {{
    let (mut program, pi) = program()?;
    let si = ocp_backends::setup::pick_scenario(&program, pi, scenario)?;
    let mut o = RunOptions::default();
    if problem::SOLVER != "qp" {{
        o.overrides.compiled_cost = Some(std::sync::Arc::new(Cost));
    }}
    let wall = std::time::Instant::now();
    let mut out = ocp_backends::setup::run_with(
        &mut program,
        pi,
        si,
        model::PARAM_DEFAULTS.to_vec(),
        &o,
        std::sync::Arc::new(compiled()),
        ocp_backends::setup::cpu_engine,
        &mut (),
    )?;
    out.wall_s = wall.elapsed().as_secs_f64();
    Ok(out)
}}
"#
    )
}

fn closed_loop_example_rs(package: &str) -> String {
    let krate = package.replace('-', "_");
    format!(
        r#"//! Runs the problem's controller in closed loop under the file's scenario (the first, or the
//! one named as the first argument) and prints the metrics.

fn main() {{
    let scenario = std::env::args().nth(1);
    match {krate}::simulate(scenario.as_deref()) {{
        Ok(outcome) => print!("{{}}", outcome.table()),
        Err(e) => {{
            eprintln!("error: {{e}}");
            std::process::exit(1);
        }}
    }}
}}
"#
    )
}

fn step_example_rs(package: &str) -> String {
    let krate = package.replace('-', "_");
    format!(
        r#"//! One control step of the problem's controller from the state given as the first argument
//! (comma-separated; default: zeros), the last input 0: the input, the status, the objective and
//! the time (the same step as `ocp plan FILE --x0 …`), then the median time of 50 later steps.

use {krate}::model;

fn main() {{
    let x0: Vec<f64> = match std::env::args().nth(1) {{
        Some(a) => a
            .split(',')
            .map(|v| v.trim().parse().unwrap_or(f64::NAN))
            .collect(),
        None => vec![0.0; model::NX],
    }};
    let mut c = match {krate}::controller() {{
        Ok(c) => c,
        Err(e) => {{
            eprintln!("error: {{e}}");
            std::process::exit(1);
        }}
    }};
    c.set_last_input(&vec![0.0; model::NU]);
    let t = std::time::Instant::now();
    let step = c.control(&x0);
    let first = t.elapsed().as_secs_f64();
    let u: Vec<String> = step.u.iter().map(|v| format!("{{v:e}}")).collect();
    println!("u = [{{}}]", u.join(", "));
    println!("status = {{}}", step.status);
    println!("objective = {{:e}}", step.objective);
    println!("first step = {{:.3}} ms", first * 1e3);
    // Later steps from the same state (warm-started, as in a control loop).
    let mut times: Vec<f64> = (0..50)
        .map(|_| {{
            let t = std::time::Instant::now();
            let _ = c.control(&x0);
            t.elapsed().as_secs_f64()
        }})
        .collect();
    times.sort_by(f64::total_cmp);
    let median = times[times.len() / 2];
    println!("median of 50 later steps = {{:.3}} ms", median * 1e3);
}}
"#
    )
}

/// The `use` lines of the example and the test (`extra` besides the two they share), in
/// rustfmt's order.
fn uses(krate: &str, extra: &[&str]) -> String {
    let mut lines = vec!["use ocp_runtime::Model;".to_string(), format!("use {krate}::{{compiled, model, rk4_step}};")];
    lines.extend(extra.iter().map(|l| l.to_string()));
    // rustfmt's order: path by path segment, a lowercase (module) segment before a capitalized one.
    lines.sort_by_key(|l| {
        l.trim_start_matches("use ")
            .split("::")
            .map(|seg| (seg.starts_with(char::is_uppercase), seg.to_string()))
            .collect::<Vec<_>>()
    });
    lines.join("\n")
}

fn example_rs(package: &str) -> String {
    let krate = package.replace('-', "_");
    let uses = uses(&krate, &[]);
    format!(
        r#"//! Simulates the model for one second from a small offset, inputs at the middle of their
//! bounds (0 where unbounded), and prints the final state.

{uses}

fn main() {{
    let m = compiled();
    let mut ws = m.workspace();
    let p = model::PARAM_DEFAULTS;
    let u: Vec<f64> = model::INPUT_BOUNDS
        .iter()
        .map(|&(lo, hi)| {{
            if lo.is_finite() && hi.is_finite() {{
                0.5 * (lo + hi)
            }} else {{
                0.0
            }}
        }})
        .collect();
    let mut x = vec![0.0; model::NX];
    x[0] = 0.1;
    let mut next = x.clone();
    let dt = 1e-3;
    for _ in 0..1000 {{
        if let Err(e) = rk4_step(&m, &x, &u, &p, dt, &mut next, &mut ws) {{
            eprintln!("error: {{e}}");
            std::process::exit(1);
        }}
        std::mem::swap(&mut x, &mut next);
    }}
    for (name, v) in model::STATES.iter().zip(&x) {{
        println!("{{name}} = {{v:.6}}");
    }}
}}
"#
    )
}

/// The cases of the generated f32 test: the dynamics kernels with their inputs and output sizes.
fn f32_cases(mechanical: bool) -> &'static str {
    if mechanical {
        r#"        let qdd: Vec<f64> = (0..model::DOF)
            .map(|i| 0.2 * (i as f64 + 0.5).cos())
            .collect();
        let (n, na) = (model::DOF, model::NX - 2 * model::DOF);
        [
            (
                KernelKind::DynamicsTerms,
                vec![x.clone(), u.clone(), p.clone()],
                vec![n * n, n, na],
            ),
            (
                KernelKind::JacobianTerms,
                vec![x, u, qdd, p],
                vec![n * nx, n * nu, na * nx, na * nu],
            ),
        ]"#
    } else {
        r#"        [
            (
                KernelKind::Xdot,
                vec![x.clone(), u.clone(), p.clone()],
                vec![nx],
            ),
            (
                KernelKind::Jacobians,
                vec![x, u, p],
                vec![nx, nx * nx, nx * nu],
            ),
        ]"#
    }
}

fn test_rs(package: &str, mechanical: bool) -> String {
    let krate = package.replace('-', "_");
    let uses = uses(&krate, &["use ocp_runtime::rt::Real;", "use ocp_runtime::KernelKind;"]);
    let cases = f32_cases(mechanical);
    format!(
        r#"//! The generated model's own checks: A and B against central differences of ẋ, RK4's
//! fourth-order convergence, and the kernels in `f32` against `f64`.

{uses}

fn point() -> (Vec<f64>, Vec<f64>) {{
    let x: Vec<f64> = (0..model::NX)
        .map(|i| 0.3 * ((i as f64) * 0.7 + 0.2).sin())
        .collect();
    let u: Vec<f64> = model::INPUT_BOUNDS
        .iter()
        .enumerate()
        .map(|(i, &(lo, hi))| {{
            let t = 0.5 + 0.3 * ((i as f64) * 1.3).sin();
            if lo.is_finite() && hi.is_finite() {{
                lo + t * (hi - lo)
            }} else {{
                t - 0.5
            }}
        }})
        .collect();
    (x, u)
}}

#[test]
fn jacobians_match_central_differences() {{
    let m = compiled();
    let mut ws = m.workspace();
    let (nx, nu) = (model::NX, model::NU);
    let p = model::PARAM_DEFAULTS;
    let (x, u) = point();
    let (mut f, mut a, mut b) = (vec![0.0; nx], vec![0.0; nx * nx], vec![0.0; nx * nu]);
    m.jacobians(&x, &u, &p, &mut f, &mut a, &mut b, &mut ws)
        .unwrap();
    let scale = a.iter().chain(&b).fold(1.0f64, |s, v| s.max(v.abs()));
    for j in 0..nx + nu {{
        let h = 1e-6
            * if j < nx {{
                1.0
            }} else {{
                u[j - nx].abs().max(1.0)
            }};
        let (mut xp, mut up, mut xm, mut um) = (x.clone(), u.clone(), x.clone(), u.clone());
        if j < nx {{
            xp[j] += h;
            xm[j] -= h;
        }} else {{
            up[j - nx] += h;
            um[j - nx] -= h;
        }}
        let (mut fp, mut fm) = (vec![0.0; nx], vec![0.0; nx]);
        m.xdot(&xp, &up, &p, &mut fp, &mut ws).unwrap();
        m.xdot(&xm, &um, &p, &mut fm, &mut ws).unwrap();
        for i in 0..nx {{
            let fd = (fp[i] - fm[i]) / (2.0 * h);
            let an = if j < nx {{
                a[i * nx + j]
            }} else {{
                b[i * nu + j - nx]
            }};
            assert!(
                (fd - an).abs() <= 1e-5 * scale,
                "d xdot[{{i}}]/d arg {{j}}: {{an}} vs {{fd}}"
            );
        }}
    }}
}}

#[test]
fn rk4_converges_at_fourth_order() {{
    let m = compiled();
    let mut ws = m.workspace();
    let p = model::PARAM_DEFAULTS;
    let (x0, u) = point();
    let run = |steps: usize, ws: &mut _| {{
        let (mut x, mut next) = (x0.clone(), x0.clone());
        for _ in 0..steps {{
            rk4_step(&m, &x, &u, &p, 0.1 / steps as f64, &mut next, ws).unwrap();
            std::mem::swap(&mut x, &mut next);
        }}
        x
    }};
    let (coarse, fine, finest) = (run(4, &mut ws), run(8, &mut ws), run(16, &mut ws));
    let e1: f64 = coarse
        .iter()
        .zip(&finest)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let e2: f64 = fine
        .iter()
        .zip(&finest)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    // Errors against the finest run shrink ~2^4 = 16 times per halving (17/1 for the ratio of
    // these differences); accept 8 to stay clear of rounding on smooth, slow models.
    assert!(
        e1 < 1e-9 || e1 / e2.max(1e-300) > 8.0,
        "RK4 order: {{e1:e}} then {{e2:e}}"
    );
}}

/// Kernel `kind` in the scalar `R` on `inputs` (rounded to `R`), its outputs widened to `f64`.
fn eval<R: Real>(kind: KernelKind, inputs: &[Vec<f64>], sizes: &[usize]) -> Vec<Vec<f64>> {{
    let ins: Vec<Vec<R>> = inputs
        .iter()
        .map(|v| v.iter().map(|&a| R::lit(a)).collect())
        .collect();
    let refs: Vec<&[R]> = ins.iter().map(|v| v.as_slice()).collect();
    let mut outs: Vec<Vec<R>> = sizes.iter().map(|&n| vec![R::ZERO; n]).collect();
    let mut out_refs: Vec<&mut [R]> = outs.iter_mut().map(|v| v.as_mut_slice()).collect();
    let mut w = vec![R::ZERO; model::WORKSPACE_LEN];
    model::run::<R>(kind, &refs, &mut out_refs, &mut w).unwrap();
    outs.iter()
        .map(|v| v.iter().map(|a| a.to_f64()).collect())
        .collect()
}}

/// The generic kernels in `f32` agree with `f64` (which may run the instance compiled in a part
/// crate) to `f32` precision, output by output relative to the largest entry of its array.
#[test]
fn f32_kernels_agree_with_f64() {{
    let (nx, nu) = (model::NX, model::NU);
    let p = model::PARAM_DEFAULTS.to_vec();
    let (x, u) = point();
    let cases = {{
{cases}
    }};
    for (kind, inputs, sizes) in cases {{
        if !model::KERNELS.contains(&kind) {{
            continue;
        }}
        let (wide, narrow) = (
            eval::<f64>(kind, &inputs, &sizes),
            eval::<f32>(kind, &inputs, &sizes),
        );
        for (a, b) in wide.iter().zip(&narrow) {{
            let scale = a.iter().fold(1.0f64, |s, v| s.max(v.abs()));
            for (i, (y, z)) in a.iter().zip(b).enumerate() {{
                assert!(
                    (y - z).abs() <= 1e-3 * scale,
                    "{{kind:?}} output {{i}}: f64 {{y}}, f32 {{z}}"
                );
            }}
        }}
    }}
}}
"#
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The manifests: the model's crate depends on its part crates and gives each one codegen
    /// unit; both name the runtime by path.
    #[test]
    fn manifests_list_the_part_crates() {
        let (runtime, backends) = (Path::new("/x/runtime"), Path::new("/x/backends"));
        let parts = vec!["m_parts0".to_string(), "m_parts1".to_string()];
        let main = cargo_toml("m-controller", runtime, Some(backends), &parts);
        assert!(
            main.starts_with("# @generated by `ocp build`.") && main.contains("\n[package]\nname = \"m-controller\"\n")
        );
        assert!(main.contains("ocp-runtime = { path = \"/x/runtime\", default-features = false }\n"));
        assert!(main.contains("ocp-backends = { path = \"/x/backends\", default-features = false }\n"));
        assert!(main.contains("\nstd = [\"ocp-runtime/std\"]\n"), "{main}");
        for p in &parts {
            assert!(main.contains(&format!("{p} = {{ path = \"parts/{p}\" }}\n")), "{main}");
            assert!(main.contains(&format!("[profile.release.package.{p}]\ncodegen-units = 1\n")), "{main}");
        }
        let model_only = cargo_toml("m-controller", runtime, None, &[]);
        assert!(
            !model_only.contains("profile.release.package") && !model_only.contains("ocp-backends"),
            "{model_only}"
        );
        let part = part_cargo_toml("m_parts0", "m", runtime);
        assert!(part.contains("\n[package]\nname = \"m_parts0\"\n") && !part.contains("[workspace]"), "{part}");
        assert!(part.contains("ocp-runtime = { path = \"/x/runtime\", default-features = false }\n"), "{part}");
    }

    /// The generated test file, mechanical and not, passes `rustfmt --check` (where installed).
    #[test]
    fn generated_tests_are_rustfmt_clean() {
        let dir = std::env::temp_dir().join(format!("ocp_crate_tests_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("rustfmt.toml"), "edition = \"2021\"\n").unwrap();
        for mechanical in [true, false] {
            let path = dir.join(format!("model_{mechanical}.rs"));
            // A crate name that sorts before `ocp_backends` and one after.
            let package = if mechanical { "arm-controller" } else { "some-model-controller" };
            std::fs::write(&path, test_rs(package, mechanical)).unwrap();
            match std::process::Command::new("rustfmt").args(["--edition", "2021", "--check"]).arg(&path).output() {
                Ok(o) => assert!(
                    o.status.success(),
                    "tests/model.rs (mechanical: {mechanical}) is not rustfmt-clean:\n{}",
                    String::from_utf8_lossy(&o.stdout)
                ),
                Err(e) => {
                    assert!(std::env::var_os("OCP_REQUIRE_RUSTFMT").is_none(), "rustfmt is required here: {e}");
                    eprintln!("rustfmt not available ({e}); layout not checked")
                }
            }
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
