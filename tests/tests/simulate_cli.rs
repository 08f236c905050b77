//! `ocp simulate` and `ocp demo` end to end. The recorded trajectory is checked against
//! computations written here: one control period of the mismatched, disturbed plant integrated
//! by the test's own RK4, the actual cost (eq. 5.4) summed from the CSV, and the overshoot of
//! the first step read off the CSV.

mod common;

use common::{ocp, stderr, stdout};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// A torque-driven pendulum with a QP problem and a scenario that uses every statement.
const SRC: &str = "
model pend {
  param m = 0.5 kg, l = 0.5 m, b = 0.1, g = 9.81
  state q, qd
  input tau in [-3, 3]
  der q = qd
  der qd = (tau - b*qd - m*g*l*sin(q)) / (m*l^2)
}
problem reach for pend {
  horizon 30
  step 0.01
  reference q_goal = 0
  minimize 10*(q - q_goal)^2 + 0.1*qd^2 + 0.01*tau^2 + 0.1*(tau - prev(tau))^2
  inputs knots(4)
  solver qp(dense)
}
scenario steps for reach {
  duration 2
  initial q = 0, qd = 0
  at 0 q_goal = 0.5
  at 1 q_goal = -0.3
  mismatch m *= 1.2
  disturbance tau = 0.05 * sin(2*pi*t)
  noise q = 0.0005
  control_rate 100
  plant_rate 1000
  seed 3
}
";

fn dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join("ocp-simulate-tests").join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

fn csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).expect("csv");
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().expect("header").split(',').map(str::to_string).collect();
    let rows =
        lines.map(|l| l.split(',').map(|v| v.parse::<f64>().unwrap_or(f64::NAN)).collect::<Vec<f64>>()).collect();
    (header, rows)
}

/// ẋ of the plant: m × 1.2 and the disturbance added to τ.
fn plant_xdot(t: f64, x: [f64; 2], tau: f64) -> [f64; 2] {
    let (m, l, b, g) = (0.5 * 1.2, 0.5, 0.1, 9.81);
    let u = tau + 0.05 * (2.0 * std::f64::consts::PI * t).sin();
    [x[1], (u - b * x[1] - m * g * l * x[0].sin()) / (m * l * l)]
}

fn rk4_period(t0: f64, mut x: [f64; 2], tau: f64) -> [f64; 2] {
    let h = 1e-3;
    for s in 0..10 {
        let t = t0 + s as f64 * h;
        let k1 = plant_xdot(t, x, tau);
        let k2 = plant_xdot(t + 0.5 * h, [x[0] + 0.5 * h * k1[0], x[1] + 0.5 * h * k1[1]], tau);
        let k3 = plant_xdot(t + 0.5 * h, [x[0] + 0.5 * h * k2[0], x[1] + 0.5 * h * k2[1]], tau);
        let k4 = plant_xdot(t + h, [x[0] + h * k3[0], x[1] + h * k3[1]], tau);
        for i in 0..2 {
            x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
    x
}

#[test]
fn simulate_records_the_scenario_and_its_metrics() {
    let d = dir("qp");
    let file = d.join("pend.ocp");
    std::fs::write(&file, SRC).unwrap();
    let out = d.join("run");
    let o = ocp(&["simulate", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let j: Value = serde_json::from_str(&stdout(&o)).expect("json");
    assert_eq!(j["controller"], "qp");
    assert_eq!(j["scenario"], "steps");
    assert_eq!(j["steps"], 200);
    for f in ["trajectory.csv", "summary.json", "states.svg", "states.png", "inputs.svg", "solve_times.svg"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let (header, rows) = csv(&out.join("trajectory.csv"));
    assert_eq!(header, ["t", "q", "qd", "tau", "q_goal", "solve_time_s", "status"]);
    assert_eq!(rows.len(), 201);
    // Each control period of the plant: the test's RK4 with the mismatch and the disturbance.
    for k in [0, 57, 150, 199] {
        let (t, x, tau) = (rows[k][0], [rows[k][1], rows[k][2]], rows[k][3]);
        let want = rk4_period(t, x, tau);
        let got = [rows[k + 1][1], rows[k + 1][2]];
        for i in 0..2 {
            assert!((got[i] - want[i]).abs() < 1e-10, "step {k}: {got:?} vs {want:?}");
        }
    }
    // The actual cost: the stage cost summed over the steps, u_{-1} = 0.
    let mut cost = 0.0;
    let mut prev = 0.0;
    for r in &rows[..200] {
        let (q, qd, tau, goal) = (r[1], r[2], r[3], r[4]);
        cost += 10.0 * (q - goal).powi(2) + 0.1 * qd * qd + 0.01 * tau * tau + 0.1 * (tau - prev).powi(2);
        prev = tau;
    }
    let reported = j["actual_cost"].as_f64().unwrap();
    assert!((reported - cost).abs() < 1e-9 * cost, "{reported} vs {cost}");
    // The commands switch at t = 1 s; the first step's overshoot read off the samples.
    assert_eq!(rows[99][4], 0.5);
    assert_eq!(rows[100][4], -0.3);
    let peak = rows[..100].iter().map(|r| r[1]).fold(f64::MIN, f64::max);
    let overshoot = (100.0 * (peak - 0.5) / 0.5).max(0.0);
    let step0 = &j["channels"][0]["steps"][0];
    assert!((step0["overshoot_percent"].as_f64().unwrap() - overshoot).abs() < 1e-9, "{step0}");
    assert_eq!(j["channels"][0]["name"], "q");
    // ∫|r − q| dt by the trapezoid rule over the control instants.
    let iae: f64 = (0..199)
        .map(|k| {
            0.5 * (rows[k + 1][0] - rows[k][0])
                * ((rows[k][4] - rows[k][1]).abs() + (rows[k + 1][4] - rows[k + 1][1]).abs())
        })
        .sum();
    assert!((j["channels"][0]["iae"].as_f64().unwrap() - iae).abs() < 1e-9, "{iae}");
    assert!(j["solve_time_s"]["median"].as_f64().unwrap() > 0.0);
    assert_eq!(j["failures"], 0);
    // The table form.
    let o = ocp(&["simulate", file.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let s = stdout(&o);
    assert!(s.contains("rise 10-90 s") && s.contains("actual cost") && s.contains("solve time"), "{s}");
}

#[test]
fn simulate_runs_a_nonlinear_controller_and_rejects_bad_input() {
    let d = dir("nonlinear");
    let file = d.join("pend.ocp");
    std::fs::write(&file, SRC).unwrap();
    let f = file.to_str().unwrap();
    let out = d.join("nempc");
    let o = ocp(&[
        "simulate",
        f,
        "--controller",
        "nempc",
        "--population",
        "64",
        "--duration",
        "0.3",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let j: Value = serde_json::from_str(&stdout(&o)).expect("json");
    assert_eq!(j["controller"], "nempc");
    assert_eq!(j["steps"], 30);
    assert!(j["actual_cost"].as_f64().unwrap().is_finite());
    for (args, needle) in [
        (vec!["--controller", "lqr"], "unknown"),
        (vec!["--scenario", "nope"], "no scenario"),
        (vec!["--duration=-1"], "--duration"),
        // Issue #21: once aborted the process ("memory allocation of 400000000000008 bytes failed").
        (vec!["--duration", "1e12"], "GB in memory"),
        (vec!["--duration", "1e8"], "shorten the duration"),
        (vec!["--plant-rate", "0"], "plant rate"),
        (vec!["--p", "zz=1"], "unknown parameter"),
    ] {
        let mut a = vec!["simulate", f, "--out", out.to_str().unwrap()];
        a.extend(args);
        let o = ocp(&a);
        assert_eq!(o.status.code(), Some(1), "{a:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{a:?}: {}", stderr(&o));
    }
    // An output folder inside a file (issue #21): refused before the run, for simulate and demo.
    let file_as_dir = d.join("a_file");
    std::fs::write(&file_as_dir, "x").unwrap();
    let inside = file_as_dir.join("sub");
    for args in [
        vec!["simulate", f, "--duration", "100", "--out", inside.to_str().unwrap()],
        vec!["demo", "--out", inside.to_str().unwrap()],
    ] {
        let o = ocp(&args);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains("not a writable directory"), "{args:?}: {}", stderr(&o));
        // Refused before the run: nothing was simulated, so nothing was printed.
        assert!(!stdout(&o).contains("wall"), "{args:?}: ran first:\n{}", stdout(&o));
    }
    let bad = d.join("bad.ocp");
    std::fs::write(&bad, "model m { state x\n der x = y }").unwrap();
    let o = ocp(&["simulate", bad.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
}

#[test]
fn demo_runs_both_controllers_on_the_orange_arm() {
    let out = dir("demo");
    // A short hold keeps the test quick; the README's `ocp demo` holds each command 4 s.
    let o = ocp(&["demo", "--hold", "0.3", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let s = stdout(&o);
    assert!(s.contains("Table 4.3") && s.contains("qp") && s.contains("nempc"), "{s}");
    assert!(s.contains("steady-state error") && s.contains("actual cost"), "{s}");
    for f in ["joint_angles.svg", "qp/trajectory.csv", "nempc/summary.json", "nempc/states.png"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let j: Value = serde_json::from_str(&std::fs::read_to_string(out.join("qp/summary.json")).unwrap()).unwrap();
    assert_eq!(j["channels"].as_array().map(|c| c.len()), Some(6));
    assert_eq!(j["failures"], 0, "{j}");
}

/// A one-link arm (a chain, torque-driven) for the joint-torque disturbance.
const ARM: &str = "
model arm1 {
  param m = 1 kg, l = 0.25 m, k = 4
  input tau in [-2, 2]
  gravity [0, -9.81, 0]
  chain { revolute { a = l, mass = m, com = [-l/2, 0, 0], spring = k } }
  actuator torque(tau)
}
problem reach for arm1 {
  horizon 20
  step 0.01
  reference q_goal = [0.3]
  minimize |q - q_goal|^2 + 0.01*|qd|^2 + 0.001*tau^2
  inputs knots(3)
  solver qp
}
scenario offset for reach {
  duration 0.5
  DISTURBANCE
}
";

#[test]
fn a_joint_torque_disturbance_acts_like_the_same_torque_on_a_torque_input() {
    let d = dir("joint_torque");
    let run = |name: &str, stmt: &str| {
        let file = d.join(format!("{name}.ocp"));
        std::fs::write(&file, ARM.replace("DISTURBANCE", stmt)).unwrap();
        let out = d.join(name);
        let o = ocp(&["simulate", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--json"]);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        csv(&out.join("trajectory.csv")).1
    };
    // A spring of stiffness k = 4 whose equilibrium is offset by 0.1 rad: k·q₀ on the joint.
    let on_joint = run("joint", "disturbance q = k * 0.1 + 0.2*sin(3*t)");
    let on_input = run("input", "disturbance tau = k * 0.1 + 0.2*sin(3*t)");
    let none = run("none", "");
    assert_eq!(on_joint.len(), on_input.len());
    for (a, b) in on_joint.iter().zip(&on_input) {
        for (x, y) in a[..3].iter().zip(&b[..3]) {
            assert!((x - y).abs() < 1e-12, "{a:?} vs {b:?}");
        }
    }
    assert!((on_joint[50][1] - none[50][1]).abs() > 1e-3, "the disturbance has an effect");
    // A free-form model has no joints: `disturbance x` is an error naming the inputs.
    let bad = d.join("bad.ocp");
    std::fs::write(&bad, SRC.replace("  noise q = 0.0005\n", "  disturbance q = 1\n")).unwrap();
    let o = ocp(&["simulate", bad.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("unknown input"), "{}", stderr(&o));
}
