//! End-to-end tests of the `ocp` binary: `check` and `eval` on the model files in `models/` and on
//! malformed input. Every command runs in the workspace root so paths read as in the README.

mod common;

use common::{ocp, root, stderr, stdout};
use std::path::{Path, PathBuf};
use std::process::Output;

/// The pendulum's parameters as written in `models/pendulum.ocp`.
const M: f64 = 0.5;
const L: f64 = 0.5;
const B: f64 = 0.1;
const G: f64 = 9.81;
/// Mass and length of `models/pendulum_nogravity.ocp` (its b is `B`, its g is 0).
const M_NOGRAVITY: f64 = 1.0;
const L_NOGRAVITY: f64 = 1.0;

fn code(o: &Output) -> Option<i32> {
    o.status.code()
}

/// Writes `contents` to a fresh file under Cargo's per-target temporary directory.
fn temp_file(name: &str, contents: &[u8]) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("ocp-cli-tests");
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join(name);
    std::fs::write(&path, contents).expect("write temp file");
    path
}

fn path_str(p: &Path) -> &str {
    p.to_str().expect("UTF-8 temp path")
}

/// Asserts the command failed as a user error, not a panic (101), a usage error or a signal.
#[track_caller]
fn assert_user_error(o: &Output, needles: &[&str]) {
    assert_eq!(code(o), Some(1), "expected exit 1\nstdout:\n{}\nstderr:\n{}", stdout(o), stderr(o));
    let err = stderr(o);
    for n in needles {
        assert!(err.contains(n), "stderr lacks {n:?}:\n{err}");
    }
}

// ---------------------------------------------------------------------------------------------
// eval: the acceptance test against the analytic pendulum
// ---------------------------------------------------------------------------------------------

struct Pendulum {
    xdot: [f64; 2],
    a: [[f64; 2]; 2],
    b: [[f64; 1]; 2],
}

/// m l² q̈ + b q̇ + m g l sin(q) = τ in first-order form, and its Jacobians.
fn analytic(q: f64, qd: f64, tau: f64, m: f64, l: f64, b: f64, g: f64) -> Pendulum {
    let ml2 = m * l * l;
    Pendulum {
        xdot: [qd, (tau - b * qd - m * g * l * q.sin()) / ml2],
        a: [[0.0, 1.0], [-g * q.cos() / l, -b / ml2]],
        b: [[0.0], [1.0 / ml2]],
    }
}

fn numbers(v: &serde_json::Value) -> Vec<f64> {
    v.as_array().expect("array").iter().map(|x| x.as_f64().expect("number")).collect()
}

fn rows(v: &serde_json::Value) -> Vec<Vec<f64>> {
    v.as_array().expect("array of rows").iter().map(numbers).collect()
}

#[track_caller]
fn assert_close(got: &[f64], want: &[f64], what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!((g - w).abs() <= 1e-12, "{what}[{i}]: got {g:e}, want {w:e} (diff {:e})", (g - w).abs());
    }
}

fn eval_json(args: &[&str]) -> serde_json::Value {
    let o = ocp(args);
    assert_eq!(code(&o), Some(0), "ocp {args:?} failed:\n{}", stderr(&o));
    let text = stdout(&o);
    serde_json::from_str(text.trim()).unwrap_or_else(|e| panic!("stdout is not one JSON value ({e}):\n{text}"))
}

#[track_caller]
fn assert_matches_pendulum(v: &serde_json::Value, want: &Pendulum) {
    assert_eq!(v["states"], serde_json::json!(["q", "qd"]));
    assert_eq!(v["inputs"], serde_json::json!(["tau"]));
    assert_close(&numbers(&v["xdot"]), &want.xdot, "xdot");
    let a = rows(&v["A"]);
    assert_eq!(a.len(), 2, "A has one row per state");
    for (i, row) in a.iter().enumerate() {
        assert_close(row, &want.a[i], &format!("A[{i}]"));
    }
    let b = rows(&v["B"]);
    assert_eq!(b.len(), 2, "B has one row per state");
    for (i, row) in b.iter().enumerate() {
        assert_close(row, &want.b[i], &format!("B[{i}]"));
    }
}

#[test]
fn eval_pendulum_matches_analytic_dynamics_and_jacobians() {
    let v = eval_json(&["eval", "models/pendulum.ocp", "--x", "0.3,0.1", "--u", "0.5", "--json"]);
    assert_matches_pendulum(&v, &analytic(0.3, 0.1, 0.5, M, L, B, G));
}

#[test]
fn eval_pendulum_with_parameter_overrides() {
    let args = ["eval", "models/pendulum.ocp", "--x", "0.3,0.1", "--u", "0.5", "--p", "m=2,l=0.5", "--json"];
    let v = eval_json(&args);
    assert_matches_pendulum(&v, &analytic(0.3, 0.1, 0.5, 2.0, 0.5, B, G));
    // Repeated --p and negative values (allowed after --x without `=`).
    let v = eval_json(&[
        "eval",
        "models/pendulum.ocp",
        "--x",
        "-1.2,2.5",
        "--u",
        "-0.7",
        "--p",
        "m=2",
        "--p",
        "l=0.5",
        "--json",
    ]);
    assert_matches_pendulum(&v, &analytic(-1.2, 2.5, -0.7, 2.0, 0.5, B, G));
}

#[test]
fn eval_pendulum_without_gravity_is_linear() {
    for x in ["0.3,0.1", "2.0,-1.0"] {
        let v = eval_json(&["eval", "models/pendulum_nogravity.ocp", "--x", x, "--u", "0.5", "--json"]);
        let (q, qd): (f64, f64) = {
            let xs: Vec<f64> = x.split(',').map(|s| s.parse().unwrap()).collect();
            (xs[0], xs[1])
        };
        assert_matches_pendulum(&v, &analytic(q, qd, 0.5, M_NOGRAVITY, L_NOGRAVITY, B, 0.0));
    }
}

#[test]
fn eval_plain_output_is_a_labelled_table() {
    let o = ocp(&["eval", "models/pendulum.ocp", "--x", "0.3,0.1", "--u", "0.5"]);
    assert_eq!(code(&o), Some(0), "{}", stderr(&o));
    let out = stdout(&o);
    for needle in ["model pendulum", "q = 0.3, qd = 0.1", "tau = 0.5", "g = 9.81", "A = df/dx", "B = df/du", "der qd"] {
        assert!(out.contains(needle), "table lacks {needle:?}:\n{out}");
    }
    let want = analytic(0.3, 0.1, 0.5, M, L, B, G);
    let qdd_line = out.lines().find(|l| l.trim_start().starts_with("der qd")).expect("a der qd row");
    let qdd: f64 = qdd_line.split_whitespace().last().unwrap().parse().expect("a number");
    assert!((qdd - want.xdot[1]).abs() < 1e-12, "{qdd_line}");
}

// ---------------------------------------------------------------------------------------------
// eval: errors
// ---------------------------------------------------------------------------------------------

#[test]
fn eval_rejects_wrong_state_and_input_counts() {
    let o = ocp(&["eval", "models/pendulum.ocp", "--x", "0.3,0.1,0.2", "--u", "0.5"]);
    assert_user_error(&o, &["--x", "3 values", "2 states (q, qd)"]);
    let o = ocp(&["eval", "models/pendulum.ocp", "--x", "0.3", "--u", "0.5"]);
    assert_user_error(&o, &["--x", "1 value", "2 states (q, qd)"]);
    let o = ocp(&["eval", "models/pendulum.ocp", "--x", "0.3,0.1", "--u", "0.5,1"]);
    assert_user_error(&o, &["--u", "2 values", "1 input (tau)"]);
    let o = ocp(&["eval", "models/pendulum.ocp", "--x", "0.3,0.1"]);
    assert_user_error(&o, &["--u", "tau"]);
}

#[test]
fn eval_rejects_unknown_parameter() {
    let o = ocp(&["eval", "models/pendulum.ocp", "--x", "0.3,0.1", "--u", "0.5", "--p", "mass=2"]);
    assert_user_error(&o, &["mass", "m, l, b, g"]);
    let o = ocp(&["eval", "models/pendulum.ocp", "--x", "0.3,0.1", "--u", "0.5", "--p", "m"]);
    assert_user_error(&o, &["NAME=VALUE"]);
    let o = ocp(&["eval", "models/pendulum.ocp", "--x", "0.3,0.1", "--u", "0.5", "--p", "m=1,m=2"]);
    assert_user_error(&o, &["twice"]);
}

#[test]
fn eval_rejects_non_finite_and_malformed_numbers() {
    for args in [
        ["--x", "nan,0.1", "--u", "0.5", "--p", "m=1"],
        ["--x", "0.3,0.1", "--u", "inf", "--p", "m=1"],
        ["--x", "0.3,0.1", "--u", "0.5", "--p", "m=NaN"],
        ["--x", "0.3,-infinity", "--u", "0.5", "--p", "m=1"],
    ] {
        let mut all = vec!["eval", "models/pendulum.ocp"];
        all.extend(args);
        assert_user_error(&ocp(&all), &["not finite"]);
    }
    let o = ocp(&["eval", "models/pendulum.ocp", "--x", "0.3,abc", "--u", "0.5"]);
    assert_user_error(&o, &["--x", "`abc`", "not a number"]);
}

#[test]
fn eval_rejects_unknown_or_ambiguous_model() {
    let o = ocp(&["eval", "models/pendulum.ocp", "--model", "cart", "--x", "0.3,0.1", "--u", "0.5"]);
    assert_user_error(&o, &["cart", "pendulum"]);

    let two = temp_file(
        "two_models.ocp",
        b"model first {\n  state x\n  der x = -x\n}\nmodel second {\n  state y\n  input w\n  der y = w - y\n}\n",
    );
    let o = ocp(&["eval", path_str(&two), "--x", "1"]);
    assert_user_error(&o, &["first", "second", "--model"]);
    let v = eval_json(&["eval", path_str(&two), "--model", "second", "--x", "2", "--u", "0.5", "--json"]);
    assert_close(&numbers(&v["xdot"]), &[-1.5], "xdot");
    assert_eq!(rows(&v["A"]), vec![vec![-1.0]]);
    assert_eq!(rows(&v["B"]), vec![vec![1.0]]);
}

/// A model with vector states and inputs and a matrix parameter, `der x = -K*x/I + u + offset`.
const VECTOR_MODEL: &[u8] = b"model params {
  param m = 1.5 kg, l = 40 cm, I = m * l^2 / 3
  param K = [2, 0; 0, 3], offset = [0.1, -0.1] rad
  state x[2]
  input u[2]
  der x = -K*x / I + u + offset
}
";

#[test]
fn eval_vector_model_with_matrix_parameter_override() {
    let file = temp_file("vector_model.ocp", VECTOR_MODEL);
    let o = ocp(&["check", path_str(&file)]);
    assert_eq!(code(&o), Some(0), "{}", stderr(&o));
    assert!(
        stdout(&o)
            .contains("model params: 2 states (x[2]), 2 inputs (u[2]), 9 parameters (m, l, I, K[2×2], offset[2])"),
        "{}",
        stdout(&o)
    );

    // Element names as the IR prints them, with or without the space after the comma.
    let v = eval_json(&[
        "eval",
        path_str(&file),
        "--x",
        "1,2",
        "--u",
        "0.5,-0.5",
        "--p",
        "K[0,1]=1,K[1, 0]=-1,I=0.5",
        "--json",
    ]);
    assert_eq!(v["states"], serde_json::json!(["x[0]", "x[1]"]));
    assert_eq!(v["inputs"], serde_json::json!(["u[0]", "u[1]"]));
    let (k, i) = ([[2.0, 1.0], [-1.0, 3.0]], 0.5);
    let xdot = [-(k[0][0] * 1.0 + k[0][1] * 2.0) / i + 0.5 + 0.1, -(k[1][0] * 1.0 + k[1][1] * 2.0) / i - 0.5 - 0.1];
    assert_close(&numbers(&v["xdot"]), &xdot, "xdot");
    let a = rows(&v["A"]);
    for r in 0..2 {
        assert_close(&a[r], &[-k[r][0] / i, -k[r][1] / i], &format!("A[{r}]"));
    }
    assert_eq!(rows(&v["B"]), vec![vec![1.0, 0.0], vec![0.0, 1.0]]);

    let o = ocp(&["eval", path_str(&file), "--x", "1,2", "--u", "0,0", "--p", "K[2,0]=1"]);
    assert_user_error(&o, &["K[2,0]", "K[0,0]", "offset[1]"]);
}

#[test]
fn eval_of_mechanical_model_gives_its_equations_of_motion() {
    let arm = temp_file(
        "arm1.ocp",
        b"model arm1 {
  param m = 1 kg, l = 0.25 m
  input tau in [-2, 2]
  gravity [0, -9.81, 0]
  chain { revolute { a = l, mass = m, com = [-l/2, 0, 0] } }
  actuator torque(tau)
}
",
    );
    let o = ocp(&["check", path_str(&arm)]);
    assert_eq!(code(&o), Some(0), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("model arm1: 2 states (q[1], qd[1]), 1 input (tau), 2 parameters (m, l), mechanical chain")
    );
    // M q̈ + g = τ for a point mass m at l/2 (no inertia given): M = m l²/4, g = m 9.81 (l/2) cos q
    // (the details are in tests/mechanical.rs).
    let v = eval_json(&["eval", path_str(&arm), "--x", "0.1,0.2", "--u", "0.5", "--json"]);
    let (m, l, q) = (1.0f64, 0.25f64, 0.1f64);
    assert_close(&numbers(&v["g"]), &[m * 9.81 * l / 2.0 * q.cos()], "g");
    let mass = m * l * l / 4.0;
    assert_close(&rows(&v["M"])[0], &[mass], "M");
    assert_close(&numbers(&v["qdd"]), &[(0.5 - m * 9.81 * l / 2.0 * q.cos()) / mass], "qdd");
}

#[test]
fn eval_of_invalid_or_missing_file_fails_cleanly() {
    let o = ocp(&["eval", "models/no_such_model.ocp", "--x", "0"]);
    assert_user_error(&o, &["models/no_such_model.ocp"]);
    let bad = temp_file("eval_bad.ocp", b"model p {\n  state q\n  der q = (q\n}\n");
    let o = ocp(&["eval", path_str(&bad), "--x", "0"]);
    assert_user_error(&o, &["eval_bad.ocp:"]);
}

#[test]
fn eval_usage_errors_exit_2() {
    // --x is required.
    assert_eq!(code(&ocp(&["eval", "models/pendulum.ocp"])), Some(2));
    assert_eq!(code(&ocp(&["eval"])), Some(2));
    assert_eq!(code(&ocp(&["check"])), Some(2));
    assert_eq!(code(&ocp(&["frobnicate"])), Some(2));
}

// ---------------------------------------------------------------------------------------------
// check
// ---------------------------------------------------------------------------------------------

#[test]
fn check_pendulum_files_summarize_every_item() {
    let o = ocp(&["check", "models/pendulum.ocp"]);
    assert_eq!(code(&o), Some(0), "{}", stderr(&o));
    let out = stdout(&o);
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(
        lines,
        [
            "models/pendulum.ocp: model pendulum: 2 states (q, qd), 1 input (tau), 4 parameters (m, l, b, g)",
            "models/pendulum.ocp: problem swingup for pendulum: horizon 40, step 0.02 s, inputs knots(4, linear), \
             solver qp(dense, clarabel)",
            "models/pendulum.ocp: problem swingup_limited for pendulum: horizon 50, step 0.02 s, inputs knots(5, \
             linear), solver nempc { population = 500, parents = 20, sigma = 0.3, integrator = rk4 }",
        ],
        "{out}"
    );

    let o = ocp(&["check", "models/pendulum_nogravity.ocp"]);
    assert_eq!(code(&o), Some(0), "{}", stderr(&o));
    let out = stdout(&o);
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines.len(), 2, "{out}");
    assert!(lines[0].starts_with("models/pendulum_nogravity.ocp: model pendulum_nogravity: 2 states (q, qd)"), "{out}");
    assert!(lines[1].contains("problem swingup for pendulum_nogravity"), "{out}");
}

#[test]
fn check_summarizes_scenarios() {
    let mut text = std::fs::read_to_string(root().join("models/pendulum.ocp")).unwrap();
    text.push_str(
        "scenario swing for swingup {\n  duration 5\n  initial q = 0.1\n  at 2.5 q_goal = 0\n  mismatch m *= 1.2\n  \
         control_rate 50\n  seed 7\n}\n",
    );
    let file = temp_file("with_scenario.ocp", text.as_bytes());
    let o = ocp(&["check", path_str(&file)]);
    assert_eq!(code(&o), Some(0), "{}", stderr(&o));
    let out = stdout(&o);
    assert_eq!(out.lines().count(), 4, "{out}");
    let last = out.lines().last().unwrap();
    assert!(last.ends_with("scenario swing for swingup: duration 5 s, control rate 50 Hz, plant rate 1000 Hz, seed 7, 1 goal change, 1 mismatched parameter"), "{last}");
}

#[test]
fn check_several_files_at_once() {
    let o = ocp(&["check", "models/pendulum.ocp", "models/pendulum_nogravity.ocp"]);
    assert_eq!(code(&o), Some(0), "{}", stderr(&o));
    let out = stdout(&o);
    assert_eq!(out.lines().count(), 5, "{out}");
    assert_eq!(out.lines().filter(|l| l.starts_with("models/pendulum.ocp: ")).count(), 3, "{out}");
    assert_eq!(out.lines().filter(|l| l.starts_with("models/pendulum_nogravity.ocp: ")).count(), 2, "{out}");

    // One bad file fails the run but the others are still checked and summarized.
    let bad = temp_file("several_bad.ocp", b"model p {\n  state q\n  der q = q +\n}\n");
    let o =
        ocp(&["check", "models/pendulum.ocp", path_str(&bad), "models/no_such.ocp", "models/pendulum_nogravity.ocp"]);
    assert_user_error(&o, &["several_bad.ocp:", "models/no_such.ocp", "2 of 4"]);
    assert_eq!(stdout(&o).lines().count(), 5, "{}", stdout(&o));
}

#[test]
fn check_reports_located_diagnostics_for_a_malformed_file() {
    let bad = temp_file("malformed.ocp", b"model p {\n  state q\n  der q = (q\n}\n");
    let o = ocp(&["check", path_str(&bad)]);
    assert_user_error(&o, &["malformed.ocp:4:1", "┌─"]);
    assert!(stdout(&o).is_empty(), "no summary for an invalid file: {}", stdout(&o));
}

#[test]
fn check_reports_semantic_errors_with_locations() {
    // Syntactically fine, but `z` is not declared.
    let bad = temp_file("undeclared.ocp", b"model p {\n  state q\n  der q = z\n}\n");
    let o = ocp(&["check", path_str(&bad)]);
    assert_user_error(&o, &["undeclared.ocp:3:"]);
}

#[test]
fn check_missing_file_is_a_one_line_error() {
    let o = ocp(&["check", "models/does_not_exist.ocp"]);
    assert_user_error(&o, &["models/does_not_exist.ocp", "no such file"]);
    assert_eq!(stderr(&o).lines().count(), 1, "{}", stderr(&o));
    // A directory is not a file either.
    assert_user_error(&ocp(&["check", "models"]), &["cannot read models"]);
}

/// Deterministic xorshift bytes.
fn noise(seed: u64, len: usize, alphabet: Option<&[u8]>) -> Vec<u8> {
    let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    (0..len)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            match alphabet {
                Some(a) => a[(s >> 32) as usize % a.len()],
                None => (s >> 24) as u8,
            }
        })
        .collect()
}

fn garbage_inputs() -> Vec<(String, Vec<u8>)> {
    let pendulum = std::fs::read(root().join("models/pendulum.ocp")).expect("pendulum.ocp");
    let mut cases: Vec<(String, Vec<u8>)> = vec![
        ("empty".into(), Vec::new()),
        ("whitespace".into(), b" \n\t\r\n  ".to_vec()),
        ("unterminated_comment".into(), b"/* model p {".to_vec()),
        ("unclosed_model".into(), b"model p {\n  state q\n".to_vec()),
        ("nul_bytes".into(), b"model p {\0 state q \0}".to_vec()),
        ("invalid_utf8".into(), b"model p { state q \xff\xfe der q = 1 }".to_vec()),
        ("huge_numbers".into(), b"model p {\n  param k = 1e999999\n  state q\n  der q = k*q^1e308\n}\n".to_vec()),
        ("division_by_zero".into(), b"model p {\n  state q\n  der q = 1/0\n}\n".to_vec()),
        (
            "dangling_references".into(),
            b"problem a for nobody {\n  horizon -3\n  step 0\n}\nscenario s for nothing {\n  duration 1\n}\n".to_vec(),
        ),
        ("duplicate_models".into(), [&pendulum[..], &pendulum[..]].concat()),
        ("unicode_names".into(), "model π { state θ\n der θ = θ }\n".as_bytes().to_vec()),
        (
            "deep_parentheses".into(),
            format!("model p {{\n state q\n der q = {}q{}\n}}\n", "(".repeat(200), ")".repeat(200)).into_bytes(),
        ),
        ("vector_abuse".into(), b"model p {\n  state q[-1], r[1e9]\n  input u[0]\n  der q[5] = u[7]\n}\n".to_vec()),
        ("random_bytes".into(), noise(1, 300, None)),
        ("random_bytes_long".into(), noise(2, 4000, None)),
        (
            "random_tokens".into(),
            noise(
                3,
                600,
                Some(b"model problem state der param input { } [ ] ( ) = , ; + - * / ^ q 1.5 e\n".as_slice()),
            ),
        ),
        ("random_symbols".into(), noise(4, 800, Some(b"{}[]()=,;+-*/^|<>!.qxu01e \n".as_slice()))),
    ];
    // Deep nesting: parsing and elaboration recurse on it.
    let deep = |body: String| format!("model p {{\n  state q\n  der q = {body}\n}}\n").into_bytes();
    cases.push(("deep_negations".into(), deep(format!("{}q", "-".repeat(20_000)))));
    cases.push(("deep_powers".into(), deep(format!("q{}", "^q".repeat(20_000)))));
    cases.push(("deep_parentheses_20000".into(), deep(format!("{}q{}", "(".repeat(20_000), ")".repeat(20_000)))));
    cases.push(("long_sum".into(), deep(format!("q{}", "+q".repeat(50_000)))));
    // Truncations of a valid file, some in the middle of a multi-byte character of its comments.
    for cut in [1, 7, 100, 211, 260, 330, 420, 512, 600, 700, pendulum.len() - 2] {
        let cut = cut.min(pendulum.len());
        cases.push((format!("truncated_{cut}"), pendulum[..cut].to_vec()));
    }
    cases
}

#[test]
fn garbage_input_never_panics() {
    for (name, bytes) in garbage_inputs() {
        let path = temp_file(&format!("garbage_{name}.ocp"), &bytes);
        let p = path_str(&path);
        let o = ocp(&["check", p]);
        assert!(
            matches!(code(&o), Some(0 | 1)),
            "ocp check on {name} exited with {:?}\nstderr:\n{}",
            o.status,
            stderr(&o)
        );
        if code(&o) == Some(1) {
            assert!(!stderr(&o).is_empty(), "ocp check on {name} failed silently");
        }
        let o = ocp(&["eval", p, "--x", "0.1,0.2", "--u", "0.3", "--p", "m=2"]);
        assert!(
            matches!(code(&o), Some(0 | 1)),
            "ocp eval on {name} exited with {:?}\nstderr:\n{}",
            o.status,
            stderr(&o)
        );
    }
}

/// Every example of `dsl/LANGUAGE.md` through the real `ocp check`: ```ocp blocks pass with one
/// summary line per item, ```ocp-error blocks fail with a rendered diagnostic.
#[test]
fn language_reference_examples_pass_ocp_check() {
    let text = std::fs::read_to_string(root().join("dsl/LANGUAGE.md")).expect("LANGUAGE.md");
    let mut blocks: Vec<(bool, String)> = Vec::new();
    let mut current: Option<(bool, String)> = None;
    for line in text.lines() {
        match (&mut current, line.trim_end()) {
            (None, "```ocp") => current = Some((true, String::new())),
            (None, "```ocp-error") => current = Some((false, String::new())),
            (Some(_), "```") => blocks.push(current.take().expect("open block")),
            (Some((_, body)), l) => {
                body.push_str(l);
                body.push('\n');
            }
            _ => {}
        }
    }
    assert!(blocks.len() >= 10, "found only {} examples", blocks.len());
    for (i, (valid, body)) in blocks.iter().enumerate() {
        let file = temp_file(&format!("language_example_{i}.ocp"), body.as_bytes());
        let o = ocp(&["check", path_str(&file)]);
        if *valid {
            assert_eq!(code(&o), Some(0), "example {i} failed:\n{body}\n{}", stderr(&o));
            assert!(!stdout(&o).trim().is_empty(), "example {i}: no summary line");
        } else {
            assert_eq!(code(&o), Some(1), "error example {i} passed:\n{body}");
            assert!(stderr(&o).contains("error"), "example {i}: no diagnostic");
        }
    }
}
