//! Symbolic exports: the SymPy text read back by `ocp_cas::parse::parse_sympy` line by line and
//! evaluated against the Tape interpreter of the matching kernel (the orange arm's regressor, a
//! planar chain's mass matrix), the JSON Tape interpreted against the kernel, LaTeX and C smoke
//! tests, and the errors.

mod common;
use common::assert_rustfmt_clean;
use ocp_cas::parse::parse_sympy;
use ocp_cas::Context;
use ocp_codegen::export::{export, ExportError, Format, What};
use ocp_dsl::ir::{Model, Program};
use ocp_dsl::kernels::{model_kernels, KernelKind, KernelOptions, ModelKernels};
use serde_json::Value;
use std::collections::HashMap;
use std::time::Instant;

fn load(file: &str, overrides: &[(String, f64)]) -> (Program, Model) {
    let path = format!("{}/../models/{file}", env!("CARGO_MANIFEST_DIR"));
    let src = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let checked = ocp_dsl::check_source_with(&src, overrides);
    let prog = checked.program.unwrap_or_else(|| panic!("{file}: {:?}", checked.diagnostics));
    let m = prog.models[0].clone();
    (prog, m)
}

/// Deterministic uniform numbers in [-1, 1).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// Evaluates a SymPy export at `points` (values of the inputs, in the order of the export's
/// `NAME = Symbol(...)` declarations): every `NAME = EXPR` line is parsed on its own, with the
/// names of earlier lines standing for their values. Returns the values of every name per point
/// and the input names.
fn eval_sympy(text: &str, points: &[Vec<f64>]) -> (HashMap<String, Vec<f64>>, Vec<String>) {
    let mut values: HashMap<String, Vec<f64>> = HashMap::new();
    let mut inputs: Vec<String> = Vec::new();
    for (lineno, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') || line.starts_with("from ") {
            continue;
        }
        let (name, rhs) =
            line.split_once(" = ").unwrap_or_else(|| panic!("line {}: no assignment: {line}", lineno + 1));
        if rhs.starts_with("Matrix(") || rhs.starts_with("zeros(") || rhs.starts_with("Function(") {
            continue;
        }
        if rhs.starts_with("Symbol(") {
            let i = inputs.len();
            values.insert(name.to_string(), points.iter().map(|p| p[i]).collect());
            inputs.push(name.to_string());
            continue;
        }
        let mut ctx = Context::new();
        let e = parse_sympy(&mut ctx, rhs).unwrap_or_else(|err| panic!("line {}: {err:?}: {line}", lineno + 1));
        let v: Vec<f64> = (0..points.len())
            .map(|pt| {
                ctx.eval_with(&[e], |s| {
                    let n = ctx.symbol_name(s);
                    values.get(n).unwrap_or_else(|| panic!("line {}: unknown name {n}", lineno + 1))[pt]
                })[0]
            })
            .collect();
        values.insert(name.to_string(), v);
    }
    (values, inputs)
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a.is_nan() && b.is_nan()) || (a - b).abs() <= tol * (1.0 + b.abs())
}

/// The SymPy export of `what` against the kernel `kind`, whose outputs are `names` (the export's
/// output names) row-major in order.
fn check_sympy_against_kernel(
    prog: &mut Program,
    model: &Model,
    what: What,
    options: &KernelOptions,
    outputs: fn(&ModelKernels) -> Vec<(&'static str, usize, usize)>,
    tol: f64,
    n_points: usize,
) {
    let kind = match what {
        What::Regressor => KernelKind::Regressor,
        What::Mass => KernelKind::MassMatrix,
        What::Dynamics => KernelKind::Xdot,
        other => panic!("no kernel to compare {} with", other.name()),
    };
    let t = Instant::now();
    let mk = model_kernels(&mut prog.ctx, model, options).unwrap();
    let kernel = mk.kernel(kind).unwrap_or_else(|| panic!("no {} kernel", kind.name())).clone();
    let t_kernels = t.elapsed();
    let outputs = outputs(&mk);
    let t = Instant::now();
    let text = export(prog, model, what, Format::Sympy).unwrap();
    let t_export = t.elapsed();
    let mut rng = Rng(7);
    let mut points = Vec::new();
    for _ in 0..n_points {
        let mut p = Vec::new();
        for a in &kernel.inputs {
            for i in 0..a.len {
                p.push(if a.name == "p" { mk.info.param_defaults[i] } else { rng.next() });
            }
        }
        points.push(p);
    }
    let t = Instant::now();
    let (values, inputs) = eval_sympy(&text, &points);
    let t_eval = t.elapsed();
    assert_eq!(inputs.len(), kernel.tape.n_inputs(), "declared inputs: {inputs:?}");
    let mut compared = 0;
    for (pt, p) in points.iter().enumerate() {
        let want = kernel.tape.eval_vec(p).unwrap();
        let mut k = 0;
        for &(name, rows, cols) in &outputs {
            for i in 0..rows * cols {
                let entry = if cols == 1 && name != "Y" {
                    format!("{name}_{i}")
                } else {
                    format!("{name}_{}_{}", i / cols, i % cols)
                };
                let got = values.get(&entry).unwrap_or_else(|| panic!("no line {entry}"))[pt];
                assert!(close(got, want[k], tol), "{entry} at point {pt}: sympy {got:e} vs tape {:e}", want[k]);
                k += 1;
                compared += 1;
            }
        }
        assert_eq!(k, want.len(), "output count");
    }
    println!(
        "{} {}: {} lines, {} bytes, {compared} values agree; kernels {:.1?}, export {:.1?}, parse+eval {:.1?}",
        model.name,
        what.name(),
        text.lines().count(),
        text.len(),
        t_kernels,
        t_export,
        t_eval
    );
}

#[test]
fn orange_arm_regressor_sympy_round_trip() {
    let (mut prog, model) = load("orange_arm.ocp", &[]);
    let options = KernelOptions { jacobians: false, ..Default::default() };
    check_sympy_against_kernel(
        &mut prog,
        &model,
        What::Regressor,
        &options,
        |mk| {
            let n = mk.info.dof.expect("mechanical");
            assert_eq!(n, 6);
            assert!(!mk.info.regressor_columns.is_empty());
            vec![("Y", n, mk.info.regressor_columns.len()), ("f0", n, 1)]
        },
        1e-9,
        3,
    );
}

#[test]
fn planar_chain_mass_sympy_round_trip() {
    let (mut prog, model) = load("nlink_planar.ocp", &[("n".into(), 3.0)]);
    let options = KernelOptions { jacobians: false, ..Default::default() };
    check_sympy_against_kernel(&mut prog, &model, What::Mass, &options, |_| vec![("M", 3, 3)], 1e-12, 5);
}

#[test]
fn pendulum_dynamics_sympy_round_trip() {
    let (mut prog, model) = load("pendulum.ocp", &[]);
    let options = KernelOptions::default();
    check_sympy_against_kernel(&mut prog, &model, What::Dynamics, &options, |_| vec![("xdot", 2, 1)], 1e-12, 5);
}

#[test]
fn latex_smoke() {
    let (mut prog, model) = load("pendulum.ocp", &[]);
    let tex = export(&mut prog, &model, What::Dynamics, Format::Latex).unwrap();
    assert!(tex.contains("\\begin{aligned}") && tex.contains("\\end{aligned}"), "{tex}");
    assert!(tex.contains("\\sin\\left("), "{tex}");
    assert!(tex.contains("\\mathrm{xdot} &= \\begin{bmatrix}") || tex.contains("&= \\begin{bmatrix}"), "{tex}");
    let (mut prog, model) = load("nlink_planar.ocp", &[("n".into(), 3.0)]);
    let tex = export(&mut prog, &model, What::Mass, Format::Latex).unwrap();
    assert!(tex.contains("\\chi_{0} &= "), "common subexpressions are named: {tex}");
    assert!(tex.contains("q_{1}"), "{tex}");
    assert_eq!(tex.matches("\\begin{bmatrix}").count(), 1);
}

/// Evaluates the JSON tape at `inputs` (the format documented in `ocp_codegen::export`).
fn eval_json_tape(tape: &Value, inputs: &[f64]) -> Vec<f64> {
    let num = |v: &Value| match v.as_str() {
        Some("inf") => f64::INFINITY,
        Some("-inf") => f64::NEG_INFINITY,
        Some("nan") => f64::NAN,
        _ => v.as_f64().expect("number"),
    };
    let mut regs: Vec<f64> = inputs.to_vec();
    assert_eq!(tape["n_inputs"].as_u64().unwrap() as usize, inputs.len());
    regs.extend(tape["constants"].as_array().unwrap().iter().map(num));
    for op in tape["ops"].as_array().unwrap() {
        let op = op.as_array().unwrap();
        let name = op[0].as_str().unwrap();
        let r = |i: usize| regs[op[i].as_u64().unwrap() as usize];
        let v = match name {
            "add" => r(1) + r(2),
            "sub" => r(1) - r(2),
            "mul" => r(1) * r(2),
            "div" => r(1) / r(2),
            "neg" => -r(1),
            "square" => r(1) * r(1),
            "recip" => 1.0 / r(1),
            "sqrt" => r(1).sqrt(),
            "sin" => r(1).sin(),
            "cos" => r(1).cos(),
            "tan" => r(1).tan(),
            "exp" => r(1).exp(),
            "log" => r(1).ln(),
            "abs" => r(1).abs(),
            "powi" => ocp_cas::numeric::powi(r(1), op[2].as_i64().unwrap() as i32),
            "powf" => ocp_cas::numeric::pow(r(1), r(2)),
            "atan2" => r(1).atan2(r(2)),
            "stumpff" => ocp_cas::arc::stumpff(op[1].as_u64().unwrap() as u32, r(2)),
            "select" => {
                if r(1) != 0.0 {
                    r(2)
                } else {
                    r(3)
                }
            }
            other => panic!("op {other} not expected in this test"),
        };
        regs.push(v);
    }
    tape["outputs"].as_array().unwrap().iter().map(|o| regs[o.as_u64().unwrap() as usize]).collect()
}

#[test]
fn json_shapes_and_tape() {
    let (mut prog, model) = load("puma560.ocp", &[]);
    let text = export(&mut prog, &model, What::Coriolis, Format::Json).unwrap();
    let v: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["model"], "puma560");
    assert_eq!(v["what"], "coriolis");
    let outs = v["outputs"].as_array().unwrap();
    assert_eq!(outs[0]["name"], "C");
    assert_eq!(outs[0]["shape"], serde_json::json!([6, 6]));
    assert_eq!(outs[1]["name"], "Cqd");
    assert_eq!(outs[1]["shape"], serde_json::json!([6, 1]));
    assert_eq!(outs[1]["offset"], 36);
    let inputs = v["inputs"].as_array().unwrap();
    assert_eq!(inputs.len(), 12 + model.params.len());
    assert_eq!(v["tape"]["outputs"].as_array().unwrap().len(), 42);

    // The JSON tape computes what the kernel computes.
    let mk = model_kernels(&mut prog.ctx, &model, &KernelOptions { jacobians: false, ..Default::default() }).unwrap();
    let k = mk.kernel(KernelKind::Coriolis).unwrap();
    let mut rng = Rng(3);
    let mut x: Vec<f64> = (0..12).map(|_| rng.next()).collect();
    x.extend(&mk.info.param_defaults);
    let want = k.tape.eval_vec(&x).unwrap();
    let got = eval_json_tape(&v["tape"], &x);
    for i in 0..6 {
        assert!(close(got[36 + i], want[i], 1e-12), "Cqd[{i}]: {} vs {}", got[36 + i], want[i]);
        // C q̇ from the exported matrix.
        let cqd: f64 = (0..6).map(|j| got[6 * i + j] * x[6 + j]).sum();
        assert!(close(cqd, want[i], 1e-9), "C qd [{i}]: {cqd} vs {}", want[i]);
    }

    let (mut prog, model) = load("nlink_planar.ocp", &[]);
    let v: Value = serde_json::from_str(&export(&mut prog, &model, What::Regressor, Format::Json).unwrap()).unwrap();
    let outs = v["outputs"].as_array().unwrap();
    let cols = v["columns"].as_array().unwrap().len();
    assert_eq!(outs[0]["shape"], serde_json::json!([7, cols]));
    assert_eq!(outs[1]["shape"], serde_json::json!([7, 1]));
    assert!(v["note"].as_str().unwrap().contains("Y a + f0"));
}

#[test]
fn c_export_is_one_translation_unit() {
    let (mut prog, model) = load("nlink_planar_gplane.ocp", &[("n".into(), 3.0)]);
    let c = export(&mut prog, &model, What::Gravity, Format::C).unwrap();
    assert!(c.contains("void nlink_planar_gplane_gravity(const double *q, const double *p, double *g)"), "{c}");
    assert!(!c.contains("#include \"nlink_planar_gplane.h\""), "{c}");
    let (mut prog, model) = load("nlink_planar.ocp", &[("n".into(), 3.0)]);
    let c = export(&mut prog, &model, What::Dynamics, Format::C).unwrap();
    assert!(c.contains("M qdd = b"), "the note on q̈ = M⁻¹ b: {c}");
}

#[test]
fn errors_are_clear() {
    let (mut prog, model) = load("pendulum.ocp", &[]);
    for what in [What::Mass, What::Coriolis, What::Gravity, What::Regressor] {
        let e = export(&mut prog, &model, what, Format::Sympy).unwrap_err();
        assert!(matches!(e, ExportError::NotMechanical { .. }), "{e:?}");
        let msg = e.to_string();
        assert!(msg.contains("free-form") && msg.contains(what.name()), "{msg}");
    }
    let (mut prog, model) = load("puma560.ocp", &[]);
    let e = export(&mut prog, &model, What::Regressor, Format::Json).unwrap_err();
    assert!(matches!(e, ExportError::NoAdaptiveParameters { .. }), "{e:?}");
    assert!(e.to_string().contains("no adaptive parameters"), "{e}");
}

#[test]
fn rust_export_is_rustfmt_clean_generated_code() {
    let (mut prog, model) = load("puma560.ocp", &[]);
    let text = export(&mut prog, &model, What::Mass, Format::Rust).unwrap();
    assert!(text.contains("pub fn mass_matrix<R: Real>(") && text.contains("pub const NX: usize = 12;"), "{text}");
    assert_rustfmt_clean("the Rust export", &text);
}
