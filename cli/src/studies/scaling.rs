//! `ocp experiment scaling`: EMPC, parameterized QP MPC and traditional MPC on n-link planar arms
//! (dissertation section 5.6.1–5.6.2, Figs. 5.12–5.14).
//!
//! Set-up: problem `reach` of `models/nlink_planar.ocp` with `n` links (the section 5.4.6 arms:
//! 1 kg, 0.25 m rods moving perpendicular to gravity, |τ| ≤ 2 N m, the eq. 5.3 cost with Q = 1 on
//! positions, 0.01 on velocities, R = 1e-3), control at 100 Hz with a horizon of 100 steps of
//! 0.01 s. Each trial moves the arm from a random configuration at rest to a random goal at rest
//! (angles uniform in [−π, π), from `sampling::rng::Stream`). Four controllers see the same
//! trials:
//!
//! * `MPC`: traditional MPC, one input per step, QP (sparse formulation);
//! * `QP 3 knots`: the parameterized QP MPC, 3 linearly interpolated knots (condensed);
//! * `EMPC 1 gen` / `EMPC 3 gen`: EMPC (linearized dynamics, 3 knots) with 1 and 3 generations.
//!
//! The plant is the nonlinear model integrated with RK4 at 0.005 s. Reported: the actual-cost
//! ratio (eq. 5.7) of each controller to traditional MPC per n (median and quartiles over trials;
//! box plot `scaling_cost_ratio`), and the median per-step solve time (the wall-clock time of the
//! whole controller call: linearization, QP assembly and solve, or the evolution; xy plot
//! `scaling_solve_time`, log y) per controller per n.
//!
//! Quick size: n ∈ {1, 2, 3}, 2 trials, 1.5 s simulated, horizon 30 (shorter than the
//! dissertation's 100, to stay fast), EMPC population 128. Full size: n = 1..13, 4 trials, 10 s,
//! horizon 100, population 512.

use super::StudyOptions;
use crate::controllers::{self, qp_settings, Overrides, QpOverrides};
use crate::source;
use crate::Failure;
use ocp_backends::control::Controller;
use ocp_backends::interpret;
use ocp_backends::parameterize::InputParameterization;
use ocp_backends::sampling::rng::Stream;
use ocp_backends::sim::metrics::{actual_cost_ratio, median, percentile};
use ocp_backends::sim::{simulate, Plant, Scenario, ScheduleEntry};
use ocp_dsl::ir;
use ocp_dsl::kernels::KernelOptions;
use ocp_plots::{self as plots, BoxGroup, PlotOutcome, Series};
use serde_json::json;
use std::f64::consts::PI;
use std::fmt::Write as _;
use std::sync::Arc;

const NLINK_PLANAR: &str = include_str!("../../../models/nlink_planar.ocp");

/// Control period and MPC step, seconds.
const DT: f64 = 0.01;
/// Plant integration step, seconds.
const PLANT_STEP: f64 = 0.005;
/// The seed of the random initial and goal configurations.
const SEED: u64 = 2024;
/// The controllers, in table order: label, kind.
const CONTROLLERS: [(&str, Kind); 4] = [
    ("MPC", Kind::Traditional),
    ("QP 3 knots", Kind::Knots),
    ("EMPC 1 gen", Kind::Empc(1)),
    ("EMPC 3 gen", Kind::Empc(3)),
];

#[derive(Clone, Copy, Debug)]
enum Kind {
    Traditional,
    Knots,
    Empc(usize),
}

/// The size of a run.
struct Size {
    links: Vec<usize>,
    trials: usize,
    duration: f64,
    horizon: usize,
    /// EMPC population.
    population: usize,
}

/// One closed-loop run.
struct Run {
    n: usize,
    trial: usize,
    controller: usize,
    cost: f64,
    solve_times: Vec<f64>,
    failures: usize,
    final_error: f64,
}

/// Figs. 5.12–5.14: cost ratios and solve times vs number of links (see the module doc).
pub fn scaling(o: &StudyOptions) -> Result<(), Failure> {
    let size = if o.full {
        Size { links: (1..=13).collect(), trials: 4, duration: 10.0, horizon: 100, population: 512 }
    } else {
        Size { links: vec![1, 2, 3], trials: 2, duration: 1.5, horizon: 30, population: 128 }
    };
    let mut runs = Vec::new();
    for &n in &size.links {
        let checked = crate::source::check(NLINK_PLANAR, &[("n".to_string(), n as f64)]);
        let mut program = checked.program.ok_or_else(|| Failure::new("models/nlink_planar.ocp does not check"))?;
        let pi = program
            .problems
            .iter()
            .position(|p| p.name == "reach")
            .ok_or_else(|| Failure::new("models/nlink_planar.ocp has no problem `reach`"))?;
        for trial in 0..size.trials {
            let rng = Stream::new(SEED, trial as u64, n as u64);
            let mut x0: Vec<f64> = (0..n).map(|i| PI * (2.0 * rng.uniform(i as u64) - 1.0)).collect();
            x0.extend(vec![0.0; n]);
            let goal: Vec<f64> = (0..n).map(|i| PI * (2.0 * rng.uniform((n + i) as u64) - 1.0)).collect();
            for (c, (label, kind)) in CONTROLLERS.iter().enumerate() {
                let run = run_one(&mut program, pi, *kind, &size, &x0, &goal)
                    .map_err(|e| Failure::new(format!("scaling, n = {n}, trial {trial}, {label}: {}", e.0)))?;
                runs.push(Run { n, trial, controller: c, ..run });
            }
        }
    }
    std::fs::create_dir_all(&o.out).map_err(|e| Failure::new(format!("cannot create {}: {e}", o.out.display())))?;
    write_csv(o, &runs)?;
    let summary = summary_json(o, &size, &runs);
    let path = o.out.join("summary.json");
    std::fs::write(&path, format!("{summary:#}\n"))
        .map_err(|e| Failure::new(format!("cannot write {}: {e}", path.display())))?;
    let outcome = plots_of(o, &size, &runs);
    if o.json {
        source::print(&format!("{summary}\n"));
    } else {
        source::print(&table(&size, &runs, o.full));
        source::print(&format!(
            "wrote {} plot files and scaling.csv, summary.json to {}\n",
            outcome.written.len(),
            o.out.display()
        ));
    }
    for w in &outcome.warnings {
        source::eprint(&format!("warning: {w}\n"));
    }
    Ok(())
}

/// Runs one controller from `x0` to `goal` (joint angles) at rest.
fn run_one(
    program: &mut ir::Program,
    pi: usize,
    kind: Kind,
    size: &Size,
    x0: &[f64],
    goal: &[f64],
) -> Result<Run, Failure> {
    let pb = program.problems[pi].clone();
    let model_ir = program.models[pb.model].clone();
    let params = model_ir.param_defaults();
    let refs = goal.to_vec();
    let n = goal.len();
    let cost = Arc::new(
        ocp_dsl::cost::cost_kernels(program, pi).map_err(|e| Failure::new(format!("problem {}: {e}", pb.name)))?,
    );
    let mut controller: Box<dyn Controller> = match kind {
        Kind::Traditional => qp(program, pi, &params, &refs, size.horizon, InputParameterization::Full)?,
        Kind::Knots => qp(program, pi, &params, &refs, size.horizon, InputParameterization::LinearKnots(3))?,
        Kind::Empc(generations) => {
            let over = Overrides {
                generations: Some(generations),
                population: Some(size.population),
                horizon: Some(size.horizon),
                knots: Some(3),
                seed: Some(7),
                ..Overrides::default()
            };
            controllers::build(program, pi, "empc", params.clone(), refs.clone(), &over)?.controller
        }
    };
    let plant_model = interpret(program, &model_ir, &KernelOptions { regressor: false, ..Default::default() })
        .map_err(|e| Failure::new(format!("model {}: {e}", model_ir.name)))?;
    let mut plant = Plant::new(plant_model, params.clone(), PLANT_STEP).map_err(|e| Failure::new(e.to_string()))?;
    let mut goal_state = goal.to_vec();
    goal_state.extend(vec![0.0; n]);
    let scenario = Scenario {
        duration: size.duration,
        control_period: DT,
        x0: x0.to_vec(),
        schedule: vec![ScheduleEntry { time: 0.0, references: refs.clone(), goal_state: Some(goal_state) }],
        noise: vec![],
        seed: 0,
        u_initial: None,
    };
    let r = simulate(&mut plant, controller.as_mut(), &scenario, refs.len(), &mut |_| {})
        .map_err(|e| Failure::new(e.to_string()))?;
    let last = r.t.len().saturating_sub(1);
    let final_error = (0..n).map(|j| (r.x[last * r.nx + j] - goal[j]).abs()).fold(0.0, f64::max);
    Ok(Run {
        n,
        trial: 0,
        controller: 0,
        cost: r.actual_cost(&cost, &params),
        failures: r.failures(),
        solve_times: r.solve_time_s,
        final_error,
    })
}

/// The QP MPC of problem `pi` with the given parameterization: traditional (one input per step)
/// as a sparse QP, parameterized as a condensed one.
fn qp(
    program: &mut ir::Program,
    pi: usize,
    params: &[f64],
    refs: &[f64],
    horizon: usize,
    parameterization: InputParameterization,
) -> Result<Box<dyn Controller>, Failure> {
    let formulation = match parameterization {
        InputParameterization::Full => "sparse",
        _ => "dense",
    };
    let o = QpOverrides { horizon: Some(horizon), formulation: Some(formulation.into()), ..QpOverrides::default() };
    let mut settings = qp_settings(&program.problems[pi], &o)?;
    settings.parameterization = parameterization;
    let model = controllers::interpreted(program, pi)?;
    controllers::linear_controller(program, pi, params.to_vec(), refs.to_vec(), settings, model)
}

/// Cost ratios (eq. 5.7) of controller `c` to traditional MPC over the trials of `n`.
fn ratios(runs: &[Run], n: usize, c: usize) -> Vec<f64> {
    runs.iter()
        .filter(|r| r.n == n && r.controller == c)
        .filter_map(|r| {
            let base = runs.iter().find(|b| b.n == n && b.trial == r.trial && b.controller == 0)?;
            actual_cost_ratio(r.cost, base.cost)
        })
        .collect()
}

/// Solve times of controller `c` over every step of every trial of `n`.
fn times(runs: &[Run], n: usize, c: usize) -> Vec<f64> {
    runs.iter().filter(|r| r.n == n && r.controller == c).flat_map(|r| r.solve_times.iter().copied()).collect()
}

fn summary_json(o: &StudyOptions, size: &Size, runs: &[Run]) -> serde_json::Value {
    let mut rows = Vec::new();
    for &n in &size.links {
        for (c, (label, _)) in CONTROLLERS.iter().enumerate() {
            let rs = ratios(runs, n, c);
            let ts = times(runs, n, c);
            let costs: Vec<f64> = runs.iter().filter(|r| r.n == n && r.controller == c).map(|r| r.cost).collect();
            let fails: usize = runs.iter().filter(|r| r.n == n && r.controller == c).map(|r| r.failures).sum();
            let errs: Vec<f64> = runs.iter().filter(|r| r.n == n && r.controller == c).map(|r| r.final_error).collect();
            rows.push(json!({
                "n": n,
                "controller": label,
                "costs": costs.iter().map(|v| v.is_finite().then_some(*v)).collect::<Vec<_>>(),
                "ratio_median": median(&rs),
                "ratio_q1": percentile(&rs, 25.0),
                "ratio_q3": percentile(&rs, 75.0),
                "ratios": rs,
                "solve_median_s": median(&ts),
                "solve_p99_s": percentile(&ts, 99.0),
                "failed_steps": fails,
                "final_error_max_rad": errs.iter().copied().fold(0.0, f64::max),
            }));
        }
    }
    json!({
        "study": "scaling",
        "full": o.full,
        "links": size.links,
        "trials": size.trials,
        "duration_s": size.duration,
        "horizon": size.horizon,
        "dt_s": DT,
        "controllers": CONTROLLERS.iter().map(|(l, _)| *l).collect::<Vec<_>>(),
        "rows": rows,
    })
}

fn fmt_opt(v: Option<f64>, scale: f64, digits: usize) -> String {
    v.map_or_else(|| "-".into(), |x| format!("{:.digits$}", x * scale))
}

fn table(size: &Size, runs: &[Run], full: bool) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Figs. 5.12-5.14: n-link planar arms, {} trials of {} s at 100 Hz, horizon {} x {DT} s{}",
        size.trials,
        size.duration,
        size.horizon,
        if full { "" } else { " (quick size; --full: n = 1..13, 4 trials, 10 s, horizon 100)" }
    );
    let _ = writeln!(
        s,
        "{:>3} {:<11} {:>12} {:>20} {:>16} {:>12} {:>8}",
        "n", "controller", "cost ratio", "[q1, q3]", "median solve ms", "p99 ms", "failed"
    );
    for &n in &size.links {
        for (c, (label, _)) in CONTROLLERS.iter().enumerate() {
            let rs = ratios(runs, n, c);
            let ts = times(runs, n, c);
            let fails: usize = runs.iter().filter(|r| r.n == n && r.controller == c).map(|r| r.failures).sum();
            let q = format!("[{}, {}]", fmt_opt(percentile(&rs, 25.0), 1.0, 3), fmt_opt(percentile(&rs, 75.0), 1.0, 3));
            let _ = writeln!(
                s,
                "{n:>3} {label:<11} {:>12} {q:>20} {:>16} {:>12} {fails:>8}",
                fmt_opt(median(&rs), 1.0, 3),
                fmt_opt(median(&ts), 1e3, 3),
                fmt_opt(percentile(&ts, 99.0), 1e3, 3),
            );
        }
    }
    let _ = writeln!(
        s,
        "cost ratio: actual cost (eq. 5.7) over traditional MPC's on the same trial (median over trials); \
         solve: wall-clock time of the whole controller call per step (median over all steps)."
    );
    s
}

fn write_csv(o: &StudyOptions, runs: &[Run]) -> Result<(), Failure> {
    let mut s = String::from("n,trial,controller,cost,ratio,solve_median_s,failed_steps,final_error_rad\n");
    for r in runs {
        let ratio = runs
            .iter()
            .find(|b| b.n == r.n && b.trial == r.trial && b.controller == 0)
            .and_then(|b| actual_cost_ratio(r.cost, b.cost));
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{}",
            r.n,
            r.trial,
            CONTROLLERS[r.controller].0,
            r.cost,
            ratio.map_or_else(String::new, |v| v.to_string()),
            median(&r.solve_times).map_or_else(String::new, |v| v.to_string()),
            r.failures,
            r.final_error
        );
    }
    let path = o.out.join("scaling.csv");
    std::fs::write(&path, s).map_err(|e| Failure::new(format!("cannot write {}: {e}", path.display())))
}

fn plots_of(o: &StudyOptions, size: &Size, runs: &[Run]) -> PlotOutcome {
    let mut outcome = PlotOutcome::default();
    let boxes: Vec<(String, Vec<BoxGroup>)> = CONTROLLERS
        .iter()
        .enumerate()
        .skip(1)
        .map(|(c, (label, _))| {
            let groups =
                size.links.iter().map(|&n| BoxGroup { label: n.to_string(), values: ratios(runs, n, c) }).collect();
            (label.to_string(), groups)
        })
        .collect();
    outcome.merge(plots::box_plot(
        &o.out.join("scaling_cost_ratio"),
        "Actual cost relative to traditional MPC",
        "number of links",
        "cost ratio",
        &boxes,
        Some(1.0),
        false,
    ));
    let series: Vec<Series> = CONTROLLERS
        .iter()
        .enumerate()
        .map(|(c, (label, _))| {
            let (x, y): (Vec<f64>, Vec<f64>) =
                size.links.iter().filter_map(|&n| median(&times(runs, n, c)).map(|t| (n as f64, t * 1e3))).unzip();
            Series { name: label.to_string(), x, y, dashed: false }
        })
        .collect();
    outcome.merge(plots::xy_plot(
        &o.out.join("scaling_solve_time"),
        "MPC solve time",
        "number of links",
        "median solve time (ms)",
        &series,
        true,
    ));
    outcome
}
