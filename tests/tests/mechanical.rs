//! `ocp eval` on mechanical models (issue #4): the binary's M, C q̇, g and q̈ against the
//! independent references in `shared/refs/*.json` (Pinocchio for DH chains, quadrature for the
//! continuum joint), plus error cases. Every command runs in the workspace root.
//!
//! The reference folder is `<workspace>/../shared/refs`, or `$OCP_REFS_DIR` when set.

mod common;

use common::{ocp, reference, stderr, stdout};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Output;

fn temp_file(name: &str, contents: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("ocp-mechanical-tests");
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join(name);
    std::fs::write(&path, contents).expect("write temp file");
    path
}

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array().unwrap_or_else(|| panic!("not an array: {v}")).iter().map(|x| x.as_f64().expect("number")).collect()
}

fn rows(v: &Value) -> Vec<Vec<f64>> {
    v.as_array().unwrap_or_else(|| panic!("not an array of rows: {v}")).iter().map(numbers).collect()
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

/// Largest relative error max |x − ref| / (1 + |ref|), per quantity.
#[derive(Default, Debug)]
struct Worst {
    m: f64,
    cqd: f64,
    g: f64,
    qdd: f64,
}

fn worst_of(got: &[f64], want: &[f64], what: &str, state: usize) -> f64 {
    assert_eq!(got.len(), want.len(), "state {state}: {what} has {} entries, the reference {}", got.len(), want.len());
    got.iter().zip(want).map(|(g, w)| (g - w).abs() / (1.0 + w.abs())).fold(0.0, f64::max)
}

/// Evaluates `file` at the reference states `picked` of `refs/<name>.json` and checks M, C q̇, g and
/// q̈ (with the reference τ) to 1e-9 (1 + |ref|) (q̈: 1e-8). Returns the worst errors.
fn check_against_reference(file: &str, name: &str, picked: &[usize]) -> Worst {
    check_against_reference_with(file, name, picked, &[])
}

/// As [`check_against_reference`], with extra arguments (e.g. `--p n=3`).
fn check_against_reference_with(file: &str, name: &str, picked: &[usize], extra: &[&str]) -> Worst {
    let r = reference(name);
    let states = r["states"].as_array().unwrap_or_else(|| panic!("{name}: no `states` array"));
    let mut worst = Worst::default();
    for &i in picked {
        let s = &states[i];
        let (q, qd, tau) = (numbers(&s["q"]), numbers(&s["qd"]), numbers(&s["tau"]));
        let (q, qd, tau) = (list(&q), list(&qd), list(&tau));
        let mut cmd = vec!["eval", file, "--q", &q, "--qd", &qd, "--tau", &tau, "--json"];
        cmd.extend_from_slice(extra);
        let v = eval_json(&cmd);
        let m: Vec<f64> = rows(&v["M"]).concat();
        let m_ref: Vec<f64> = rows(&s["M"]).concat();
        let e = Worst {
            m: worst_of(&m, &m_ref, "M", i),
            cqd: worst_of(&numbers(&v["Cqd"]), &numbers(&s["Cqd"]), "Cqd", i),
            g: worst_of(&numbers(&v["g"]), &numbers(&s["g"]), "g", i),
            qdd: worst_of(&numbers(&v["qdd"]), &numbers(&s["qdd"]), "qdd", i),
        };
        assert!(
            e.m <= 1e-9 && e.cqd <= 1e-9 && e.g <= 1e-9 && e.qdd <= 1e-8,
            "{file} at {name} state {i} (q = {q}, qd = {qd}, tau = {tau}): errors {e:?}\n{v}"
        );
        worst.m = worst.m.max(e.m);
        worst.cqd = worst.cqd.max(e.cqd);
        worst.g = worst.g.max(e.g);
        worst.qdd = worst.qdd.max(e.qdd);
    }
    eprintln!("{name} via {file} ({} states): worst relative errors {worst:?}", picked.len());
    worst
}

fn all(n: usize) -> Vec<usize> {
    (0..n).collect()
}

#[test]
fn swingup3_matches_reference() {
    check_against_reference("models/swingup3.ocp", "swingup3", &all(20));
}

#[test]
fn puma560_matches_reference() {
    check_against_reference("models/puma560.ocp", "puma560", &all(20));
}

#[test]
fn nlink_planar_matches_planar7_gperp() {
    check_against_reference("models/nlink_planar.ocp", "planar7_gperp", &all(20));
}

#[test]
fn nlink_planar_gplane_matches_planar7_gplane() {
    check_against_reference("models/nlink_planar_gplane.ocp", "planar7_gplane", &all(20));
}

/// `--p n=…` sets the chain's structural constant: the same files give the 1-, 2-, 3- and 6-link
/// references (gravity perpendicular to the plane: `nlink_planar.ocp`; in the plane:
/// `nlink_planar_gplane.ocp`).
#[test]
fn nlink_planar_with_n_overridden_matches_other_references() {
    for (n, name) in
        [("n=1", "planar1_gperp"), ("n=2", "planar2_gperp"), ("n=3", "planar3_gperp"), ("n=6", "planar6_gperp")]
    {
        check_against_reference_with("models/nlink_planar.ocp", name, &all(20), &["--p", n]);
    }
    for (n, name) in
        [("n=1", "planar1_gplane"), ("n=2", "planar2_gplane"), ("n=3", "planar3_gplane"), ("n=6", "planar6_gplane")]
    {
        check_against_reference_with("models/nlink_planar_gplane.ocp", name, &all(20), &["--p", n]);
    }
}

/// The other planar references and the pendulum, through the shared robot fixtures in
/// `tests/fixtures/robots/`, on all 20 states.
#[test]
fn other_planar_chains_and_pendulum_match_references() {
    let some = all(20);
    for name in [
        "pendulum",
        "planar1_gperp",
        "planar1_gplane",
        "planar2_gperp",
        "planar2_gplane",
        "planar3_gperp",
        "planar3_gplane",
        "planar6_gperp",
        "planar6_gplane",
        "planar7_gperp",
    ] {
        check_against_reference(&format!("tests/fixtures/robots/{name}.ocp"), name, &some);
    }
}

/// All 30 states: the special ones (q = 0 exactly, 0 < φ < 1e-6, φ = 1e-3, 0.03) and the random ones.
#[test]
fn continuum_joint_matches_reference_including_straight() {
    let r = reference("continuum_single");
    let states = r["states"].as_array().expect("states");
    let special: Vec<usize> = (0..states.len()).filter(|&i| states[i]["phi"].as_f64().expect("phi") < 0.1).collect();
    assert!(special.contains(&0), "the reference has q = 0 first");
    assert!(special.len() >= 6, "the reference has the φ < 1e-6 states: {special:?}");
    let mut picked = special.clone();
    picked.extend((0..states.len()).filter(|i| !special.contains(i)));
    check_against_reference("models/continuum_joint.ocp", "continuum_single", &picked);
}

#[test]
fn continuum_joint_parameters_are_those_of_the_reference() {
    let r = reference("continuum_single");
    let v = eval_json(&["eval", "models/continuum_joint.ocp", "--q", "0,0", "--json"]);
    let p = &v["parameters"];
    let want = &r["params"];
    for (ours, theirs) in [("m", &want["m"]), ("h", &want["h"]), ("r", &want["r"])] {
        assert_eq!(p[ours].as_f64(), theirs.as_f64(), "{ours}");
    }
    assert_eq!(p["k_spring"].as_f64(), want["K_spring"][0][0].as_f64());
    assert_eq!(p["k_damp"].as_f64(), want["K_d"][0][0].as_f64());
}

#[test]
fn panda_is_symmetric_positive_and_holds_itself_with_g() {
    let q = "0.1,-0.4,0.3,-1.8,0.2,1.5,0.7";
    let v = eval_json(&["eval", "models/panda.ocp", "--q", q, "--json"]);
    let m = rows(&v["M"]);
    assert_eq!(m.len(), 7);
    for (i, row) in m.iter().enumerate() {
        assert!(row[i] > 0.0, "M[{i}][{i}] = {}", row[i]);
        for (j, &mij) in row.iter().enumerate() {
            assert!((mij - m[j][i]).abs() <= 1e-12 * (1.0 + mij.abs()), "M not symmetric at {i},{j}");
        }
    }
    // τ = g at rest: q̈ = 0.
    let g = numbers(&v["g"]);
    let v = eval_json(&["eval", "models/panda.ocp", "--q", q, "--tau", &list(&g), "--json"]);
    for (i, a) in numbers(&v["qdd"]).iter().enumerate() {
        assert!(a.abs() < 1e-9, "qdd[{i}] = {a}");
    }
}

#[test]
fn json_has_the_documented_keys_and_x_u_equal_q_qd_tau() {
    let a = eval_json(&[
        "eval",
        "models/swingup3.ocp",
        "--q",
        "0.1,0.2,0.3",
        "--qd",
        "1,-1,0.5",
        "--tau",
        "1,2,3",
        "--json",
    ]);
    for key in ["M", "C", "Cqd", "g", "damping", "spring", "qdd", "q", "qd", "tau", "states", "model"] {
        assert!(!a[key].is_null(), "missing key {key}: {a}");
    }
    assert_eq!(a["model"], "swingup3");
    assert_eq!(a["states"], serde_json::json!(["q[0]", "q[1]", "q[2]", "qd[0]", "qd[1]", "qd[2]"]));
    assert_eq!(numbers(&a["tau"]), vec![1.0, 2.0, 3.0]);
    // C q̇ is the C matrix times q̇.
    let c = rows(&a["C"]);
    let cqd = numbers(&a["Cqd"]);
    let qd = [1.0, -1.0, 0.5];
    for i in 0..3 {
        let s: f64 = (0..3).map(|j| c[i][j] * qd[j]).sum();
        assert!((s - cqd[i]).abs() <= 1e-12 * (1.0 + s.abs()), "row {i}: C qd = {s}, Cqd = {}", cqd[i]);
    }
    let b = eval_json(&["eval", "models/swingup3.ocp", "--x", "0.1,0.2,0.3,1,-1,0.5", "--u", "1,2,3", "--json"]);
    assert_eq!(a["qdd"], b["qdd"]);
    assert_eq!(a["M"], b["M"]);
}

#[test]
fn plain_output_has_labelled_tables() {
    let o = ocp(&["eval", "models/swingup3.ocp", "--q", "0.1,0.2,0.3"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let out = stdout(&o);
    for needle in ["model swingup3", "M = mass matrix", "C = Coriolis matrix", "qdd", "Cqd", "q[2]"] {
        assert!(out.contains(needle), "stdout lacks {needle:?}:\n{out}");
    }
}

#[test]
fn parameter_overrides_reach_the_dynamics() {
    // Twice the link mass doubles M and g of the planar chain (gravity in the plane, so g ≠ 0).
    let f = "models/nlink_planar_gplane.ocp";
    let a = eval_json(&["eval", f, "--q", "0.1,0.2,0.3,0.4,0.5,0.6,0.7", "--json"]);
    let b = eval_json(&["eval", f, "--q", "0.1,0.2,0.3,0.4,0.5,0.6,0.7", "--p", "m=2", "--json"]);
    assert!(numbers(&a["g"]).iter().any(|g| g.abs() > 1e-3), "g vanishes: {a}");
    for (x, y) in rows(&a["M"]).concat().iter().zip(rows(&b["M"]).concat()) {
        assert!((2.0 * x - y).abs() <= 1e-12 * (1.0 + y.abs()));
    }
    for (x, y) in numbers(&a["g"]).iter().zip(numbers(&b["g"])) {
        assert!((2.0 * x - y).abs() <= 1e-12 * (1.0 + y.abs()));
    }
}

#[test]
fn impedance_and_pressure_actuators_take_their_inputs_from_u() {
    let imp = temp_file(
        "impedance_arm.ocp",
        "model impedance_arm {
  param l = 0.3 m
  input q_cmd[2] in [-3, 3]
  gravity [0, -9.81, 0]
  chain {
    revolute { a = l, mass = 1, com = [-l/2, 0, 0] }
    revolute { a = l, mass = 1, com = [-l/2, 0, 0] }
  }
  actuator impedance(q_cmd) { kp = [40, 20], kd = 4 }
}
",
    );
    let f = imp.to_str().expect("UTF-8 path");
    let v = eval_json(&["eval", f, "--q", "0.1,0.2", "--qd", "1,2", "--u", "0.5,-0.5", "--json"]);
    let tau = numbers(&v["tau"]);
    assert!((tau[0] - (40.0 * 0.4 - 4.0)).abs() < 1e-12 && (tau[1] - (20.0 * -0.7 - 8.0)).abs() < 1e-12, "{tau:?}");
    let o = ocp(&["eval", f, "--q", "0.1,0.2", "--tau", "1,2"]);
    assert_user_error(&o, &["--tau", "impedance", "--u"]);

    let pn = temp_file(
        "pneumatic.ocp",
        "const K = 2e-5 * [1, 0, -1, 0; 0, 1, 0, -1]
model pneumatic {
  input p_ref[4] in [0, 400e3]
  gravity [0, 0, -9.81]
  chain {
    continuum bellows { height = 0.2, radius = 0.06, mass = 0.5, spring = 3, damping = 0.2 }
  }
  actuator pressure(p_ref) { chambers = 4, fill_rate = 12, torque_map = K, range = [0, 400e3] }
}
",
    );
    let f = pn.to_str().expect("UTF-8 path");
    let v = eval_json(&["eval", f, "--x", "0.1,0.2,0,0,1000,0,0,0", "--u", "2000,0,0,0", "--json"]);
    let tau = numbers(&v["tau"]);
    assert!((tau[0] - 2e-5 * 1000.0).abs() < 1e-15 && tau[1].abs() < 1e-15, "{tau:?}");
    let rates = numbers(&v["actuator_rates"]);
    assert!((rates[0] - 12.0 * 1000.0).abs() < 1e-9, "{rates:?}");
}

#[track_caller]
fn assert_user_error(o: &Output, needles: &[&str]) {
    assert_eq!(o.status.code(), Some(1), "expected exit 1\nstdout:\n{}\nstderr:\n{}", stdout(o), stderr(o));
    let err = stderr(o);
    for n in needles {
        assert!(err.contains(n), "stderr lacks {n:?}:\n{err}");
    }
    assert!(stdout(o).is_empty(), "no results on error: {}", stdout(o));
}

#[test]
fn bad_input_is_a_user_error() {
    let f = "models/swingup3.ocp";
    assert_user_error(&ocp(&["eval", f, "--q", "0.1,0.2"]), &["--q", "2 values", "3 joint coordinates"]);
    assert_user_error(&ocp(&["eval", f, "--q", "0.1,0.2,0.3", "--qd", "1"]), &["--qd", "1 value"]);
    assert_user_error(&ocp(&["eval", f, "--q", "0.1,0.2,0.3", "--tau", "1,2,3,4"]), &["--tau", "4 values"]);
    assert_user_error(&ocp(&["eval", f, "--q", "0,0,0", "--p", "m=2"]), &["--p", "unknown parameter `m`"]);
    assert_user_error(
        &ocp(&["eval", "models/nlink_planar.ocp", "--q", "0,0,0,0,0,0,0", "--p", "mass=2"]),
        &["unknown parameter `mass`", "m, l, b"],
    );
    assert_user_error(&ocp(&["eval", f, "--q", "nan,0,0"]), &["--q", "not finite"]);
    assert_user_error(&ocp(&["eval", f, "--q", "0,0,0", "--qd", "0,inf,0"]), &["--qd", "not finite"]);
    assert_user_error(
        &ocp(&["eval", "models/nlink_planar.ocp", "--q", "0,0,0,0,0,0,0", "--p", "l=NaN"]),
        &["not finite"],
    );
    assert_user_error(&ocp(&["eval", f, "--x", "0,0,0,0,0"]), &["--x", "5 values", "6 states"]);
    assert_user_error(&ocp(&["eval", f, "--x", "0,0,0,0,0,0", "--q", "0,0,0"]), &["--x", "--q"]);
    assert_user_error(&ocp(&["eval", f, "--u", "0,0,0", "--q", "0,0,0", "--tau", "0,0,0"]), &["--tau", "--u"]);
    assert_eq!(ocp(&["eval", f]).status.code(), Some(2), "no state at all is a usage error");
    assert_user_error(&ocp(&["eval", f, "--qd", "0,0,0", "--x", "0,0,0,0,0,0"]), &["--x", "--q"]);
    // Free-form models take --x/--u, not --q.
    assert_user_error(&ocp(&["eval", "models/pendulum.ocp", "--q", "0.1"]), &["--q", "mechanical", "--x"]);
    assert_user_error(&ocp(&["eval", "models/pendulum.ocp", "--q", "0.1", "--x", "0.1,0"]), &["--q", "mechanical"]);
}

#[test]
fn singular_mass_matrix_is_a_user_error() {
    // A massless link: M = 0.
    let f = temp_file(
        "massless.ocp",
        "model massless {
  input tau[1]
  gravity [0, -9.81, 0]
  chain { revolute { a = 1, mass = 0, com = [0, 0, 0] } }
  actuator torque(tau)
}
",
    );
    assert_user_error(&ocp(&["eval", f.to_str().expect("path"), "--q", "0.3"]), &["singular"]);
}

#[test]
fn mixed_chains_evaluate_or_report_the_mechanics_error() {
    let f = temp_file(
        "soft_arm.ocp",
        "const segments = 2
model soft_arm {
  param h = 0.25 m, r = 0.1 m, m = 1.2 kg, k = 5, c = 0.5
  input tau[2*segments] in [-10, 10]
  gravity [0, 0, -9.81]
  chain {
    for i in 0..segments {
      continuum { height = h, radius = r, mass = m / (i + 1), spring = k, damping = c }
      rigid { length = 0.02, mass = 0.05, radius = r }
    }
  }
  actuator torque(tau)
}
",
    );
    let o = ocp(&["eval", f.to_str().expect("path"), "--q", "0.1,0.2,0.3,0.4"]);
    if o.status.code() == Some(0) {
        // Mixed continuum/rigid chains are built by the energy method (dsl d5c73b6); before that
        // they were a MechanicsError, reported as a user error.
        assert!(stdout(&o).contains("M = mass matrix"));
    } else {
        assert_user_error(&o, &["cannot build the equations of motion of model soft_arm"]);
    }
}

#[test]
fn every_model_file_checks() {
    for f in ["swingup3", "puma560", "panda", "continuum_joint", "nlink_planar", "nlink_planar_gplane"] {
        let path = format!("models/{f}.ocp");
        let o = ocp(&["check", &path]);
        assert_eq!(o.status.code(), Some(0), "ocp check {path}:\n{}", stderr(&o));
        assert!(stdout(&o).contains("mechanical chain"), "{}", stdout(&o));
    }
}
