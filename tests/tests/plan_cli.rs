//! `ocp plan`: one linear-MPC solve from the command line, on the three-link planar arm
//! (models/nlink_planar.ocp with `--p n=3`) and the pendulum: the JSON keys and shapes, input
//! bounds, sparse and dense formulations agreeing, `--horizon` / `--knots` changing the plan, and
//! error cases (exit code 1 with a clear message, never a panic). Every command runs in the
//! workspace root.

mod common;

use common::{ocp, stderr, stdout};
use serde_json::Value;

const ARM: &str = "models/nlink_planar.ocp";
const X0: &str = "0.1,-0.2,0.3,0,0.5,0";
const GOAL: &str = "0.6,-0.4,0.2,0,0,0";

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array().unwrap_or_else(|| panic!("not an array: {v}")).iter().map(|x| x.as_f64().expect("number")).collect()
}

fn plan_json(extra: &[&str]) -> Value {
    let mut args = vec!["plan", ARM, "--p", "n=3", "--x0", X0, "--goal", GOAL, "--json"];
    args.extend_from_slice(extra);
    run_json(&args)
}

/// The JSON of `ocp plan ARGS`, after checking that the exit status is the one its status
/// documents (0 solved, 2 not converged, 3 infeasible, 4 failed).
fn run_json(args: &[&str]) -> Value {
    let o = ocp(args);
    let text = stdout(&o);
    let v: Value = serde_json::from_str(text.trim()).unwrap_or_else(|e| {
        panic!("ocp {args:?} (exit {:?}): stdout is not one JSON value ({e}):\n{text}\n{}", o.status.code(), stderr(&o))
    });
    let expected = match v["status"].as_str() {
        Some("solved") | Some("recovered") => 0,
        Some("not_converged") => 2,
        Some("infeasible") => 3,
        Some("failed") => 4,
        other => panic!("ocp {args:?}: unknown status {other:?}"),
    };
    assert_eq!(o.status.code(), Some(expected), "ocp {args:?}: exit status for {}:\n{}", v["status"], stderr(&o));
    v
}

/// Runs `ocp` expecting exit code 1 with an `error:` line containing `needle` (and no panic).
fn fails(args: &[&str], needle: &str) -> String {
    let o = ocp(args);
    let err = stderr(&o);
    assert_ne!(o.status.code(), Some(101), "ocp {args:?} panicked:\n{err}");
    assert_eq!(o.status.code(), Some(1), "ocp {args:?}: expected exit 1\nstdout:\n{}\nstderr:\n{err}", stdout(&o));
    assert!(err.contains("error:") && !err.contains("panicked"), "ocp {args:?}: stderr:\n{err}");
    assert!(err.contains(needle), "ocp {args:?}: expected `{needle}` in\n{err}");
    err
}

#[test]
fn the_json_report_has_the_documented_keys_and_shapes() {
    let v = plan_json(&[]);
    for key in [
        "u0",
        "plan",
        "objective",
        "status",
        "solve_time_s",
        "assembly_time_s",
        "linearize_time_s",
        "iterations",
        "message",
        "formulation",
        "solver",
        "horizon",
        "knots",
        "inputs",
    ] {
        assert!(v.get(key).is_some(), "key {key} missing in {v}");
    }
    assert_eq!(v["status"], "solved", "{v}");
    let u0 = numbers(&v["u0"]);
    assert_eq!(u0.len(), 3);
    assert!(u0.iter().all(|u| u.is_finite() && u.abs() <= 2.0 + 1e-9), "u0 {u0:?} outside ±2");
    // the arm starts away from the goal: some input works
    assert!(u0.iter().any(|u| u.abs() > 1e-3), "u0 {u0:?}");
    let plan = v["plan"].as_array().expect("plan rows");
    assert_eq!(plan.len(), 50, "the problem's horizon");
    assert_eq!(v["horizon"], 50);
    for row in plan {
        let r = numbers(row);
        assert_eq!(r.len(), 3);
        assert!(r.iter().all(|u| u.abs() <= 2.0 + 1e-9), "plan row {r:?} outside ±2");
    }
    assert_eq!(numbers(&plan[0]), u0, "u0 is the plan's first row");
    assert!(v["objective"].as_f64().expect("objective").is_finite());
    for t in ["solve_time_s", "assembly_time_s"] {
        let s = v[t].as_f64().expect("a number");
        assert!((0.0..10.0).contains(&s), "{t} = {s}");
    }
    assert_eq!(v["knots"], "knots(5, linear)");
    assert_eq!(v["formulation"], "dense");
    assert_eq!(v["solver"], "clarabel");
}

#[test]
fn sparse_and_dense_formulations_agree() {
    let dense = plan_json(&["--formulation", "dense"]);
    let sparse = plan_json(&["--formulation", "sparse"]);
    let partial = plan_json(&["--formulation", "partial:7"]);
    assert_eq!(sparse["formulation"], "sparse");
    let (ud, us, up) = (numbers(&dense["u0"]), numbers(&sparse["u0"]), numbers(&partial["u0"]));
    for i in 0..3 {
        assert!((ud[i] - us[i]).abs() < 1e-5, "u0 dense {ud:?} vs sparse {us:?}");
        assert!((ud[i] - up[i]).abs() < 1e-5, "u0 dense {ud:?} vs partial {up:?}");
    }
    let (jd, js) = (dense["objective"].as_f64().unwrap(), sparse["objective"].as_f64().unwrap());
    assert!((jd - js).abs() <= 1e-6 * jd.abs(), "objective dense {jd} vs sparse {js}");
    // the box solver on the dense QP (input bounds only) agrees as well
    let boxqp = plan_json(&["--formulation", "dense", "--solver", "boxqp"]);
    assert_eq!(boxqp["solver"], "boxqp");
    let ub = numbers(&boxqp["u0"]);
    for i in 0..3 {
        assert!((ud[i] - ub[i]).abs() < 1e-5, "u0 clarabel {ud:?} vs boxqp {ub:?}");
    }
}

#[test]
fn horizon_and_knots_change_the_plan() {
    let v = plan_json(&["--horizon", "20", "--knots", "3"]);
    assert_eq!(v["status"], "solved");
    assert_eq!(v["plan"].as_array().unwrap().len(), 20);
    assert_eq!(v["horizon"], 20);
    assert_eq!(v["knots"], "knots(3, linear)");
    // linear interpolation between 3 knots over 20 steps: the second differences of each input
    // vanish except at the middle knot
    let rows: Vec<Vec<f64>> = v["plan"].as_array().unwrap().iter().map(numbers).collect();
    let kinks =
        (1..19).filter(|&k| (0..3).any(|i| (rows[k + 1][i] - 2.0 * rows[k][i] + rows[k - 1][i]).abs() > 1e-9)).count();
    assert!(kinks <= 2, "{kinks} kinks in a 3-knot linear plan: {rows:?}");
    let longer = plan_json(&["--horizon", "30"]);
    assert_eq!(longer["plan"].as_array().unwrap().len(), 30);
    assert_eq!(longer["knots"], "knots(5, linear)", "the problem's knots are kept");
}

#[test]
fn the_table_output_names_the_status_and_inputs() {
    let o = ocp(&["plan", ARM, "--p", "n=3", "--x0", X0, "--goal", GOAL]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.contains("status     solved") && text.contains("u0"), "{text}");
}

#[test]
fn the_pendulum_swing_up_solves() {
    let args = ["plan", "models/pendulum.ocp", "--problem", "swingup", "--x0", "0,0", "--goal", "3.14159,0", "--json"];
    let v = run_json(&args);
    assert_eq!(v["status"], "solved", "{v}");
    let u0 = numbers(&v["u0"]);
    assert_eq!(u0.len(), 1);
    assert!(u0[0].abs() <= 2.0 + 1e-9 && u0[0].is_finite(), "u0 {u0:?}");
    assert_eq!(v["plan"].as_array().unwrap().len(), 40);
    // the table form too
    let o = ocp(&["plan", "models/pendulum.ocp", "--problem", "swingup", "--x0", "0,0", "--goal", "3.14159,0"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
}

#[test]
fn bad_arguments_are_errors_not_panics() {
    let base = ["plan", ARM, "--p", "n=3"];
    let with =
        |extra: &[&'static str]| -> Vec<&'static str> { base.iter().copied().chain(extra.iter().copied()).collect() };
    fails(&with(&["--x0", "0,0", "--goal", GOAL]), "--x0: got 2 values, but model nlink_planar has 6 states (");
    fails(&with(&["--x0", X0, "--goal", "0,0"]), "--goal: got 2 values");
    fails(&with(&["--x0", X0, "--goal", GOAL, "--problem", "nope"]), "no problem `nope`");
    fails(&with(&["--x0", X0, "--goal", GOAL, "--formulation", "banded"]), "unknown formulation `banded`");
    fails(&with(&["--x0", X0, "--goal", GOAL, "--formulation", "partial:0"]), "unknown formulation");
    fails(
        &with(&["--x0", X0, "--goal", GOAL, "--solver", "nempc", "--device", "tpu"]),
        "--device: expected cpu, gpu or auto",
    );
    fails(&with(&["--x0", X0, "--goal", GOAL, "--population", "64"]), "--population applies to the nonlinear solvers");
    fails(
        &with(&["--x0", X0, "--goal", GOAL, "--solver", "nempc", "--population", "1"]),
        "population must be at least 2",
    );
    fails(&with(&["--x0", X0, "--goal", GOAL, "--solver", "mppi", "--horizon", "0"]), "--horizon");
    // Issue #21: sizes whose arrays cannot be allocated are refused up front, with the estimate.
    fails(&with(&["--x0", X0, "--goal", GOAL, "--solver", "mppi", "--horizon", "100000"]), "GB for its arrays");
    fails(
        &with(&["--x0", X0, "--goal", GOAL, "--solver", "nempc", "--population", "1000000000"]),
        "lower the population",
    );
    fails(&with(&["--x0", X0, "--goal", GOAL, "--solver", "osqp"]), "unknown QP solver `osqp`");
    fails(&with(&["--x0", X0, "--goal", GOAL, "--horizon", "0"]), "--horizon");
    fails(&with(&["--x0", X0, "--goal", GOAL, "--discretization", "tustin"]), "unknown discretization");
    fails(&with(&["--x0", "0.1,x,0,0,0,0", "--goal", GOAL]), "--x0: value 2");
    fails(&with(&["--x0", X0, "--r", "q_nope=1,2,3"]), "no reference `q_nope`");
    fails(&with(&["--x0", X0, "--r", "q_goal=1,2"]), "reference q_goal has 3 entries");
}

#[test]
fn more_knots_than_steps_is_reported() {
    let args = ["plan", ARM, "--p", "n=3", "--x0", X0, "--goal", GOAL, "--horizon", "4", "--knots", "9", "--json"];
    let o = ocp(&args);
    let err = stderr(&o);
    assert_ne!(o.status.code(), Some(101), "panicked:\n{err}");
    // either refused up front (exit 1) or reported as a failed solve with a safe input
    if o.status.code() == Some(1) {
        assert!(err.contains("error:"), "{err}");
    } else {
        let v: Value = serde_json::from_str(stdout(&o).trim()).expect("JSON");
        assert_eq!(v["status"], "failed", "{v}");
        assert!(v["message"].as_str().unwrap().contains("do not fit"), "{v}");
        assert!(numbers(&v["u0"]).iter().all(|u| u.abs() <= 2.0), "{v}");
    }
}

/// The problem's own `solver qp(FORMULATION, SOLVER) { block, tolerance, max_iter }` is honoured:
/// `box` runs the box-QP solver, `partial` with `block` gives blocks of that many stages.
#[test]
fn the_problems_solver_words_and_settings_are_used() {
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../models/pendulum.ocp")).expect("pendulum.ocp");
    let dir = std::env::temp_dir().join(format!("ocp_plan_solver_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cases = [
        ("qp(dense, box)", "boxqp", "dense", "subject to tau in [-2, 2]"),
        ("qp(partial, clarabel) { block = 7, tolerance = 1e-9, max_iter = 100 }", "clarabel", "partial:7", ""),
        ("qp(sparse, auto)", "auto", "sparse", ""),
    ];
    for (solver, want_solver, want_formulation, bounds) in cases {
        let mut src = text.replace("solver qp(dense, clarabel)", &format!("solver {solver}"));
        if !bounds.is_empty() {
            // the box solver needs bounds on the inputs only
            src = src.replace("subject to tau in [-2, 2], q in [-10, 10]", bounds);
        }
        let file = dir.join("p.ocp");
        std::fs::write(&file, src).unwrap();
        let args =
            ["plan", file.to_str().unwrap(), "--problem", "swingup", "--x0", "0,0", "--goal", "3.14159,0", "--json"];
        let v = run_json(&args);
        assert_eq!(v["solver"], want_solver, "{solver}: {v}");
        assert_eq!(v["formulation"], want_formulation, "{solver}: {v}");
        assert_eq!(v["status"], "solved", "{solver}: {v}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

const PENDULUM: &str = "models/pendulum.ocp";

/// DDP stopped by its iteration cap says so: status `not_converged` (with the iterations in the
/// message), exit status 2, its plan still applied (inside the bounds). `run_json` checks the code.
#[test]
fn an_iteration_cap_is_not_converged_and_exits_2() {
    let args = ["plan", PENDULUM, "--problem", "swingup_limited", "--x0", "0.3,0", "--json", "--solver", "ddp"];
    let v = run_json(&args.iter().copied().chain(["--iterations", "1"]).collect::<Vec<_>>());
    assert_eq!(v["status"], "not_converged", "{v}");
    assert!(v["message"].as_str().unwrap().contains("after 1 iteration"), "{v}");
    assert!(numbers(&v["u0"]).iter().all(|u| u.abs() <= 1.0 + 1e-12), "{v}");
}

/// `--solver empc|nempc|mppi|ddp`: the JSON keys, inputs within the bounds, a finite objective that
/// is the cost of the returned plan, and the same seed giving the same answer.
#[test]
fn nonlinear_solvers_plan_the_torque_limited_swing_up() {
    let base = ["plan", PENDULUM, "--problem", "swingup_limited", "--x0", "0.3,0", "--json"];
    let mut objectives = Vec::new();
    for solver in ["nempc", "empc", "mppi", "ddp"] {
        let args: Vec<&str> =
            base.iter().copied().chain(["--solver", solver, "--population", "64", "--seed", "4"]).collect();
        let args: Vec<&str> = if solver == "ddp" {
            base.iter().copied().chain(["--solver", solver, "--iterations", "30"]).collect()
        } else {
            args
        };
        let v = run_json(&args);
        for key in ["u0", "plan", "objective", "status", "solve_time_s"] {
            assert!(v.get(key).is_some(), "{solver}: no `{key}` in {v}");
        }
        assert_eq!(v["status"], "solved", "{solver}: {v}");
        assert_eq!(v["solver"], solver);
        let plan = v["plan"].as_array().unwrap();
        assert_eq!(plan.len(), 50, "{solver}: the plan has one input per step");
        for u in plan {
            let u = u[0].as_f64().unwrap();
            assert!(u.abs() <= 1.0 + 1e-12, "{solver}: input {u} outside |τ| ≤ 1");
        }
        assert_eq!(v["u0"][0], plan[0][0]);
        let j = v["objective"].as_f64().unwrap();
        assert!(j.is_finite() && j > 0.0, "{solver}: {j}");
        if solver != "ddp" {
            assert_eq!(run_json(&args)["u0"], v["u0"], "{solver}: the same seed gives the same input");
        }
        objectives.push((solver, j));
    }
    // doing nothing from q = 0.3 costs about 51 × (π − 0.3)² ≈ 411: the optimizers do better (MPPI's
    // single weighted average from a zero nominal need not, so it only has to stay finite)
    println!("{objectives:?}");
    assert!(objectives.iter().filter(|(s, _)| *s != "mppi").all(|(_, j)| *j < 411.0), "{objectives:?}");
}

/// Whether a test may pass without a GPU adapter: unless `OCP_REQUIRE_GPU=1` (as `.ci/run`, which
/// installs lavapipe, sets it), or with `OCP_SKIP_GPU=1`.
fn gpu_optional() -> bool {
    std::env::var("OCP_SKIP_GPU").is_ok() || std::env::var("OCP_REQUIRE_GPU").as_deref() != Ok("1")
}

/// NEMPC with `--device gpu` runs on the adapter (lavapipe in CI) or says once that it falls back;
/// the same seed gives the same population, so the CPU and GPU best costs agree to f32 precision.
#[test]
fn nempc_on_the_gpu_agrees_with_the_cpu() {
    let base = ["plan", PENDULUM, "--problem", "swingup_limited", "--x0", "0.3,0", "--json", "--population", "128"];
    let cpu = run_json(&base.iter().copied().chain(["--device", "cpu"]).collect::<Vec<_>>());
    let args: Vec<&str> = base.iter().copied().chain(["--device", "gpu"]).collect();
    let o = ocp(&args);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let gpu: Value = serde_json::from_str(stdout(&o).trim()).unwrap();
    let device = gpu["device"].as_str().unwrap();
    if gpu_optional() && !device.starts_with("gpu") {
        eprintln!("no GPU adapter and OCP_REQUIRE_GPU is not 1: skipped");
        return;
    }
    assert!(device.starts_with("gpu"), "no GPU adapter ({device}): {}", stderr(&o));
    let (a, b) = (cpu["objective"].as_f64().unwrap(), gpu["objective"].as_f64().unwrap());
    assert!((a - b).abs() <= 1e-3 * a.abs(), "cpu {a} vs gpu {b}");
}

/// `solver nempc { feedback = on, ilqr_steps, cold_generations }` in the file: the plan is solved
/// (`--device auto`), `--device gpu` gives the CPU's objective to f32 precision (the same
/// population, the same gains), and a word other than on/off is a checking error.
#[test]
fn nempc_feedback_settings_are_used_and_checked() {
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../models/swingup3.ocp")).expect("swingup3.ocp");
    let dir = std::env::temp_dir().join(format!("ocp_plan_feedback_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let with = |settings: &str| {
        let src = text
            .replace("inputs knots(3, linear)", "inputs knots(25, linear)")
            .replace("generations = 1, integrator = rk4", settings);
        let file = dir.join(format!("s{}.ocp", settings.len()));
        std::fs::write(&file, src).unwrap();
        file.to_str().unwrap().to_string()
    };
    let on = with("generations = 1, integrator = rk4, feedback = on, ilqr_steps = 2, cold_generations = 3");
    let base = ["plan", on.as_str(), "--x0", "3.0,0.1,-0.1,0,0,0", "--population", "40", "--json"];
    let v = run_json(&base.iter().copied().chain(["--device", "auto"]).collect::<Vec<_>>());
    assert_eq!(v["status"], "solved", "{v}");
    assert!(v["objective"].as_f64().unwrap().is_finite());
    let cpu = run_json(&base.iter().copied().chain(["--device", "cpu"]).collect::<Vec<_>>());
    let o = ocp(&base.iter().copied().chain(["--device", "gpu"]).collect::<Vec<_>>());
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let gpu: Value = serde_json::from_str(stdout(&o).trim()).unwrap();
    if gpu["device"].as_str().unwrap().starts_with("gpu") {
        let (a, b) = (cpu["objective"].as_f64().unwrap(), gpu["objective"].as_f64().unwrap());
        assert!((a - b).abs() <= 1e-3 * a.abs(), "cpu {a} vs gpu {b}");
    } else {
        assert!(gpu_optional(), "no GPU adapter: {}", stderr(&o));
    }
    let bad = with("generations = 1, integrator = rk4, feedback = maybe");
    fails(&["plan", bad.as_str(), "--x0", "3.0,0,0,0,0,0"], "feedback");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A model too large to derive is refused after bounded work (here up front, from the size of the
/// 1000-link chain's dense cost Hessian), naming the budget and how to raise it; a budget set with
/// `--symbolic-nodes` is honoured by every command.
#[test]
fn a_model_over_the_symbolic_budget_is_refused_with_the_way_to_raise_it() {
    let x0 = vec!["0.1"; 2000].join(",");
    let err = fails(&["plan", ARM, "--p", "n=1000", "--x0", &x0], "symbolic budget");
    assert!(err.contains("--symbolic-nodes"), "{err}");
    let q = ["0.1"; 10].join(",");
    let o = ocp(&["--symbolic-nodes", "20000", "eval", ARM, "--p", "n=10", "--q", &q]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("symbolic budget") && e.contains("finishing it needs"), "{e}");
    let o = ocp(&["--symbolic-nodes", "20000000", "eval", ARM, "--p", "n=10", "--q", &q, "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
}
