//! The Rust emitter's layout: generated files pass `rustfmt --check` with rustfmt's defaults,
//! split and unsplit. (Numerical agreement with the interpreter is tested in `ocp-models`, which
//! compiles every model.)

mod common;
use common::assert_rustfmt_clean;
use ocp_codegen::rust::{emit_model, emit_model_with_parts, part_crates_of, PartCrates, RustOptions};
use ocp_dsl::kernels::{model_kernels, KernelOptions, ModelKernels};

fn kernels(file: &str, consts: &[(&str, f64)]) -> ModelKernels {
    let path = format!("{}/../models/{file}", env!("CARGO_MANIFEST_DIR"));
    let src = std::fs::read_to_string(path).unwrap();
    let consts: Vec<(String, f64)> = consts.iter().map(|(n, v)| (n.to_string(), *v)).collect();
    let mut program = ocp_dsl::check_source_with(&src, &consts).program.unwrap();
    let model = program.models[0].clone();
    model_kernels(&mut program.ctx, &model, &KernelOptions::default()).unwrap()
}

fn emit(file: &str, consts: &[(&str, f64)], chunk_ops: usize) -> String {
    emit_model(&kernels(file, consts), &RustOptions { chunk_ops, ..Default::default() })
}

#[test]
fn part_crates_hold_every_part_once_and_are_rustfmt_clean() {
    let k = kernels("puma560.ocp", &[]);
    let options = |max_ops| RustOptions {
        chunk_ops: 37,
        part_crates: Some(PartCrates { prefix: "puma_parts".into(), max_ops }),
        ..Default::default()
    };
    // Parts that fit in one crate stay with the model: the same text as without part crates.
    let whole = emit_model_with_parts(&k, &options(usize::MAX));
    assert!(whole.part_crates.is_empty());
    assert_eq!(whole.model, emit_model(&k, &RustOptions { chunk_ops: 37, ..Default::default() }));
    assert!(part_crates_of(&whole.model).is_empty());

    let split = emit_model_with_parts(&k, &options(2000));
    let names: Vec<String> = split.part_crates.iter().map(|c| c.name.clone()).collect();
    assert!(names.len() >= 2, "{names:?}");
    assert_eq!(part_crates_of(&split.model), names);
    assert!(!split.model.contains("_part0<R: Real>("), "parts left in the model");
    assert!(split.model.contains("if R::IS_F64 {") && split.model.contains("for l in 0..R::WIDTH {"));
    for c in &split.part_crates {
        assert!(split.model.contains(&format!("::{}::", c.name)), "{} is not called", c.name);
        assert!(c.source.contains("type R = f64;") && !c.source.contains("<R: Real>"), "{}: not f64", c.name);
        assert_rustfmt_clean(&c.name, &c.source);
    }
    assert_rustfmt_clean("the model with part crates", &split.model);
    // Every part of the model without part crates is defined in exactly one part crate.
    let all: String = split.part_crates.iter().map(|c| c.source.as_str()).collect();
    for line in whole.model.lines().filter(|l| l.trim_start().starts_with("pub(super) fn ")) {
        let head = line.trim_start().trim_start_matches("pub(super) ").split('<').next().unwrap().to_string();
        assert_eq!(all.matches(&format!("\n    {head}(")).count(), 1, "{head}");
    }
}

#[test]
fn generated_rust_is_rustfmt_clean() {
    type Case<'a> = (&'a str, &'a [(&'a str, f64)], usize);
    let cases: [Case; 7] = [
        ("pendulum.ocp", &[], 2000),
        ("nlink_planar.ocp", &[("n", 4.0)], 2000),
        ("nlink_planar_gplane.ocp", &[("n", 13.0)], 2000),
        ("puma560.ocp", &[], 2000),
        ("puma560.ocp", &[], 37),
        ("continuum_joint.ocp", &[], 500),
        ("arm7_impedance.ocp", &[], 2000),
    ];
    for (file, consts, chunk) in cases.iter() {
        let code = emit(file, consts, *chunk);
        if *chunk < 100 {
            assert!(code.contains("_part1<R: Real>("), "{file}: expected split kernels");
        }
        assert_rustfmt_clean(&format!("{file} (chunk {chunk})"), &code);
    }
}

/// The stage and terminal functions of the generated cost module of `src`'s first problem.
fn cost_functions(src: &str) -> String {
    let program = ocp_dsl::check_source(src).program.unwrap();
    let code = ocp_codegen::cost::emit_cost_modules(&program, 0, &RustOptions::default());
    let from = code.find("pub fn stage<").expect("a stage function");
    let to = code[from..].find("pub fn stage_of").map_or(code.len(), |i| from + i);
    code[from..to].to_string()
}

#[test]
fn wrapped_angles_are_emitted_as_a_reduction_not_three_transcendentals() {
    let path = format!("{}/../models/swingup3.ocp", env!("CARGO_MANIFEST_DIR"));
    let src = std::fs::read_to_string(path).unwrap();
    let f = cost_functions(&src);
    // three wrapped errors in the stage cost and three in the terminal cost
    assert_eq!(f.matches("rt::wrap_angle(").count(), 6, "{f}");
    assert!(!f.contains(".atan2(") && !f.contains(".sin()") && !f.contains(".cos()"), "{f}");
    // a sine that is also read elsewhere stays, and so does an atan2 of other arguments
    let shared = src.replace(
        "minimize quad(e, [3, 2, 1]) + 1e-4*|tau|^2",
        "minimize quad(e, [3, 2, 1]) + 1e-4*|tau|^2 + sin(d[0]) + atan2(sin(d[1]), cos(d[2]))",
    );
    assert_ne!(shared, src);
    let f = cost_functions(&shared);
    assert_eq!(f.matches("rt::wrap_angle(").count(), 6, "{f}");
    assert_eq!(f.matches(".atan2(").count(), 1, "{f}");
    assert!(f.contains(".sin()"), "{f}");
}
