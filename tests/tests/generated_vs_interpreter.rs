//! Every model in `models/`, compiled to Rust at build time, against the Tape interpreter of the
//! same kernels: 1e-12 relative in f64 (in practice bit for bit), and the f32 instantiation within
//! the documented tolerance. The assembled model (`CompiledModel`: forward dynamics by Cholesky,
//! A and B by the implicit-function theorem) is also checked against central differences.

use ocp_backends::interpreter::TapeKernels;
use ocp_backends::{CompiledModel, KernelKind, Kernels, Model, ModelError, ModelInfo};
use ocp_dsl::kernels::{KernelOptions, ModelKernels};

type Run64 = fn(KernelKind, &[&[f64]], &mut [&mut [f64]], &mut [f64]) -> Result<(), ModelError>;
type Run32 = fn(KernelKind, &[&[f32]], &mut [&mut [f32]], &mut [f32]) -> Result<(), ModelError>;

struct Case {
    module: &'static str,
    file: &'static str,
    consts: &'static [(&'static str, f64)],
    run64: Run64,
    run32: Option<Run32>,
    workspace_len: usize,
    info: fn() -> ModelInfo,
}

macro_rules! cases {
    ($($m:ident => $file:literal $(, $c:literal = $v:literal)*;)*) => {
        vec![$(Case {
            module: stringify!($m),
            file: $file,
            consts: &[$(($c, $v)),*],
            run64: ocp_models::$m::run::<f64>,
            run32: Some(ocp_models::$m::run::<f32>),
            workspace_len: ocp_models::$m::WORKSPACE_LEN,
            info: ocp_models::$m::info,
        }),*]
    };
}

fn cases() -> Vec<Case> {
    cases! {
        pendulum => "pendulum.ocp";
        pendulum_nogravity => "pendulum_nogravity.ocp";
        nlink_planar => "nlink_planar.ocp";
        nlink_planar_gplane => "nlink_planar_gplane.ocp";
        planar7 => "nlink_planar_gplane.ocp", "n" = 7.0;
        planar13 => "nlink_planar_gplane.ocp", "n" = 13.0;
        swingup3 => "swingup3.ocp";
        puma560 => "puma560.ocp";
        panda => "panda.ocp";
        arm7_impedance => "arm7_impedance.ocp";
        continuum_joint => "continuum_joint.ocp";
        grub => "grub.ocp";
    }
}

/// The orange arm is compiled without its regressor (see build.rs), and tested in f64 only: the
/// f32 instantiation of its 290k instructions would double the test's compile time.
fn orange_arm() -> Case {
    Case {
        module: "orange_arm",
        file: "orange_arm.ocp",
        consts: &[],
        run64: ocp_models::orange_arm::run::<f64>,
        run32: None,
        workspace_len: ocp_models::orange_arm::WORKSPACE_LEN,
        info: ocp_models::orange_arm::info,
    }
}

/// The three-joint continuum chain, also large, in f64 only.
fn continuum_chain3() -> Case {
    Case {
        module: "continuum_chain3",
        file: "continuum_chain3.ocp",
        consts: &[],
        run64: ocp_models::continuum_chain3::run::<f64>,
        run32: None,
        workspace_len: ocp_models::continuum_chain3::WORKSPACE_LEN,
        info: ocp_models::continuum_chain3::info,
    }
}

fn all_cases() -> Vec<Case> {
    let mut v = cases();
    v.push(orange_arm());
    v.push(continuum_chain3());
    v
}

fn interpreted(case: &Case) -> ModelKernels {
    let path = format!("{}/../models/{}", env!("CARGO_MANIFEST_DIR"), case.file);
    let src = std::fs::read_to_string(&path).unwrap();
    let consts: Vec<(String, f64)> = case.consts.iter().map(|(n, v)| (n.to_string(), *v)).collect();
    let mut program = ocp_dsl::check_source_with(&src, &consts).program.expect("valid model");
    let model = program.models[0].clone();
    let options = KernelOptions { regressor: case.module != "orange_arm", ..KernelOptions::default() };
    ocp_dsl::kernels::model_kernels(&mut program.ctx, &model, &options).unwrap()
}

/// A small deterministic generator (xorshift), values in [-1, 1).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// Random arguments for a kernel: states and inputs in [-1, 1], parameters at their defaults
/// scaled by a factor in [0.9, 1.1].
fn random_inputs(k: &ocp_dsl::kernels::Kernel, defaults: &[f64], rng: &mut Rng) -> Vec<Vec<f64>> {
    k.inputs
        .iter()
        .map(|a| {
            (0..a.len)
                .map(|i| if a.name == "p" { defaults[i] * (1.0 + 0.1 * rng.next()) } else { rng.next() })
                .collect()
        })
        .collect()
}

#[test]
fn every_model_file_is_compiled_by_the_build_script() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../models");
    let build = std::fs::read_to_string(format!("{dir}/build.rs")).unwrap();
    let listed: Vec<&str> = all_cases().iter().map(|c| c.file).collect();
    for entry in std::fs::read_dir(dir).unwrap() {
        let name = entry.unwrap().file_name().into_string().unwrap();
        if name.ends_with(".ocp") {
            assert!(build.contains(&format!("\"{name}\"")), "{name} is not compiled by models/build.rs");
            assert!(listed.contains(&name.as_str()), "{name} is not in this test's list");
        }
    }
}

#[test]
fn generated_kernels_match_the_interpreter() {
    let mut report = Vec::new();
    for case in all_cases() {
        let reference = interpreted(&case);
        let info = (case.info)();
        let kinds: Vec<KernelKind> = reference.kernels.iter().map(|k| k.kind).collect();
        assert_eq!(info.kernels, kinds, "{}: kernel lists differ", case.module);
        assert_eq!(info.param_defaults, reference.info.param_defaults, "{}", case.module);
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
        let mut w64 = vec![0.0f64; case.workspace_len];
        let mut w32 = vec![0.0f32; case.workspace_len];
        for k in &reference.kernels {
            let mut ws = k.tape.workspace();
            let (mut worst64, mut worst32) = (0.0f64, 0.0f64);
            for _ in 0..20 {
                let ins = random_inputs(k, &reference.info.param_defaults, &mut rng);
                let flat: Vec<f64> = ins.iter().flatten().copied().collect();
                let mut want = vec![0.0; k.tape.n_outputs()];
                k.tape.eval(&flat, &mut want, &mut ws).unwrap();

                let mut outs: Vec<Vec<f64>> = k.outputs.iter().map(|a| vec![0.0; a.len]).collect();
                let in_refs: Vec<&[f64]> = ins.iter().map(|v| v.as_slice()).collect();
                let mut out_refs: Vec<&mut [f64]> = outs.iter_mut().map(|v| v.as_mut_slice()).collect();
                (case.run64)(k.kind, &in_refs, &mut out_refs, &mut w64).unwrap();
                let got: Vec<f64> = outs.into_iter().flatten().collect();

                let ins32: Vec<Vec<f32>> = ins.iter().map(|v| v.iter().map(|&x| x as f32).collect()).collect();
                let mut outs32: Vec<Vec<f32>> = k.outputs.iter().map(|a| vec![0.0; a.len]).collect();
                let in_refs32: Vec<&[f32]> = ins32.iter().map(|v| v.as_slice()).collect();
                let mut out_refs32: Vec<&mut [f32]> = outs32.iter_mut().map(|v| v.as_mut_slice()).collect();
                if let Some(run32) = case.run32 {
                    run32(k.kind, &in_refs32, &mut out_refs32, &mut w32).unwrap();
                }
                let got32: Vec<f32> = outs32.into_iter().flatten().collect();

                // f32 errors are measured against the largest output of the kernel (entries that
                // cancel to ~0 carry the rounding of the large terms they came from).
                let scale = want.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300);
                for ((&g, &g32), &r) in got.iter().zip(&got32).zip(&want) {
                    let rel = (g - r).abs() / r.abs().max(1e-300);
                    // Written so that a NaN on one side fails (`NaN > x` is false); NaN on both
                    // sides is the same value.
                    let same = g == r || (g.is_nan() && r.is_nan()) || (g - r).abs() <= 1e-12 * r.abs();
                    if !same {
                        panic!("{} {}: generated {g} vs interpreted {r}", case.module, k.kind.name());
                    }
                    worst64 = worst64.max(if g == r { 0.0 } else { rel });
                    if case.run32.is_some() {
                        worst32 = worst32.max((f64::from(g32) - r).abs() / scale);
                    }
                }
            }
            report.push(format!("{:>20} {:>15}: f64 {worst64:.1e}, f32 {worst32:.1e}", case.module, k.kind.name()));
            assert!(worst32 < F32_TOLERANCE, "{} {}: f32 error {worst32:e}", case.module, k.kind.name());
        }
    }
    eprintln!("max relative error (f64) and error relative to the largest output (f32):\n{}", report.join("\n"));
}

/// The f32 instantiation's documented tolerance: error relative to the kernel's largest output.
/// The measured worst case is printed by the test (`--nocapture`): below 1e-6 on every kernel
/// of every model (states and inputs in [-1, 1]); near the straight configuration the continuum
/// joint's closed form stays accurate because the Stumpff functions switch to their series.
const F32_TOLERANCE: f64 = 1e-5;

#[test]
fn assembled_models_agree_and_match_finite_differences() {
    for case in all_cases() {
        let reference = interpreted(&case);
        let interp = CompiledModel::new(TapeKernels::new(reference.clone()));
        let compiled =
            CompiledModel::new(GeneratedKernels { run: case.run64, info: (case.info)(), len: case.workspace_len });
        let info = interp.info().clone();
        let (nx, nu) = (info.nx(), info.nu());
        let (mut wi, mut wc) = (interp.workspace(), compiled.workspace());
        let mut rng = Rng(42);
        for _ in 0..5 {
            let x: Vec<f64> = (0..nx).map(|_| rng.next()).collect();
            let u: Vec<f64> = (0..nu).map(|_| rng.next()).collect();
            let p = info.param_defaults.clone();
            let (mut fi, mut ai, mut bi) = (vec![0.0; nx], vec![0.0; nx * nx], vec![0.0; nx * nu]);
            let (mut fc, mut ac, mut bc) = (vec![0.0; nx], vec![0.0; nx * nx], vec![0.0; nx * nu]);
            interp.jacobians(&x, &u, &p, &mut fi, &mut ai, &mut bi, &mut wi).unwrap();
            compiled.jacobians(&x, &u, &p, &mut fc, &mut ac, &mut bc, &mut wc).unwrap();
            for (g, r) in fc.iter().chain(&ac).chain(&bc).zip(fi.iter().chain(&ai).chain(&bi)) {
                assert!((g - r).abs() <= 1e-12 * r.abs().max(1.0), "{}: {g} vs {r}", case.module);
            }
            // Central differences of ẋ (step 1e-6): A and B to 1e-6 of their scale.
            let scale = ai.iter().chain(&bi).fold(1.0f64, |m, v| m.max(v.abs()));
            let h = 1e-6;
            for j in 0..nx + nu {
                let mut xp = x.clone();
                let mut up = u.clone();
                let mut xm = x.clone();
                let mut um = u.clone();
                if j < nx {
                    xp[j] += h;
                    xm[j] -= h;
                } else {
                    up[j - nx] += h;
                    um[j - nx] -= h;
                }
                let (mut fp, mut fm) = (vec![0.0; nx], vec![0.0; nx]);
                interp.xdot(&xp, &up, &p, &mut fp, &mut wi).unwrap();
                interp.xdot(&xm, &um, &p, &mut fm, &mut wi).unwrap();
                for i in 0..nx {
                    let fd = (fp[i] - fm[i]) / (2.0 * h);
                    let an = if j < nx { ai[i * nx + j] } else { bi[i * nu + j - nx] };
                    assert!((fd - an).abs() <= 1e-6 * scale, "{} d xdot[{i}]/d arg {j}: {an} vs FD {fd}", case.module);
                }
            }
        }
    }
}

/// Generated kernels behind a function pointer, so one test loop covers every module.
struct GeneratedKernels {
    run: Run64,
    info: ModelInfo,
    len: usize,
}

impl Kernels for GeneratedKernels {
    type Workspace = Vec<f64>;
    fn info(&self) -> ModelInfo {
        self.info.clone()
    }
    fn workspace(&self) -> Vec<f64> {
        vec![0.0; self.len]
    }
    fn run(&self, kind: KernelKind, i: &[&[f64]], o: &mut [&mut [f64]], ws: &mut Vec<f64>) -> Result<(), ModelError> {
        (self.run)(kind, i, o, ws)
    }
}
