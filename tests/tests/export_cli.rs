//! `ocp export`: SymPy, JSON (to a file, with a structural `const` override), LaTeX and C
//! through the binary; errors exit with code 1 and a clear message, usage errors with 2.

mod common;

use common::{ocp, stderr, stdout};
use serde_json::Value;

#[test]
fn sympy_of_a_free_form_model() {
    let o = ocp(&["export", "models/pendulum.ocp", "--what", "dynamics", "--format", "sympy"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(out.contains("from sympy import *"), "{out}");
    assert!(out.contains("q = Symbol('q')"), "{out}");
    assert!(out.contains("xdot = Matrix([xdot_0, xdot_1])"), "{out}");
}

#[test]
fn json_to_a_file_with_a_const_override_and_a_parameter_default() {
    let path = std::env::temp_dir().join(format!("ocp_export_cli_{}.json", std::process::id()));
    let p = path.to_str().unwrap();
    let o = ocp(&[
        "export",
        "models/nlink_planar.ocp",
        "--p",
        "n=3,l=0.3",
        "--what",
        "mass",
        "--format",
        "json",
        "--out",
        p,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).is_empty(), "{}", stdout(&o));
    let v: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let _ = std::fs::remove_file(&path);
    assert_eq!(v["what"], "mass");
    assert_eq!(v["outputs"][0]["name"], "M");
    assert_eq!(v["outputs"][0]["shape"], serde_json::json!([3, 3]));
    assert_eq!(v["tape"]["outputs"].as_array().unwrap().len(), 9);
    let l = v["parameters"].as_array().unwrap().iter().find(|q| q["name"] == "l").unwrap();
    assert_eq!(l["default"], 0.3);
}

#[test]
fn latex_and_c() {
    let o = ocp(&["export", "models/continuum_joint.ocp", "--what", "gravity", "--format", "latex"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("\\begin{aligned}"));
    let o = ocp(&["export", "models/continuum_joint.ocp", "--what", "mass", "--format", "c"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert!(out.contains("void continuum_joint_mass_matrix(const double *q, const double *p, double *M)"), "{out}");
    assert!(out.contains("#define CONTINUUM_JOINT_DOF 2"), "{out}");
}

#[test]
fn errors_exit_with_code_1_and_rust_export_works() {
    let o = ocp(&["export", "models/pendulum.ocp", "--what", "mass", "--format", "sympy"]);
    assert_eq!(o.status.code(), Some(1));
    let err = stderr(&o);
    assert!(err.contains("error: model `pendulum` is free-form") && err.contains("mechanical"), "{err}");
    assert!(stdout(&o).is_empty());

    let o = ocp(&["export", "models/puma560.ocp", "--what", "regressor", "--format", "json"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("no adaptive parameters"), "{}", stderr(&o));

    let o = ocp(&["export", "models/pendulum.ocp", "--what", "dynamics", "--format", "json", "--p", "zz=1"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("zz"), "{}", stderr(&o));

    let o = ocp(&["export", "models/no_such_file.ocp", "--what", "dynamics", "--format", "json"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("no such file"), "{}", stderr(&o));

    let o = ocp(&["export", "models/pendulum.ocp", "--what", "dynamics", "--format", "rust"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stdout(&o).contains("pub fn xdot<R: Real>("), "{}", stdout(&o));

    let o = ocp(&["export", "models/pendulum.ocp", "--what", "speed", "--format", "json"]);
    assert_eq!(o.status.code(), Some(2), "usage error");
}
