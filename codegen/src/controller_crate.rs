//! `ocp build`: a standalone Rust crate for one model (and, when the file has one, its problem),
//! written to a folder and built offline against the workspace's `ocp-backends` by path.
//!
//! Layout: `Cargo.toml` (its own `[workspace]`, release profile tuned for large generated code),
//! `rustfmt.toml` (rustfmt's defaults),
//! `src/model.rs` (the generated kernels, see [`crate::rust`]), `src/lib.rs` (the model as an
//! `ocp_backends::CompiledModel`, the problem's horizon, step, bounds, parameterization and solver
//! as constants, and a fixed-step RK4 plant step), `examples/simulate.rs` and `tests/model.rs`
//! (the model's Jacobians against central differences of its ẋ, and RK4's fourth order).
//! An unchanged model keeps its `src/model.rs` (cache key), so rebuilding the crate is free.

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
    /// The folder of the `ocp-backends` crate the generated crate depends on.
    pub backends: PathBuf,
    /// Kernels to build.
    pub kernels: ocp_dsl::kernels::KernelOptions,
}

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
    let source = std::fs::read_to_string(&spec.file)
        .map_err(|e| GenerateError::Io { path: shown.clone(), message: e.to_string() })?;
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
        model: Some(model_name.clone()),
        module: Some("model".into()),
        kernels: spec.kernels.clone(),
        // A standalone crate is built by its user: the SIMD-lane instance of a large model
        // (the orange arm's 10k-instruction dynamics: 86 s of LLVM in a release build, against
        // 2 s for the rest) is left out above STANDALONE_LANES_MAX_OPS.
        rust: crate::RustOptions { lanes_max_ops: STANDALONE_LANES_MAX_OPS, ..crate::RustOptions::default() },
        ..Request::default()
    };
    let src_dir = spec.out.join("src");
    for d in [&spec.out, &src_dir, &spec.out.join("examples"), &spec.out.join("tests")] {
        std::fs::create_dir_all(d).map_err(|e| io(d, e))?;
    }
    let generated = generate_cached(&spec.file, &request, Some(&src_dir))?;
    let Some((model_code, regenerated)) = generated.into_iter().next() else {
        return Err(GenerateError::NoModel { path: shown, wanted: Some(model_name), available });
    };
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
    }
    put(spec.out.join("Cargo.toml"), &cargo_toml(&package, &spec.backends))?;
    // rustfmt's defaults, whatever folder the crate sits in (rustfmt otherwise reads the nearest
    // enclosing rustfmt.toml).
    put(
        spec.out.join("rustfmt.toml"),
        "# rustfmt defaults: the generated sources are laid out for them.\nedition = \"2021\"\n",
    )?;
    put(src_dir.join("lib.rs"), &lib_rs(&model_name, &shown, problem))?;
    put(spec.out.join("examples").join("simulate.rs"), &example_rs(&package))?;
    put(spec.out.join("tests").join("model.rs"), &test_rs(&package))?;
    Ok(CrateReport { package, model: model_name, problem: problem.map(|p| p.name.clone()), written, regenerated })
}

fn io(path: &Path, e: std::io::Error) -> GenerateError {
    GenerateError::Io { path: path.display().to_string(), message: e.to_string() }
}

fn cargo_toml(package: &str, backends: &Path) -> String {
    format!(
        r#"# @generated by `ocp build`. Edit freely; `ocp build` rewrites only files it generated.
[package]
name = "{package}"
version = "0.1.0"
edition = "2021"
publish = false

[dependencies]
ocp-backends = {{ path = {backends:?}, default-features = false }}

# Standalone: not a member of any enclosing workspace.
[workspace]

# Generated kernels are long straight-line functions: no debug info, many codegen units (the
# kernels' parts come in modules of 8, so the units can take them in parallel).
[profile.release]
debug = false
codegen-units = 16

[profile.dev]
debug = false

[profile.test]
opt-level = 1
"#,
        backends = backends.display().to_string()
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

fn lib_rs(model: &str, file: &str, problem: Option<&Problem>) -> String {
    let problem_doc = match problem {
        Some(p) => format!(
            "//! The problem `{}` is in [`problem`] (horizon, step, bounds, input parameterization and\n\
             //! solver as written in the file); its controllers (`{}`) live in `ocp-backends`.\n",
            p.name, p.solver.kind
        ),
        None => String::new(),
    };
    let problem_mod = problem.map(problem_module).unwrap_or_default();
    format!(
        r#"//! Controller crate for model `{model}`, generated by `ocp build` from `{file}`.
//!
//! [`model`] holds the compiled kernels (plain allocation-free Rust, generic over `f64`/`f32`);
//! [`compiled`] wraps them as an `ocp_backends::CompiledModel`, the interface every controller of
//! `ocp-backends` runs on; [`rk4_step`] advances the plant by one fixed step.
{problem_doc}
/// The generated kernels (rewritten by `ocp build` when the model changes; do not edit).
pub mod model;

use ocp_backends::discretize::{{Integrator, Scheme}};
use ocp_backends::{{CompiledModel, Model, ModelError}};

/// The model, ready for controllers.
pub fn compiled() -> CompiledModel<model::Kernels> {{
    model::model()
}}

/// One classical Runge–Kutta step of length `dt` from `x` with the input `u` held (the RK4 of
/// `ocp_backends::discretize`; this convenience allocates its scratch, so keep an `Integrator`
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

/// The two `use` lines of the example and the test, in rustfmt's order.
fn uses(krate: &str) -> String {
    let mut lines = ["use ocp_backends::Model;".to_string(), format!("use {krate}::{{compiled, model, rk4_step}};")];
    lines.sort();
    lines.join("\n")
}

fn example_rs(package: &str) -> String {
    let krate = package.replace('-', "_");
    let uses = uses(&krate);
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

fn test_rs(package: &str) -> String {
    let krate = package.replace('-', "_");
    let uses = uses(&krate);
    format!(
        r#"//! The generated model's own checks: A and B against central differences of ẋ, and RK4's
//! fourth-order convergence.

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
"#
    )
}
