//! `ocp eval --regressor` (issue #4): the binary's regressor `f = Y a + f₀` of a continuum joint
//! with adaptive m, h, r against the independent reference `Y_base_cols_mh2_mr2_mh` of
//! `shared/refs/continuum_single.json`, `Y a + f₀ = f` for a continuum joint and a DH chain, the
//! plain table, and error cases (exit code 1, no panic). Every command runs in the workspace root.
//!
//! The reference folder is `<workspace>/../shared/refs`, or `$OCP_REFS_DIR` when set.

mod common;

use common::{ocp, reference, stderr, stdout};
use serde_json::Value;

const CONTINUUM: &str = "tests/fixtures/robots/continuum_adaptive.ocp";

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array().unwrap_or_else(|| panic!("not an array: {v}")).iter().map(|x| x.as_f64().expect("number")).collect()
}

fn rows(v: &Value) -> Vec<Vec<f64>> {
    v.as_array().unwrap_or_else(|| panic!("not an array of rows: {v}")).iter().map(numbers).collect()
}

fn strings(v: &Value) -> Vec<String> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(|x| x.as_str().expect("string").to_string())
        .collect()
}

fn list(v: &[f64]) -> String {
    v.iter().map(|x| format!("{x:?}")).collect::<Vec<_>>().join(",")
}

fn eval_json(args: &[&str]) -> Value {
    let o = ocp(args);
    assert_eq!(o.status.code(), Some(0), "ocp {args:?} failed:\n{}", stderr(&o));
    let text = stdout(&o);
    serde_json::from_str(text.trim()).unwrap_or_else(|e| panic!("stdout is not one JSON value ({e}):\n{text}"))
}

/// Runs `ocp` expecting exit code 1 with an `error:` line (and no panic); returns stderr.
fn fails(args: &[&str]) -> String {
    let o = ocp(args);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "ocp {args:?}: expected exit 1\nstdout:\n{}\nstderr:\n{err}", stdout(&o));
    assert!(err.contains("error:") && !err.contains("panicked"), "ocp {args:?}: stderr:\n{err}");
    err
}

/// max_i |Σ_j Y_ij a_j + known_i − f_i| / (1 + |f_i|).
fn linear_residual(v: &Value) -> f64 {
    let (y, a, known, f) = (rows(&v["Y"]), numbers(&v["Y_a"]), numbers(&v["Y_known"]), numbers(&v["f"]));
    assert_eq!(y.len(), f.len(), "Y has {} rows for {} dof", y.len(), f.len());
    assert_eq!(known.len(), f.len());
    (0..f.len())
        .map(|i| {
            assert_eq!(y[i].len(), a.len(), "row {i} of Y has {} entries for {} columns", y[i].len(), a.len());
            let ya: f64 = y[i].iter().zip(&a).map(|(y, a)| y * a).sum();
            (ya + known[i] - f[i]).abs() / (1.0 + f[i].abs())
        })
        .fold(0.0, f64::max)
}

#[test]
fn continuum_regressor_matches_reference_columns() {
    let r = reference("continuum_single");
    let states = r["states"].as_array().expect("`states` array");
    assert!(!states.is_empty());
    let (mut worst_y, mut worst_lin, mut worst_f) = (0.0f64, 0.0f64, 0.0f64);
    for (i, s) in states.iter().enumerate() {
        let (q, qd) = (numbers(&s["q"]), numbers(&s["qd"]));
        let (qd_ref, qdd_ref) = (numbers(&s["qd_ref"]), numbers(&s["qdd_ref"]));
        let (q_s, qd_s, qr_s, qrr_s) = (list(&q), list(&qd), list(&qd_ref), list(&qdd_ref));
        let v = eval_json(&[
            "eval",
            CONTINUUM,
            "--q",
            &q_s,
            "--qd",
            &qd_s,
            "--regressor",
            "--qd-ref",
            &qr_s,
            "--qdd-ref",
            &qrr_s,
            "--json",
        ]);
        let columns = strings(&v["Y_columns"]);
        let y = rows(&v["Y"]);
        let a = numbers(&v["Y_a"]);
        let col = |name: &str| {
            columns
                .iter()
                .position(|c| c == name)
                .unwrap_or_else(|| panic!("state {i}: no column {name} in {columns:?}"))
        };
        // The reference's columns, in its order m h², m r², m h.
        let want = rows(&s["Y_base_cols_mh2_mr2_mh"]);
        for (j, name) in ["m*h^2", "m*r^2", "m*h"].iter().enumerate() {
            let k = col(name);
            for (row, want_row) in y.iter().zip(&want) {
                let e = (row[k] - want_row[j]).abs() / (1.0 + want_row[j].abs());
                assert!(e <= 1e-9, "state {i} (q = {q_s}): Y[{name}] = {} vs reference {}: {e:e}", row[k], want_row[j]);
                worst_y = worst_y.max(e);
            }
        }
        // The column values are the monomials at the model's defaults.
        let (m, h, rr, ks, kd) = (1.2, 0.25, 0.1, 5.0, 0.5);
        for (name, val) in
            [("m*h^2", m * h * h), ("m*r^2", m * rr * rr), ("m*h", m * h), ("k_spring", ks), ("k_damp", kd)]
        {
            let got = a[col(name)];
            assert!((got - val).abs() <= 1e-15 * (1.0 + val), "state {i}: a[{name}] = {got}, expected {val}");
        }
        let lin = linear_residual(&v);
        assert!(lin <= 1e-12, "state {i}: |Y a + known − f| / (1 + |f|) = {lin:e}\n{v}");
        worst_lin = worst_lin.max(lin);
        // The eval's f includes the spring and damper; the reference's does not.
        let f = numbers(&v["f"]);
        let f_ref = numbers(&s["f"]);
        for k in 0..f.len() {
            let inertial = f[k] - ks * q[k] - kd * qd[k];
            let e = (inertial - f_ref[k]).abs() / (1.0 + f_ref[k].abs());
            assert!(e <= 1e-9, "state {i}: f[{k}] − K q − D q̇ = {inertial} vs reference {}: {e:e}", f_ref[k]);
            worst_f = worst_f.max(e);
        }
    }
    eprintln!(
        "continuum regressor ({} states): worst Y error {worst_y:e}, |Ya + known − f| {worst_lin:e}, f {worst_f:e}",
        states.len()
    );
}

#[test]
fn dh_chain_regressor_is_linear_and_has_mass_columns() {
    let v = eval_json(&[
        "eval",
        "tests/fixtures/robots/planar2_adaptive.ocp",
        "--q",
        "0.3,-0.7",
        "--qd",
        "1.1,-0.4",
        "--regressor",
        "--qd-ref",
        "0.2,0.9",
        "--qdd-ref",
        "-1.5,0.6",
        "--json",
    ]);
    let columns = strings(&v["Y_columns"]);
    for name in ["m[0]", "m[1]", "b"] {
        assert!(columns.iter().any(|c| c == name), "no column {name} in {columns:?}");
    }
    let lin = linear_residual(&v);
    assert!(lin <= 1e-12, "|Y a + known − f| / (1 + |f|) = {lin:e}\n{v}");
    // The existing keys stay alongside the regressor's.
    for key in ["M", "C", "Cqd", "g", "qdd", "parameters", "qd_ref", "qdd_ref"] {
        assert!(v.get(key).is_some(), "no key {key} in {v}");
    }
}

#[test]
fn frozen_parameter_inside_the_kinematics() {
    let args = [
        "eval",
        "tests/fixtures/robots/planar2_adaptive_offset.ocp",
        "--q",
        "0.3,-0.2",
        "--regressor",
        "--qd-ref",
        "1,2",
        "--qdd-ref",
        "0.5,-1",
    ];
    let err = fails(&args);
    assert!(err.contains("not linear in any monomial of `off`") && err.contains("--frozen off"), "{err}");
    let mut frozen = args.to_vec();
    frozen.extend(["--frozen", "off", "--json"]);
    let v = eval_json(&frozen);
    assert!(!strings(&v["Y_columns"]).iter().any(|c| c.contains("off")), "{v}");
    assert_eq!(strings(&v["Y_depends_on_frozen"]), vec!["off".to_string()]);
    assert!(linear_residual(&v) <= 1e-12, "{v}");
}

#[test]
fn plain_output_is_a_labelled_table() {
    let o = ocp(&[
        "eval",
        CONTINUUM,
        "--q",
        "0.4,-0.3",
        "--qd",
        "0.2,0.1",
        "--regressor",
        "--qd-ref",
        "1,2",
        "--qdd-ref",
        "-1,0.5",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let out = stdout(&o);
    for needle in ["regressor: f = ", "m*h^2", "m*r^2", "m*h", "k_spring", "known", "q[0]", "q[1]", "M = mass matrix"] {
        assert!(out.contains(needle), "no `{needle}` in:\n{out}");
    }
}

#[test]
fn regressor_errors_exit_1() {
    let point = ["--q", "0.3,-0.2", "--regressor", "--qd-ref", "1,2", "--qdd-ref", "0.5,-1"];
    let with = |file: &'static str, extra: &[&'static str]| {
        let mut a = vec!["eval", file];
        a.extend_from_slice(extra);
        a
    };
    // No adaptive parameter.
    let err = fails(&with("tests/fixtures/robots/continuum_single.ocp", &point));
    assert!(err.contains("has no `adaptive` parameter"), "{err}");
    // A free-form model.
    let err = fails(&["eval", "models/pendulum.ocp", "--x", "0.1,0", "--regressor", "--qd-ref", "1", "--qdd-ref", "1"]);
    assert!(err.contains("--regressor is for mechanical models"), "{err}");
    // Wrong lengths.
    let err = fails(&with(CONTINUUM, &["--q", "0.3,-0.2", "--regressor", "--qd-ref", "1", "--qdd-ref", "0.5,-1"]));
    assert!(err.contains("--qd-ref: got 1 value") && err.contains("2 joint coordinates"), "{err}");
    let err = fails(&with(CONTINUUM, &["--q", "0.3,-0.2", "--regressor", "--qd-ref", "1,2", "--qdd-ref", "0.5,-1,3"]));
    assert!(err.contains("--qdd-ref: got 3 values"), "{err}");
    // Missing or misplaced reference vectors, unknown frozen parameter, bad numbers.
    let err = fails(&with(CONTINUUM, &["--q", "0.3,-0.2", "--regressor", "--qd-ref", "1,2"]));
    assert!(err.contains("--qdd-ref is required"), "{err}");
    let err = fails(&with(CONTINUUM, &["--q", "0.3,-0.2", "--qd-ref", "1,2"]));
    assert!(err.contains("only used with --regressor"), "{err}");
    let mut frozen = with(CONTINUUM, &point);
    frozen.extend(["--frozen", "zz"]);
    let err = fails(&frozen);
    assert!(err.contains("`zz` is not an adaptive parameter"), "{err}");
    let err = fails(&with(CONTINUUM, &["--q", "0.3,-0.2", "--regressor", "--qd-ref", "1,x", "--qdd-ref", "0.5,-1"]));
    assert!(err.contains("--qd-ref: value 2 `x` is not a number"), "{err}");
}

#[test]
fn help_documents_the_regressor() {
    let o = ocp(&["eval", "--help"]);
    assert_eq!(o.status.code(), Some(0));
    let out = stdout(&o);
    for needle in ["--regressor", "--qd-ref", "--qdd-ref", "--frozen", "Y_columns"] {
        assert!(out.contains(needle), "no `{needle}` in --help:\n{out}");
    }
}
