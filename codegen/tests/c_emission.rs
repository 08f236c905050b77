//! The emitted C, compiled with the system `cc` and run by a generated driver, against the Tape
//! interpreter: every kernel of several models at 20 random points, to 1e-12 relative
//! (|a − b| ≤ 1e-12 (1 + |b|)), with and without split kernels; the Stumpff helper over a wide
//! range of orders and arguments.

use ocp_cas::print::{identifier, Lang};
use ocp_cas::Tape;
use ocp_codegen::c::{emit_c, emit_c_with, COptions, CSource};
use ocp_dsl::kernels::{model_kernels, Arg, Kernel, KernelKind, KernelOptions, ModelKernels};
use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::Command;

const POINTS: usize = 20;

/// A small deterministic generator (xorshift64*), uniform in [-1, 1).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let r = self.0.wrapping_mul(0x2545_f491_4f6c_dd1d);
        (r >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

fn kernels_of(file: &str, overrides: &[(String, f64)]) -> ModelKernels {
    kernels_of_with(file, overrides, KernelOptions::default())
}

fn kernels_of_with(file: &str, overrides: &[(String, f64)], options: KernelOptions) -> ModelKernels {
    let path = format!("{}/../models/{file}", env!("CARGO_MANIFEST_DIR"));
    let src = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let checked = ocp_dsl::check_source_with(&src, overrides);
    let mut prog = checked.program.unwrap_or_else(|| panic!("{file}: {:?}", checked.diagnostics));
    let m = prog.models[0].clone();
    model_kernels(&mut prog.ctx, &m, &options).unwrap_or_else(|e| panic!("{file}: {e}"))
}

fn scratch_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ocp_c_emission_{}_{tag}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

fn run(cmd: &mut Command) -> (String, String) {
    let out = cmd.output().unwrap_or_else(|e| panic!("cannot run {cmd:?}: {e}"));
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{cmd:?} failed:\n{stderr}\n{stdout}");
    (stdout, stderr)
}

/// Random inputs of a kernel: parameters near their defaults, everything else in [-1, 1).
fn random_inputs(k: &Kernel, defaults: &[f64], rng: &mut Rng) -> Vec<f64> {
    let mut v = Vec::new();
    for a in &k.inputs {
        if a.name == "p" {
            v.extend(defaults.iter().take(a.len).map(|d| d * (1.0 + 0.1 * rng.next())));
        } else {
            v.extend((0..a.len).map(|_| rng.next()));
        }
    }
    v
}

fn c_array(v: &[f64]) -> String {
    if v.is_empty() {
        return "0.0".into();
    }
    let lit = |x: f64| {
        if x.is_nan() {
            "NAN".to_string()
        } else if x.is_infinite() {
            (if x > 0.0 { "INFINITY" } else { "-INFINITY" }).to_string()
        } else {
            format!("{x:?}")
        }
    };
    v.iter().map(|&x| lit(x)).collect::<Vec<_>>().join(", ")
}

/// Compiles `src` with a driver that evaluates `kernels` of `mk` at `points[k]` and prints one
/// line per point; returns the printed values per kernel and point.
fn compile_and_run(
    tag: &str,
    mk: &ModelKernels,
    src: &CSource,
    split: &[bool],
    points: &[Vec<Vec<f64>>],
) -> Vec<Vec<Vec<f64>>> {
    let dir = scratch_dir(tag);
    std::fs::write(dir.join(&src.header_name), &src.header).unwrap();
    std::fs::write(dir.join("model.c"), &src.source).unwrap();
    let prefix = identifier(&mk.info.name, Lang::C);
    let mut d = String::new();
    let _ = writeln!(d, "#include <math.h>\n#include <stdio.h>\n#include \"{}\"\n\nint main(void) {{", src.header_name);
    for (ki, k) in mk.kernels.iter().enumerate() {
        let fname = format!("{prefix}_{}", k.kind.name());
        let ni = k.tape.n_inputs();
        let no = k.tape.n_outputs();
        let flat: Vec<f64> = points[ki].iter().flatten().copied().collect();
        let _ = writeln!(d, "  {{\n    static const double in[{}] = {{{}}};", flat.len().max(1), c_array(&flat));
        let _ = writeln!(d, "    static double out[{}];", no.max(1));
        if split[ki] {
            let _ = writeln!(d, "    static double w[{}_WORK_LEN];", fname.to_ascii_uppercase());
        }
        let _ = writeln!(d, "    int pt, j;\n    for (pt = 0; pt < {}; pt++) {{", points[ki].len());
        let mut args = Vec::new();
        let mut off = 0;
        for a in &k.inputs {
            args.push(format!("in + pt * {ni} + {off}"));
            off += a.len;
        }
        let mut off = 0;
        for a in &k.outputs {
            args.push(format!("out + {off}"));
            off += a.len;
        }
        if split[ki] {
            args.push("w".into());
        }
        let _ = writeln!(d, "      {fname}({});", args.join(", "));
        let _ = writeln!(
            d,
            "      printf(\"{ki} %d\", pt);\n      for (j = 0; j < {no}; j++) printf(\" %.17g\", out[j]);\n      printf(\"\\n\");\n    }}\n  }}"
        );
    }
    d.push_str("  return 0;\n}\n");
    std::fs::write(dir.join("driver.c"), &d).unwrap();
    let flags = ["-O1", "-std=c99", "-Wall", "-Wextra", "-pedantic", "-Wno-unused-parameter"];
    let (_, warn) =
        run(Command::new("cc").args(flags).arg("-c").arg("model.c").arg("-o").arg("model.o").current_dir(&dir));
    assert!(warn.trim().is_empty(), "warnings compiling {tag}:\n{warn}");
    run(Command::new("cc").args(flags).args(["driver.c", "model.o", "-lm", "-o", "driver"]).current_dir(&dir));
    let (stdout, _) = run(&mut Command::new(dir.join("driver")));
    let mut res: Vec<Vec<Vec<f64>>> = points.iter().map(|p| vec![Vec::new(); p.len()]).collect();
    for line in stdout.lines() {
        let mut it = line.split_whitespace();
        let ki: usize = it.next().unwrap().parse().unwrap();
        let pt: usize = it.next().unwrap().parse().unwrap();
        res[ki][pt] = it.map(|s| s.parse::<f64>().unwrap_or_else(|_| panic!("bad number {s}"))).collect();
    }
    let _ = std::fs::remove_dir_all(&dir);
    res
}

fn close(a: f64, b: f64) -> bool {
    (a.is_nan() && b.is_nan()) || a == b || (a - b).abs() <= 1e-12 * (1.0 + b.abs())
}

/// Emits `mk` (split above `chunk_ops` when given), runs it, compares with the Tape interpreter.
fn check(tag: &str, mk: &ModelKernels, chunk_ops: Option<usize>) {
    let src = match chunk_ops {
        Some(c) => emit_c_with(mk, "test.ocp", &COptions { chunk_ops: c }),
        None => emit_c(mk, "test.ocp"),
    };
    let limit = chunk_ops.unwrap_or(COptions::default().chunk_ops);
    let split: Vec<bool> = mk.kernels.iter().map(|k| k.tape.ops().len() > limit).collect();
    if chunk_ops.is_some() {
        assert!(split.iter().any(|&s| s), "{tag}: nothing was split");
        assert!(src.source.contains("_part1("), "{tag}: no split function in the source");
    }
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15 ^ tag.len() as u64);
    let points: Vec<Vec<Vec<f64>>> = mk
        .kernels
        .iter()
        .map(|k| (0..POINTS).map(|_| random_inputs(k, &mk.info.param_defaults, &mut rng)).collect())
        .collect();
    let got = compile_and_run(tag, mk, &src, &split, &points);
    let mut compared = 0;
    for (ki, k) in mk.kernels.iter().enumerate() {
        let mut ws = k.tape.workspace();
        let mut want = vec![0.0; k.tape.n_outputs()];
        for (pt, input) in points[ki].iter().enumerate() {
            k.tape.eval(input, &mut want, &mut ws).unwrap();
            assert_eq!(got[ki][pt].len(), want.len(), "{tag} {}: output count", k.kind.name());
            for (j, (&a, &b)) in got[ki][pt].iter().zip(&want).enumerate() {
                assert!(close(a, b), "{tag} {} point {pt} output {j}: C {a:e} vs tape {b:e}", k.kind.name());
                compared += 1;
            }
        }
    }
    println!("{tag}: {} kernels, {compared} values agree", mk.kernels.len());
}

#[test]
fn pendulum() {
    let mk = kernels_of("pendulum.ocp", &[]);
    assert!(mk.kernel(KernelKind::Jacobians).is_some());
    let src = emit_c(&mk, "pendulum.ocp");
    assert!(src.header.contains("#define PENDULUM_NX 2"));
    assert!(src.header.contains("static const double pendulum_param_defaults[4] = {0.5, 0.5, 0.1, 9.81};"));
    assert!(src
        .header
        .contains("void pendulum_xdot(const double *x, const double *u, const double *p, double *xdot);"));
    assert!(!src.source.contains("ocp_stumpff"), "the Stumpff helper is emitted only when used");
    check("pendulum", &mk, None);
}

#[test]
fn puma560() {
    let mk = kernels_of("puma560.ocp", &[]);
    let src = emit_c(&mk, "puma560.ocp");
    assert!(src.header.contains("_DOF 6"));
    check("puma560", &mk, None);
}

#[test]
fn puma560_split() {
    let mk = kernels_of("puma560.ocp", &[]);
    check("puma560_split", &mk, Some(97));
}

#[test]
fn continuum_joint() {
    // The closed-form segment series are polynomials: no Stumpff call.
    let mk = kernels_of("continuum_joint.ocp", &[]);
    let src = emit_c(&mk, "continuum_joint.ocp");
    assert!(!src.source.contains("ocp_stumpff"), "the Stumpff helper is emitted only when used");
    check("continuum_joint", &mk, None);
    check("continuum_joint_split", &mk, Some(700));
    // Quadrature discs (the energy method's integrals) call the Stumpff helper.
    let disc = ocp_dsl::mechanics::continuum::DiscIntegration::GaussLegendre(8);
    let mk = kernels_of_with("continuum_joint.ocp", &[], KernelOptions { disc, ..KernelOptions::default() });
    let src = emit_c(&mk, "continuum_joint.ocp");
    assert!(src.source.contains("static inline double ocp_stumpff(int n, double s)"));
    check("continuum_joint_quadrature", &mk, None);
}

#[test]
fn nlink_planar_default_and_override() {
    let mk = kernels_of("nlink_planar.ocp", &[]);
    check("nlink_planar_default", &mk, None);
    let mk3 = kernels_of("nlink_planar.ocp", &[("n".into(), 3.0)]);
    assert_eq!(mk3.info.dof, Some(3));
    check("nlink_planar_3", &mk3, None);
    let mk7 = kernels_of("nlink_planar.ocp", &[("n".into(), 7.0)]);
    assert_eq!(mk7.info.dof, Some(7));
    check("nlink_planar_7", &mk7, None);
    // Gravity in the plane: a non-zero g kernel.
    let mk3 = kernels_of("nlink_planar_gplane.ocp", &[("n".into(), 3.0)]);
    check("nlink_planar_gplane_3", &mk3, None);
}

/// The C Stumpff function against `ocp_cas::arc::stumpff` over orders 0–70 and arguments from
/// −1e6 to 1e8 (both sides of every series threshold).
#[test]
fn stumpff_helper_matches_the_cas() {
    let mut ctx = ocp_cas::Context::new();
    let s = ctx.symbol("s");
    let ss = ctx.as_sym(s).unwrap();
    let orders: Vec<u32> = (0..=12).chain([16, 20, 31, 32, 63, 64, 65, 70]).collect();
    let outs: Vec<_> = orders.iter().map(|&n| ctx.stumpff(n, s)).collect();
    let tape = Tape::compile(&ctx, &outs, &[ss]).unwrap();
    let kernel = Kernel {
        kind: KernelKind::Xdot,
        inputs: vec![Arg { name: "x", len: 1 }],
        outputs: vec![Arg { name: "xdot", len: outs.len() }],
        tape,
    };
    let mk = ModelKernels {
        info: ocp_dsl::kernels::ModelInfo {
            name: "stumpff".into(),
            states: vec!["s".into()],
            inputs: vec![],
            params: vec![],
            param_defaults: vec![],
            input_bounds: vec![],
            dof: None,
            regressor_columns: vec![],
            kernels: vec![KernelKind::Xdot],
        },
        kernels: vec![kernel],
        omitted: vec![],
    };
    let mut args: Vec<f64> = vec![0.0, -0.0, 1e-300, -1e-20, 1e-8, 0.5, 0.999, 1.0, 3.99, 4.0, 5.99, 6.0, 24.0, 25.0];
    for n in 0..=70u32 {
        let t = ocp_cas::arc::stumpff_series_threshold(n);
        args.extend([t * (1.0 - 1e-15), t, t * (1.0 + 1e-15), -t, -t * (1.0 + 1e-15)]);
    }
    let mut x = 1e-6;
    while x < 1e8 {
        args.push(x);
        if x < 1e6 {
            args.push(-x);
        }
        x *= 1.37;
    }
    args.extend([f64::INFINITY, f64::NEG_INFINITY, -500_000.0, -2.1e6]);
    let src = emit_c(&mk, "stumpff");
    let points: Vec<Vec<f64>> = args.iter().map(|&a| vec![a]).collect();
    let got = compile_and_run("stumpff", &mk, &src, &[false], std::slice::from_ref(&points));
    let mut worst: f64 = 0.0;
    for (pt, &a) in args.iter().enumerate() {
        for (j, &n) in orders.iter().enumerate() {
            let want = ocp_cas::arc::stumpff(n, a);
            let c = got[0][pt][j];
            let ok = (want.is_nan() && c.is_nan()) || c == want || (c - want).abs() <= 1e-12 * want.abs();
            assert!(ok, "c_{n}({a:e}): C {c:e} vs {want:e}");
            if want.is_finite() && want != 0.0 {
                worst = worst.max(((c - want) / want).abs());
            }
        }
    }
    println!("stumpff: {} arguments x {} orders, worst relative difference {worst:.2e}", args.len(), orders.len());
}
