//! WGSL emission: every model's kernels validate with naga (the WGSL front end of wgpu), the
//! pendulum's text is snapshotted, constants at and beyond the `f32` range are handled, and a
//! split kernel validates. Numeric GPU-vs-CPU checks (e.g. on lavapipe) belong to the GPU
//! rollout, which runs the shaders.

use ocp_cas::{Context, Tape};
use ocp_codegen::wgsl::{emit_wgsl, emit_wgsl_test_shader, f32_constant, WgslError, WgslModule, WgslOptions};
use ocp_dsl::kernels::{model_kernels, Arg, Kernel, KernelKind, KernelOptions, ModelKernels};
use std::path::PathBuf;
use std::time::Instant;

fn models_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../models")
}

/// Models whose kernels take seconds to derive; each has its own test with reduced kernels.
const HEAVY: [&str; 2] = ["orange_arm.ocp", "continuum_chain3.ocp"];

fn validate(src: &str) -> Result<(), String> {
    let t = Instant::now();
    let module = naga::front::wgsl::parse_str(src).map_err(|e| e.emit_to_string(src))?;
    let t1 = t.elapsed();
    naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::all())
        .validate(&module)
        .map_err(|e| format!("{e:?}"))?;
    if src.len() > 1_000_000 {
        println!("parse {:.2?} validate {:.2?} of {} bytes", t1, t.elapsed() - t1, src.len());
    }
    Ok(())
}

fn kernels_of(src: &str, consts: &[(String, f64)], opts: &KernelOptions) -> Vec<ModelKernels> {
    let checked = ocp_dsl::check_source_with(src, consts);
    let mut prog = checked.program.expect("the model file checks");
    let models = prog.models.clone();
    models.iter().map(|m| model_kernels(&mut prog.ctx, m, opts).expect("kernels build")).collect()
}

/// Emits the default kernels and a test shader of every emitted kernel, and validates them all.
fn check_model(label: &str, mk: &ModelKernels, options: &WgslOptions) -> WgslModule {
    let t = Instant::now();
    let module = emit_wgsl(mk, options).unwrap_or_else(|e| panic!("{label}: {e}"));
    assert!(!module.functions.is_empty(), "{label}: nothing emitted");
    if let Err(e) = validate(&module.source) {
        panic!("{label}: invalid WGSL: {e}");
    }
    if mk.info.dof.is_some() && options.kinds.is_none() {
        assert!(module.function(KernelKind::Xdot).is_some(), "{label}: no assembled xdot");
    }
    // A test shader of the cheapest kernel (the rollout's xdot where it is small).
    let kind = module
        .functions
        .iter()
        .min_by_key(|f| {
            let k =
                if mk.info.dof.is_some() && f.kind == KernelKind::Xdot { KernelKind::DynamicsTerms } else { f.kind };
            mk.kernel(k).map_or(0, |k| k.tape.ops().len())
        })
        .map(|f| f.kind)
        .unwrap_or(KernelKind::Xdot);
    let (shader, ni, no) = emit_wgsl_test_shader(mk, kind, options).unwrap_or_else(|e| panic!("{label}: {e}"));
    if let Err(e) = validate(&shader) {
        panic!("{label}: invalid test shader of `{}`: {e}", kind.name());
    }
    assert!(no > 0 && (ni > 0 || mk.nx() == 0));
    let parts: Vec<String> =
        module.functions.iter().map(|f| format!("{} ({} parts, work {})", f.name, f.parts, f.work_len)).collect();
    println!("{label}: {} bytes of WGSL, {:.2?}: {}", module.source.len(), t.elapsed(), parts.join(", "));
    module
}

#[test]
fn every_light_model_validates() {
    let mut files: Vec<PathBuf> = std::fs::read_dir(models_dir())
        .expect("models directory")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "ocp"))
        .collect();
    files.sort();
    assert!(files.len() >= 10, "found only {} model files", files.len());
    for path in &files {
        let file = path.file_name().and_then(|f| f.to_str()).unwrap_or_default().to_string();
        if HEAVY.contains(&file.as_str()) {
            continue;
        }
        let src = std::fs::read_to_string(path).expect("readable model file");
        let mut variants: Vec<(String, Vec<(String, f64)>)> = vec![(file.clone(), vec![])];
        if file == "nlink_planar.ocp" {
            variants.push((format!("{file} (n = 7)"), vec![("n".into(), 7.0)]));
        }
        for (label, consts) in variants {
            for mk in kernels_of(&src, &consts, &KernelOptions::default()) {
                let label = format!("{label} / {}", mk.info.name);
                check_model(&label, &mk, &WgslOptions::default());
                // Every kernel the model has, Jacobian terms and regressor included.
                let all: Vec<KernelKind> = mk.kernels.iter().map(|k| k.kind).collect();
                let opts = WgslOptions { kinds: Some(all), ..Default::default() };
                let module = emit_wgsl(&mk, &opts).unwrap_or_else(|e| panic!("{label}: {e}"));
                if let Err(e) = validate(&module.source) {
                    panic!("{label} (all kernels): invalid WGSL: {e}");
                }
            }
        }
    }
}

/// The continuum models (recursive closed forms, about 10k instructions per kernel): every
/// default kernel emitted unsplit and validated with naga (so the shader's function memory is
/// its argument arrays alone, within the 8 KB that Tint allows), then again cut into parts of at
/// most 2 000 instructions, the split path with its work array, validated too.
fn heavy(file: &str) {
    let src = std::fs::read_to_string(models_dir().join(file)).expect("readable model file");
    let t = Instant::now();
    let opts = KernelOptions { jacobians: false, regressor: false, ..Default::default() };
    let models = kernels_of(&src, &[], &opts);
    println!("{file}: kernels derived in {:.2?}", t.elapsed());
    for mk in models {
        let label = format!("{file} / {}", mk.info.name);
        for max_ops in [WgslOptions::default().max_ops_per_function, 2000] {
            let options = WgslOptions { max_ops_per_function: max_ops, ..Default::default() };
            let t = Instant::now();
            let module = check_model(&format!("{label}, parts of {max_ops}"), &mk, &options);
            let parts: Vec<String> = module
                .functions
                .iter()
                .map(|f| format!("{} ({} parts, work {})", f.name, f.parts, f.work_len))
                .collect();
            println!(
                "{label}: {} bytes of WGSL, validated in {:.2?}: {}",
                module.source.len(),
                t.elapsed(),
                parts.join(", ")
            );
            assert!(module.function(KernelKind::Xdot).is_some());
            for kind in [KernelKind::Coriolis, KernelKind::DynamicsTerms, KernelKind::MassMatrix, KernelKind::Gravity] {
                let f = module.function(kind).expect("emitted");
                let ops = mk.kernel(kind).unwrap().tape.ops().len();
                assert_eq!(f.parts, ops.div_ceil(max_ops).max(1), "{label}: {}", f.name);
                assert_eq!(f.parts > 1, f.work_len > 0, "{label}: {}", f.name);
                if max_ops == WgslOptions::default().max_ops_per_function {
                    assert_eq!(f.parts, 1, "{label}: {} should not need splitting", f.name);
                }
            }
            if max_ops == 2000 {
                assert!(module.function(KernelKind::Coriolis).unwrap().parts > 1, "{label}: coriolis should be split");
            }
        }
    }
}

#[test]
fn orange_arm_validates_with_split_kernels() {
    heavy("orange_arm.ocp");
}

#[test]
fn continuum_chain3_validates_with_split_kernels() {
    heavy("continuum_chain3.ocp");
}

fn pendulum() -> ModelKernels {
    let src = std::fs::read_to_string(models_dir().join("pendulum.ocp")).expect("pendulum.ocp");
    kernels_of(&src, &[], &KernelOptions::default()).remove(0)
}

#[test]
fn pendulum_snapshot() {
    let mk = pendulum();
    let module = emit_wgsl(&mk, &WgslOptions::default()).unwrap();
    validate(&module.source).unwrap();
    insta::assert_snapshot!("pendulum_wgsl", module.source);
    let (shader, ni, no) = emit_wgsl_test_shader(&mk, KernelKind::Xdot, &WgslOptions::default()).unwrap();
    validate(&shader).unwrap();
    assert_eq!((ni, no), (2 + 1 + 4, 2));
    insta::assert_snapshot!("pendulum_xdot_test_shader", shader);
}

/// A hand-made one-kernel model `xdot(x) = [f_0(x), f_1(x), …]`.
fn tiny_model(
    ctx: &mut Context,
    build: impl FnOnce(&mut Context, &[ocp_cas::ExprId]) -> Vec<ocp_cas::ExprId>,
) -> ModelKernels {
    let xs: Vec<ocp_cas::ExprId> = (0..2).map(|i| ctx.symbol(&format!("x{i}"))).collect();
    let syms: Vec<ocp_cas::SymId> = xs.iter().map(|&x| ctx.as_sym(x).unwrap()).collect();
    let outs = build(ctx, &xs);
    let n = outs.len();
    let tape = Tape::compile(ctx, &outs, &syms).unwrap();
    ModelKernels {
        info: ocp_dsl::kernels::ModelInfo {
            name: "tiny".into(),
            states: (0..n).map(|i| format!("s{i}")).collect(),
            inputs: vec![],
            params: vec![],
            param_defaults: vec![],
            input_bounds: vec![],
            dof: None,
            regressor_columns: vec![],
            kernels: vec![KernelKind::Xdot],
        },
        kernels: vec![Kernel {
            kind: KernelKind::Xdot,
            inputs: vec![Arg { name: "x", len: 2 }, Arg { name: "u", len: 0 }, Arg { name: "p", len: 0 }],
            outputs: vec![Arg { name: "xdot", len: n }],
            tape,
        }],
        omitted: vec![],
    }
}

#[test]
fn constants_beyond_the_f32_range() {
    // Literals.
    assert_eq!(f32_constant(1.5, false).as_deref(), Some("1.5f"));
    assert_eq!(f32_constant(-2.0, false).as_deref(), Some("(-2.0f)"));
    assert_eq!(f32_constant(0.1, false).as_deref(), Some("0.1f"));
    assert_eq!(f32_constant(1e-300, false).as_deref(), Some("0.0f"));
    assert_eq!(f32_constant(-1e-300, false).as_deref(), Some("(-0.0f)"));
    assert_eq!(f32_constant(-0.0, false).as_deref(), Some("(-0.0f)"));
    assert_eq!(f32_constant(1e300, false), None);
    assert_eq!(f32_constant(1e300, true).as_deref(), Some("ocp_f32_bits(0x7f800000u)"));
    assert_eq!(f32_constant(-1e300, true).as_deref(), Some("ocp_f32_bits(0xff800000u)"));
    assert_eq!(f32_constant(f64::INFINITY, false).as_deref(), Some("ocp_f32_bits(0x7f800000u)"));
    assert_eq!(f32_constant(f64::NAN, false).as_deref(), Some("ocp_f32_bits(0x7fc00000u)"));
    assert_eq!(f32_constant(f64::from(f32::MAX), false).as_deref(), Some("3.4028235e38f"));
    assert_eq!(f32_constant(1e-40, false).as_deref(), Some("1e-40f"));
    // Every literal reads back as the f32 nearest to the constant.
    for x in [0.1, 1.0 / 3.0, 9.81, 1e-7, 6.02214076e23, 1e38, -123.456, 1e-45, 7e-46] {
        let t = f32_constant(x, false).unwrap();
        let digits = t.trim_start_matches("(-").trim_start_matches('(').trim_end_matches(')').trim_end_matches('f');
        let back: f32 = digits.parse().unwrap();
        assert_eq!(back.to_bits(), (x as f32).abs().to_bits(), "{x} -> {t}");
    }
    // All of them in a shader.
    let mut src = String::from(ocp_codegen::wgsl::F32_BITS_HELPER);
    src.push_str("fn f() -> f32 {\n    var s = 0.0f;\n");
    for x in [1.5, -2.0, 1e-300, -0.0, 1e300, -1e300, f64::NAN, f64::INFINITY, f64::from(f32::MAX), 1e-40] {
        let t = f32_constant(x, true).unwrap();
        src.push_str(&format!("    s = s + s * {t};\n    s = s - {t};\n"));
    }
    src.push_str("    return s;\n}\n");
    validate(&src).unwrap_or_else(|e| panic!("{e}\n{src}"));

    // Through a kernel: tiny constants are fine, huge ones are an error unless allowed.
    let mut ctx = Context::new();
    let mk = tiny_model(&mut ctx, |c, x| {
        let tiny = c.float(1e-300);
        let a = c.mul2(tiny, x[0]);
        let b = c.float(-2.5);
        let bb = c.mul2(b, x[1]);
        vec![a, bb]
    });
    let m = emit_wgsl(&mk, &WgslOptions::default()).unwrap();
    validate(&m.source).unwrap();
    assert!(m.source.contains("0.0f * x[0]") || m.source.contains("x[0] * 0.0f"), "{}", m.source);
    let mut ctx = Context::new();
    let mk = tiny_model(&mut ctx, |c, x| {
        let huge = c.float(1e300);
        vec![c.mul2(huge, x[0])]
    });
    match emit_wgsl(&mk, &WgslOptions::default()) {
        Err(WgslError::ConstantOverflow { kernel: KernelKind::Xdot, value }) => assert_eq!(value, 1e300),
        other => panic!("expected an overflow error, got {other:?}"),
    }
    let m = emit_wgsl(&mk, &WgslOptions { allow_overflow: true, ..Default::default() }).unwrap();
    validate(&m.source).unwrap();
    assert!(m.source.contains("ocp_f32_bits(0x7f800000u)"));
}

#[test]
fn every_operation_and_helper_validates() {
    use ocp_cas::{CmpOp, Fn1};
    let mut ctx = Context::new();
    let mk = tiny_model(&mut ctx, |c, x| {
        let (a, b) = (x[0], x[1]);
        let mut v = Vec::new();
        for f in Fn1::ALL {
            v.push(c.fn1(f, a));
        }
        v.push(c.atan2(a, b));
        v.push(c.min(a, b));
        v.push(c.max(a, b));
        for n in [0, 1, 2, 3, 4, 7] {
            v.push(c.stumpff(n, a));
        }
        for k in [-7, -3, -1, 2, 3, 5, 13] {
            v.push(c.powi(a, k));
        }
        let half = c.rational(1, 2);
        v.push(c.pow(a, half));
        let third = c.rational(1, 3);
        v.push(c.pow(a, third));
        v.push(c.pow(a, b));
        let cond = c.cmp(CmpOp::Lt, a, b);
        v.push(cond);
        let le = c.cmp(CmpOp::Ge, a, b);
        let ne = c.cmp(CmpOp::Ne, a, b);
        v.push(c.select(le, a, b));
        v.push(c.select(ne, b, a));
        let s = c.add2(a, b);
        let d = c.sqrt(s);
        let r = c.powi(d, -1);
        v.push(r);
        // An operation on a constant alone, whose folding would overflow f32.
        let big = c.float(200.0);
        v.push(c.fn1(Fn1::Exp, big));
        let big2 = c.float(3e38);
        v.push(c.mul2(big2, big2));
        v
    });
    let m = emit_wgsl(&mk, &WgslOptions { allow_overflow: true, ..Default::default() }).unwrap();
    validate(&m.source).unwrap_or_else(|e| panic!("{e}\n{}", m.source));
    for helper in ["fn ocp_stumpff(", "fn ocp_sign(", "fn ocp_min(", "fn ocp_max(", "fn ocp_powi(", "fn ocp_pow("] {
        assert_eq!(m.source.matches(helper).count(), 1, "{helper}\n{}", m.source);
    }
    // Helpers are only emitted when used.
    let mut ctx = Context::new();
    let mk = tiny_model(&mut ctx, |c, x| vec![c.mul2(x[0], x[1])]);
    let m = emit_wgsl(&mk, &WgslOptions::default()).unwrap();
    validate(&m.source).unwrap();
    assert!(!m.source.contains("fn ocp_"), "{}", m.source);
}

#[test]
fn split_kernels_validate() {
    // The planar 7-link arm (gravity in the plane, so g is not zero) with tiny parts, so that every
    // kernel is split.
    let src = std::fs::read_to_string(models_dir().join("nlink_planar_gplane.ocp")).expect("nlink_planar_gplane.ocp");
    let mk = kernels_of(&src, &[("n".into(), 7.0)], &KernelOptions::default()).remove(0);
    for max_ops in [1, 37, 200] {
        let opts = WgslOptions { max_ops_per_function: max_ops, prefix: "arm_".into(), ..Default::default() };
        let module = check_model(&format!("nlink_planar n = 7, parts of {max_ops}"), &mk, &opts);
        for f in &module.functions {
            if f.kind == KernelKind::Xdot {
                continue;
            }
            let ops = mk.kernel(f.kind).unwrap().tape.ops().len();
            assert_eq!(f.parts, ops.div_ceil(max_ops).max(1), "{}", f.name);
            assert!(f.name.starts_with("arm_"));
            if f.parts > 1 {
                assert!(f.work_len > 0 && f.work_len < ops, "{}: work {}", f.name, f.work_len);
            }
        }
    }
}

#[test]
fn bad_requests_are_errors() {
    let mut ctx = Context::new();
    let mk = tiny_model(&mut ctx, |c, x| vec![c.stumpff(65, x[0])]);
    assert!(matches!(emit_wgsl(&mk, &WgslOptions::default()), Err(WgslError::StumpffOrder { n: 65, .. })));
    let mk = pendulum();
    let opts = WgslOptions { kinds: Some(vec![KernelKind::MassMatrix]), ..Default::default() };
    assert_eq!(emit_wgsl(&mk, &opts), Err(WgslError::MissingKernel(KernelKind::MassMatrix)));
    let opts = WgslOptions { prefix: "9x".into(), ..Default::default() };
    assert!(matches!(emit_wgsl(&mk, &opts), Err(WgslError::BadPrefix(_))));
    assert!(emit_wgsl_test_shader(&mk, KernelKind::Regressor, &WgslOptions::default()).is_err());
}
