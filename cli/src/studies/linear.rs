//! The linear-MPC studies of dissertation section 5.3: `knots` (Fig. 5.2), `horizon` (Fig. 5.3) and
//! `robustness` (Tables 5.1 and 5.2 with the normalized cost of Fig. 5.4).
//!
//! The dissertation optimized with MATLAB's fmincon (nonlinear MPC). Here every controller is this
//! toolchain's linear MPC: at each 10 ms control step the model is re-linearized about the measured
//! state and the last input, discretized by zero-order hold at dt = 0.01 s, and the condensed QP is
//! solved (`auto`: boxqp where it applies, else Clarabel). The plant is the same model integrated
//! by RK4 at 1 ms steps (2 ms for the Puma), with its own (true) parameters.
//!
//! # `knots` and `horizon` (section 5.3.3)
//!
//! Three robots, each driven for 1 s (H = 100 control steps at 100 Hz) from a random initial
//! position at rest to a random goal position at rest:
//!
//! * *linear pendulum*: `models/pendulum_nogravity.ocp` (m = l = 1, b = 0.1, g = 0), angles uniform
//!   in [−π/2, π/2], |τ| ≤ 10 N m;
//! * *nonlinear pendulum*: `models/pendulum.ocp` (m = l = 0.5, b = 0.1, g = 9.81; q from the
//!   downward vertical), angles uniform in [−π/2, π/2], |τ| ≤ 10 N m;
//! * *Puma 560*: `models/puma560.ocp` (rigid, with gravity), every joint uniform in [−0.5, 0.5] rad
//!   (a modest range, so that the linearization stays sane), torques unbounded.
//!
//! The pendulums' cost is ℓ = 10 (q − q_goal)² + 0.1 q̇² + 0.01 τ² with the same state terms as
//! terminal cost; the Puma's is Σ_i 10 (q_i − q_goal,i)² + 0.1 q̇_i² + 10⁻³ τ_i². The torque limits
//! replace the model files' ±2 N m, under which a 1 s move of up to π rad would be saturated
//! throughout. The actual cost (eq. 5.4) sums ℓ over the 100 applied steps; each trial's cost is
//! divided by that of traditional MPC (one input per step) with a horizon of 50 (eq. 5.7).
//! `knots` varies the number of linearly interpolated knots over the 50-step horizon (one knot is
//! a single input held over the horizon); `horizon` varies the horizon of traditional MPC. Trials
//! use the deterministic streams of `ocp_backends::sampling::rng` (seed 5302), so runs repeat.
//!
//! # `robustness` (section 5.3.5)
//!
//! The nonlinear pendulum (m = l = 0.5, b = 0.1, g = 9.81) steps from rest at q = π − 1 to the
//! upright q = π over 3 s, |τ| ≤ 5 N m (above m g l = 2.45 N m, so the step is not saturated
//! throughout), with the pendulum cost above but a velocity weight of 0.01 instead of 0.1: with
//! 0.1 the nominal responses are overdamped (no overshoot even at multiplier 0.9 for traditional
//! MPC) and the 2-knot controller's overshoot is not monotonic in the multiplier (it lags, rising
//! in over 1 s at 0.7); with 0.01 traditional MPC overshoots by about 1.5 % at multiplier 1, a
//! little less than the dissertation's 3–4 %. (At multipliers 0.5 and 0.6, `--full` only, the
//! 2-knot controller loses the pendulum — it never reaches 90 % of the step and its normalized
//! cost explodes, like the dissertation's omitted 0.5/0.6 points of Fig. 5.4.) The controller's model has m and l multiplied by the
//! error multiplier (the plant keeps the true values); the controllers are 2, 4 and 8 knots and
//! traditional MPC, all with horizon 50. Reported: percent overshoot and 10–90 % rise time of q,
//! and the normalized cost (eq. 5.8: the actual cost, evaluated with the nominal parameters, over
//! the same controller's at multiplier 1), printed next to the dissertation's Tables 5.1 and 5.2.

use super::StudyOptions;
use crate::controllers::{qp_settings, QpOverrides};
use crate::Failure;
use ocp_backends::interpret;
use ocp_backends::parameterize::{interpolation_matrix, InputParameterization};
use ocp_backends::sampling::rng::Stream;
use ocp_backends::sim::metrics::{self, StepRules};
use ocp_backends::sim::{simulate, Plant, Scenario, ScheduleEntry, SimResult};
use ocp_dsl::cost::CostKernels;
use ocp_dsl::ir;
use ocp_dsl::kernels::KernelOptions;
use ocp_plots::{box_plot, xy_plot, BoxGroup, PlotOutcome, Series};
use rayon::prelude::*;
use serde_json::{json, Value};
use std::f64::consts::PI;
use std::fmt::Write as _;
use std::path::Path;
use std::sync::Arc;

/// The problem appended to both pendulum models (`MODEL` is replaced by the model's name).
const PENDULUM_PROBLEM: &str = "
problem study for MODEL {
  horizon 50
  step 0.01
  reference q_goal = 0
  minimize 10*(q - q_goal)^2 + 0.1*qd^2 + 0.01*tau^2
  terminal 10*(q - q_goal)^2 + 0.1*qd^2
  inputs knots(4, linear)
  solver qp(dense, auto)
}
";

/// The problem appended to the Puma 560 model.
const PUMA_PROBLEM: &str = "
problem study for puma560 {
  horizon 50
  step 0.01
  reference q_goal = zeros(6)
  let e_q = q_goal - q
  let e_qd = zeros(6) - qd
  let e_tau = zeros(6) - tau
  minimize quad(e_q, 10) + quad(e_qd, 0.1) + quad(e_tau, 1e-3)
  terminal quad(e_q, 10) + quad(e_qd, 0.1)
  inputs knots(4, linear)
  solver qp(dense, auto)
}
";

/// The dissertation's Table 5.1 (percent overshoot), rows = multipliers 0.5..1.5, columns = 2, 4,
/// 8 knots and traditional MPC, in the column order of the extracted text.
const TABLE_5_1: [[f64; 4]; 11] = [
    [37.7, 43.5, 40.2, 40.3],
    [26.5, 31.1, 29.3, 29.3],
    [18.6, 22.0, 19.8, 20.8],
    [12.1, 14.6, 12.3, 13.8],
    [6.88, 8.64, 6.78, 8.13],
    [3.05, 4.17, 2.96, 3.89],
    [0.772, 1.3, 0.732, 1.18],
    [0.0252, 0.0919, 0.0171, 0.0729],
    [0.0, 0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0, 0.0],
];

/// The dissertation's Table 5.2 (rise time in s), same layout as [`TABLE_5_1`].
const TABLE_5_2: [[f64; 4]; 11] = [
    [0.85, 0.28, 0.41, 0.30],
    [0.65, 0.29, 0.36, 0.30],
    [0.56, 0.30, 0.35, 0.31],
    [0.54, 0.31, 0.36, 0.32],
    [0.54, 0.34, 0.38, 0.35],
    [0.59, 0.38, 0.43, 0.39],
    [0.67, 0.44, 0.50, 0.45],
    [0.78, 0.54, 0.60, 0.55],
    [0.89, 0.66, 0.71, 0.67],
    [0.96, 0.76, 0.81, 0.77],
    [1.02, 0.84, 0.88, 0.85],
];

/// Seed of the random initial and goal states.
const SEED: u64 = 5302;
/// Control period and model step in seconds.
const DT: f64 = 0.01;
/// The long horizon of the baseline (and of every parameterized controller).
const HORIZON: usize = 50;

/// One robot of the studies: its model source with the study problem, sampling range and limits.
struct Robot {
    label: &'static str,
    source: String,
    /// Symmetric torque limit (∞: none).
    torque: f64,
    /// Half-width of the uniform range of each joint's initial and goal angle.
    range: f64,
    /// Plant integration step.
    plant_step: f64,
}

fn robots() -> Vec<Robot> {
    let nogravity = include_str!("../../../models/pendulum_nogravity.ocp");
    let pendulum = include_str!("../../../models/pendulum.ocp");
    let puma = include_str!("../../../models/puma560.ocp");
    vec![
        Robot {
            label: "linear pendulum",
            source: format!("{nogravity}\n{}", PENDULUM_PROBLEM.replace("MODEL", "pendulum_nogravity")),
            torque: 10.0,
            range: PI / 2.0,
            plant_step: 0.001,
        },
        Robot {
            label: "nonlinear pendulum",
            source: format!("{pendulum}\n{}", PENDULUM_PROBLEM.replace("MODEL", "pendulum")),
            torque: 10.0,
            range: PI / 2.0,
            plant_step: 0.001,
        },
        Robot {
            label: "Puma 560",
            source: format!("{puma}\n{PUMA_PROBLEM}"),
            torque: f64::INFINITY,
            range: 0.5,
            plant_step: 0.002,
        },
    ]
}

/// A checked program with the study problem and what every run of it needs.
struct Setup {
    program: ir::Program,
    pi: usize,
    model: ir::Model,
    problem: ir::Problem,
    /// The model's nominal parameters.
    params: Vec<f64>,
    cost: Arc<CostKernels>,
    input_bounds: Vec<(f64, f64)>,
    /// Number of joints (the first `nq` states are positions, the next `nq` velocities).
    nq: usize,
}

impl Setup {
    fn load(label: &str, source: &str, torque: f64) -> Result<Setup, Failure> {
        let checked = crate::source::check(source, &[]);
        let Some(mut program) = checked.program else {
            let msgs: Vec<String> = checked.diagnostics.iter().map(|d| format!("{d:?}")).collect();
            return Err(Failure::new(format!("{label}: the study's model does not check: {}", msgs.join("; "))));
        };
        let pi = program
            .problems
            .iter()
            .position(|p| p.name == "study")
            .ok_or_else(|| Failure::new(format!("{label}: no study problem")))?;
        let problem = program.problems[pi].clone();
        let model = program.models[problem.model].clone();
        let params: Vec<f64> = model.params.iter().map(|p| p.default).collect();
        let cost =
            ocp_dsl::cost::cost_kernels(&mut program, pi).map_err(|e| Failure::new(format!("{label}: cost: {e}")))?;
        let nx = model.states.vars.len();
        let nu = model.inputs.vars.len();
        if nx != 2 * nu || problem.references.len() != nu {
            return Err(Failure::new(format!("{label}: expected states [q, qd] and a goal per joint")));
        }
        Ok(Setup {
            pi,
            input_bounds: vec![(-torque, torque); nu],
            model,
            problem,
            params,
            cost: Arc::new(cost),
            nq: nu,
            program,
        })
    }

    /// Runs controller `c` whose model has parameters `ctrl_params` against the true plant from
    /// rest at `q0` to rest at `q_goal` for `duration` seconds.
    fn run(
        &self,
        c: Ctrl,
        ctrl_params: &[f64],
        q0: &[f64],
        q_goal: &[f64],
        duration: f64,
        plant_step: f64,
    ) -> Result<SimResult, Failure> {
        let mut program = self.program.clone();
        let pb = &self.problem;
        let mut settings = qp_settings(pb, &QpOverrides { horizon: Some(c.horizon), ..Default::default() })?;
        settings.parameterization = c.param;
        settings.input_bounds.clone_from(&self.input_bounds);
        interpolation_matrix(c.param, c.horizon).map_err(|e| Failure::new(format!("{}: {e}", c.label())))?;
        let opts = KernelOptions { regressor: false, ..KernelOptions::default() };
        let model_err = |e: ocp_dsl::kernels::KernelError| Failure::new(format!("model {}: {e}", self.model.name));
        let ctrl_model = interpret(&mut program, &self.model, &opts).map_err(model_err)?;
        let plant_model = interpret(&mut program, &self.model, &opts).map_err(model_err)?;
        let nr = self.problem.references.len();
        let mut controller = crate::controllers::linear_controller(
            &mut program,
            self.pi,
            ctrl_params.to_vec(),
            q_goal.to_vec(),
            settings,
            ctrl_model,
        )
        .map_err(|e| Failure::new(format!("{}: {}", c.label(), e.0)))?;
        let mut plant =
            Plant::new(plant_model, self.params.clone(), plant_step).map_err(|e| Failure::new(e.to_string()))?;
        let mut x0 = q0.to_vec();
        x0.extend(std::iter::repeat_n(0.0, self.nq));
        let scenario = Scenario {
            duration,
            control_period: DT,
            x0,
            schedule: vec![ScheduleEntry { time: 0.0, references: q_goal.to_vec(), goal_state: None }],
            noise: vec![],
            seed: 0,
            u_initial: None,
        };
        simulate(&mut plant, controller.as_mut(), &scenario, nr, &mut |_| {}).map_err(|e| Failure::new(e.to_string()))
    }

    /// Eq. 5.4 with the nominal parameters; NaN for a run that diverged.
    fn actual_cost(&self, r: &SimResult) -> f64 {
        if r.aborted.is_some() {
            return f64::NAN;
        }
        r.actual_cost(&self.cost, &self.params)
    }
}

/// A linear-MPC controller of the studies.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Ctrl {
    horizon: usize,
    param: InputParameterization,
}

impl Ctrl {
    fn traditional(horizon: usize) -> Ctrl {
        Ctrl { horizon, param: InputParameterization::Full }
    }

    /// `k` linear knots over the long horizon (one knot: one input held over the horizon).
    fn knots(k: usize) -> Ctrl {
        let param = if k == 1 { InputParameterization::Hold(1) } else { InputParameterization::LinearKnots(k) };
        Ctrl { horizon: HORIZON, param }
    }

    fn label(&self) -> String {
        match self.param {
            InputParameterization::Full if self.horizon == HORIZON => "traditional".into(),
            InputParameterization::Full => format!("T = {}", self.horizon),
            InputParameterization::Hold(1) => "1 knot".into(),
            InputParameterization::LinearKnots(k)
            | InputParameterization::CubicKnots(k)
            | InputParameterization::Hold(k) => {
                format!("{k} knots")
            }
        }
    }
}

fn fmt_num(v: f64) -> String {
    if !v.is_finite() {
        "—".into()
    } else if v == 0.0 {
        "0".into()
    } else if v.abs() >= 10.0 {
        format!("{v:.1}")
    } else if v.abs() >= 0.01 {
        format!("{v:.3}")
    } else {
        format!("{v:.2e}")
    }
}

fn opt_json(v: Option<f64>) -> Value {
    match v {
        Some(x) if x.is_finite() => json!(x),
        _ => Value::Null,
    }
}

fn prepare_out(o: &StudyOptions) -> Result<(), Failure> {
    std::fs::create_dir_all(&o.out).map_err(|e| Failure::new(format!("{}: {e}", o.out.display())))
}

fn write_file(path: &Path, text: &str) -> Result<(), Failure> {
    std::fs::write(path, text).map_err(|e| Failure::new(format!("{}: {e}", path.display())))
}

fn report_plots(outcome: &PlotOutcome) {
    for w in &outcome.warnings {
        eprintln!("warning: {w}");
    }
}

fn finish(o: &StudyOptions, summary: &Value, text: &str) -> Result<(), Failure> {
    let pretty = serde_json::to_string_pretty(summary).map_err(|e| Failure::new(e.to_string()))?;
    write_file(&o.out.join("summary.json"), &format!("{pretty}\n"))?;
    if o.json {
        crate::source::print(&format!("{summary}\n"));
    } else {
        crate::source::print(text);
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// knots and horizon

/// Which ratio study.
#[derive(Clone, Copy, PartialEq)]
enum RatioStudy {
    Knots,
    Horizon,
}

impl RatioStudy {
    fn name(self) -> &'static str {
        match self {
            RatioStudy::Knots => "knots",
            RatioStudy::Horizon => "horizon",
        }
    }

    /// The varied values and their controllers.
    fn values(self, full: bool) -> Vec<(usize, Ctrl)> {
        match (self, full) {
            (RatioStudy::Knots, false) => [1, 2, 3, 4, 6, 8].iter().map(|&k| (k, Ctrl::knots(k))).collect(),
            (RatioStudy::Knots, true) => (1..=10).chain([12, 15, 20, 25]).map(|k| (k, Ctrl::knots(k))).collect(),
            (RatioStudy::Horizon, false) => [5, 10, 20, 30, 40].iter().map(|&t| (t, Ctrl::traditional(t))).collect(),
            (RatioStudy::Horizon, true) => (1..=9).map(|i| (5 * i, Ctrl::traditional(5 * i))).collect(),
        }
    }
}

/// Trials per robot (pendulums, Puma).
fn trials(full: bool) -> [usize; 3] {
    if full {
        [30, 30, 12]
    } else {
        [6, 6, 2]
    }
}

/// Random start and goal of `trial` (positions, at rest).
fn random_move(trial: usize, nq: usize, range: f64) -> (Vec<f64>, Vec<f64>) {
    let s = Stream::new(SEED, trial as u64, nq as u64);
    let draw = |slot: u64| range * (2.0 * s.uniform(slot) - 1.0);
    let q0 = (0..nq).map(|j| draw(j as u64)).collect();
    let qg = (0..nq).map(|j| draw((nq + j) as u64)).collect();
    (q0, qg)
}

struct Run {
    cost: f64,
    failures: usize,
    solve_s: f64,
}

fn ratio_study(o: &StudyOptions, study: RatioStudy) -> Result<(), Failure> {
    prepare_out(o)?;
    let values = study.values(o.full);
    let counts = trials(o.full);
    let mut robots_json = Vec::new();
    let mut csv = String::from("robot,trial,controller,value,actual_cost,baseline_cost,ratio,failed_steps\n");
    let mut series: Vec<(String, Vec<BoxGroup>)> = Vec::new();
    let mut table: Vec<(String, Vec<[f64; 3]>)> = Vec::new();
    let mut total_steps_failed = 0;
    for (robot, &n) in robots().iter().zip(&counts) {
        let setup = Setup::load(robot.label, &robot.source, robot.torque)?;
        let mut ctrls: Vec<Ctrl> = vec![Ctrl::traditional(HORIZON)];
        ctrls.extend(values.iter().map(|(_, c)| *c));
        let jobs: Vec<(usize, usize)> = (0..n).flat_map(|t| (0..ctrls.len()).map(move |c| (t, c))).collect();
        let runs: Vec<Run> = jobs
            .par_iter()
            .map(|&(t, ci)| {
                let (q0, qg) = random_move(t, setup.nq, robot.range);
                let r = setup.run(ctrls[ci], &setup.params, &q0, &qg, 1.0, robot.plant_step)?;
                Ok(Run { cost: setup.actual_cost(&r), failures: r.failures(), solve_s: r.solve_time_s.iter().sum() })
            })
            .collect::<Result<_, Failure>>()?;
        let per = ctrls.len();
        let mut groups = Vec::new();
        let mut boxes = Vec::new();
        let mut rows = Vec::new();
        for (vi, (value, c)) in values.iter().enumerate() {
            let mut ratios = Vec::with_capacity(n);
            for t in 0..n {
                let base = &runs[t * per];
                let run = &runs[t * per + vi + 1];
                let ratio = metrics::actual_cost_ratio(run.cost, base.cost).unwrap_or(f64::NAN);
                total_steps_failed += run.failures;
                let _ = writeln!(
                    csv,
                    "{},{t},{},{value},{},{},{},{}",
                    robot.label,
                    c.label(),
                    run.cost,
                    base.cost,
                    ratio,
                    run.failures
                );
                ratios.push(ratio);
            }
            let q = |p: f64| metrics::percentile(&ratios, p).unwrap_or(f64::NAN);
            let (q1, med, q3) = (q(25.0), q(50.0), q(75.0));
            rows.push([med, q1, q3]);
            groups.push(json!({
                study.name(): value,
                "controller": c.label(),
                "median": opt_json(Some(med)),
                "q1": opt_json(Some(q1)),
                "q3": opt_json(Some(q3)),
                "min": opt_json(Some(q(0.0))),
                "max": opt_json(Some(q(100.0))),
                "ratios": ratios.iter().map(|r| opt_json(Some(*r))).collect::<Vec<_>>(),
                "failed_steps": (0..n).map(|t| runs[t * per + vi + 1].failures).sum::<usize>(),
            }));
            boxes.push(BoxGroup { label: value.to_string(), values: ratios });
        }
        let solve: f64 = runs.iter().map(|r| r.solve_s).sum();
        let steps = (runs.len() * 100).max(1);
        robots_json.push(json!({
            "robot": robot.label,
            "trials": n,
            "baseline_costs": (0..n).map(|t| opt_json(Some(runs[t * per].cost))).collect::<Vec<_>>(),
            "baseline_failed_steps": (0..n).map(|t| runs[t * per].failures).sum::<usize>(),
            "mean_solve_ms": 1e3 * solve / steps as f64,
            "groups": groups,
        }));
        series.push((robot.label.to_string(), boxes));
        table.push((robot.label.to_string(), rows));
    }
    write_file(&o.out.join(format!("{}.csv", study.name())), &csv)?;
    let (fig, title, x_label, y_label) = match study {
        RatioStudy::Knots => (
            "fig5_2_knots",
            "Actual cost ratio: parameterized MPC (horizon 50) / traditional MPC (horizon 50)",
            "number of knots",
            "actual cost ratio",
        ),
        RatioStudy::Horizon => (
            "fig5_3_horizon",
            "Actual cost ratio: traditional MPC (horizon T) / traditional MPC (horizon 50)",
            "horizon T (steps)",
            "actual cost ratio",
        ),
    };
    let outcome = box_plot(&o.out.join(fig), title, x_label, y_label, &series, Some(1.0), false);
    report_plots(&outcome);

    let mut text = String::new();
    let _ = writeln!(
        text,
        "{} (dissertation {}): linear MPC (re-linearized every step, ZOH, condensed QP) instead of the \
         dissertation's fmincon",
        study.name(),
        if study == RatioStudy::Knots { "Fig. 5.2" } else { "Fig. 5.3" }
    );
    let _ = writeln!(
        text,
        "1 s from rest to rest at 100 Hz (H = 100, dt = 0.01); actual cost (eq. 5.4) over traditional MPC with \
         horizon 50 (eq. 5.7); trials: {} / {} / {}{}",
        counts[0],
        counts[1],
        counts[2],
        if o.full { "" } else { " (quick size; --full for more)" }
    );
    let _ = writeln!(text, "cells: median [first quartile, third quartile] over trials");
    let col = 30;
    let _ = write!(text, "{:>8}", if study == RatioStudy::Knots { "knots" } else { "T" });
    for (label, _) in &table {
        let _ = write!(text, "  {label:>col$}");
    }
    text.push('\n');
    for (vi, (value, _)) in values.iter().enumerate() {
        let _ = write!(text, "{value:>8}");
        for (_, rows) in &table {
            let [m, a, b] = rows[vi];
            let cell = format!("{} [{}, {}]", fmt_num(m), fmt_num(a), fmt_num(b));
            let _ = write!(text, "  {cell:>col$}");
        }
        text.push('\n');
    }
    if total_steps_failed > 0 {
        let _ = writeln!(text, "note: {total_steps_failed} control steps did not solve (a safe input was applied)");
    }
    let _ = writeln!(text, "wrote {}.csv, {fig}.svg/.png, summary.json into {}", study.name(), o.out.display());
    let summary = json!({
        "study": study.name(),
        "full": o.full,
        "method": "linear MPC re-linearized about the measured state every step, ZOH, condensed QP",
        "dt": DT,
        "steps": 100,
        "baseline": "traditional MPC, horizon 50",
        "robots": robots_json,
    });
    finish(o, &summary, &text)
}

/// Fig. 5.2: actual cost ratio of parameterized MPC with K knots to traditional MPC.
pub fn knots(o: &StudyOptions) -> Result<(), Failure> {
    ratio_study(o, RatioStudy::Knots)
}

/// Fig. 5.3: actual cost ratio of traditional MPC with horizon T to traditional MPC with T = 50.
pub fn horizon(o: &StudyOptions) -> Result<(), Failure> {
    ratio_study(o, RatioStudy::Horizon)
}

// ---------------------------------------------------------------------------------------------
// robustness

/// Start and goal of the robustness step (rad) and its length (s).
const STEP_FROM: f64 = PI - 1.0;
const STEP_TO: f64 = PI;
const STEP_DURATION: f64 = 3.0;
const STEP_TORQUE: f64 = 5.0;
/// The weight of q̇² in the robustness cost (the `knots` pendulums use 0.1).
const STEP_QD_WEIGHT: f64 = 0.01;

struct StepRun {
    overshoot: Option<f64>,
    rise: Option<f64>,
    cost: f64,
    failures: usize,
}

/// Tables 5.1 and 5.2: overshoot, rise time and normalized cost under an error multiplier on the
/// controller model's mass and length.
pub fn robustness(o: &StudyOptions) -> Result<(), Failure> {
    prepare_out(o)?;
    let pendulum = include_str!("../../../models/pendulum.ocp");
    let prob = PENDULUM_PROBLEM.replace("MODEL", "pendulum").replace("0.1*qd^2", &format!("{STEP_QD_WEIGHT}*qd^2"));
    let source = format!("{pendulum}\n{prob}");
    let setup = Setup::load("inverted pendulum", &source, STEP_TORQUE)?;
    let (im, il) = match (setup.model.param("m"), setup.model.param("l")) {
        (Some((im, _)), Some((il, _))) => (im, il),
        _ => return Err(Failure::new("the pendulum model has no parameters m and l")),
    };
    // Multipliers in tenths, so that 1.0 is exact and the dissertation's rows line up.
    let tenths: Vec<i32> = if o.full { (5..=15).collect() } else { (7..=13).collect() };
    let ctrls = [Ctrl::knots(2), Ctrl::knots(4), Ctrl::knots(8), Ctrl::traditional(HORIZON)];
    let jobs: Vec<(i32, usize)> = tenths.iter().flat_map(|&m| (0..ctrls.len()).map(move |c| (m, c))).collect();
    let runs: Vec<StepRun> = jobs
        .par_iter()
        .map(|&(m, ci)| {
            let mult = f64::from(m) / 10.0;
            let mut p = setup.params.clone();
            p[im] *= mult;
            p[il] *= mult;
            let r = setup.run(ctrls[ci], &p, &[STEP_FROM], &[STEP_TO], STEP_DURATION, 0.001)?;
            let q = r.state(0);
            let t = &r.t[..q.len().min(r.t.len())];
            let sm = metrics::step_metrics(t, &q, STEP_TO, 0.0, f64::INFINITY, &StepRules::default());
            Ok(StepRun {
                overshoot: sm.as_ref().and_then(|s| s.overshoot_percent),
                rise: sm.as_ref().and_then(|s| s.rise_time),
                cost: setup.actual_cost(&r),
                failures: r.failures(),
            })
        })
        .collect::<Result<_, Failure>>()?;
    let nc = ctrls.len();
    let at = |mi: usize, ci: usize| &runs[mi * nc + ci];
    let nominal = tenths.iter().position(|&m| m == 10).ok_or_else(|| Failure::new("no multiplier 1"))?;
    let normalized = |mi: usize, ci: usize| metrics::normalized_cost(at(mi, ci).cost, at(nominal, ci).cost);

    let mut csv =
        String::from("multiplier,controller,overshoot_percent,rise_time_s,actual_cost,normalized_cost,failed_steps\n");
    let mut rows_json = Vec::new();
    for (mi, &m) in tenths.iter().enumerate() {
        let mut cells = Vec::new();
        for (ci, c) in ctrls.iter().enumerate() {
            let r = at(mi, ci);
            let nz = normalized(mi, ci);
            let _ = writeln!(
                csv,
                "{},{},{},{},{},{},{}",
                f64::from(m) / 10.0,
                c.label(),
                r.overshoot.map_or(String::new(), |v| v.to_string()),
                r.rise.map_or(String::new(), |v| v.to_string()),
                r.cost,
                nz.map_or(String::new(), |v| v.to_string()),
                r.failures
            );
            cells.push(json!({
                "controller": c.label(),
                "overshoot_percent": opt_json(r.overshoot),
                "rise_time_s": opt_json(r.rise),
                "actual_cost": opt_json(Some(r.cost)),
                "normalized_cost": opt_json(nz),
                "failed_steps": r.failures,
            }));
        }
        let di = usize::try_from(m - 5).ok().filter(|&i| i < TABLE_5_1.len());
        rows_json.push(json!({
            "multiplier": f64::from(m) / 10.0,
            "controllers": cells,
            "dissertation_overshoot_percent": di.map(|i| TABLE_5_1[i].to_vec()),
            "dissertation_rise_time_s": di.map(|i| TABLE_5_2[i].to_vec()),
        }));
    }
    write_file(&o.out.join("robustness.csv"), &csv)?;

    let mults: Vec<f64> = tenths.iter().map(|&m| f64::from(m) / 10.0).collect();
    let mut outcome = PlotOutcome::default();
    let series_of = |f: &dyn Fn(usize, usize) -> Option<f64>| -> Vec<Series> {
        ctrls
            .iter()
            .enumerate()
            .map(|(ci, c)| Series {
                name: c.label(),
                x: mults.clone(),
                y: (0..mults.len()).map(|mi| f(mi, ci).unwrap_or(f64::NAN)).collect(),
                dashed: false,
            })
            .collect()
    };
    outcome.merge(xy_plot(
        &o.out.join("fig5_4_normalized_cost"),
        "Inverted pendulum: normalized cost (eq. 5.8) against the error multiplier",
        "error multiplier on m and l",
        "normalized cost",
        &series_of(&|mi, ci| normalized(mi, ci)),
        false,
    ));
    outcome.merge(xy_plot(
        &o.out.join("table5_1_overshoot"),
        "Inverted pendulum: percent overshoot",
        "error multiplier on m and l",
        "overshoot (%)",
        &series_of(&|mi, ci| at(mi, ci).overshoot),
        false,
    ));
    outcome.merge(xy_plot(
        &o.out.join("table5_2_rise_time"),
        "Inverted pendulum: 10-90 % rise time",
        "error multiplier on m and l",
        "rise time (s)",
        &series_of(&|mi, ci| at(mi, ci).rise),
        false,
    ));
    report_plots(&outcome);

    let mut text = String::new();
    let _ = writeln!(
        text,
        "robustness (dissertation Tables 5.1, 5.2, Fig. 5.4): linear MPC (re-linearized every step, ZOH, condensed \
         QP) instead of the dissertation's fmincon"
    );
    let _ = writeln!(
        text,
        "inverted pendulum m = l = 0.5, b = 0.1, g = 9.81, |tau| <= {STEP_TORQUE} N m; step from rest at q = pi - 1 \
         to q = pi (upright) over {STEP_DURATION} s;"
    );
    let _ = writeln!(
        text,
        "cost 10 (q - q_goal)^2 + {STEP_QD_WEIGHT} qd^2 + 0.01 tau^2, horizon 50, dt = 0.01, 100 Hz; the controller's m and l are \
         multiplied by the error multiplier"
    );
    let cols: Vec<String> = ctrls.iter().map(Ctrl::label).collect();
    let table = |text: &mut String,
                 title: &str,
                 ours: &dyn Fn(usize, usize) -> Option<f64>,
                 theirs: Option<&[[f64; 4]; 11]>| {
        let _ = writeln!(text, "\n{title}");
        let _ = write!(text, "{:>10}", "multiplier");
        for c in &cols {
            let _ = write!(text, "  {c:>11}");
        }
        if theirs.is_some() {
            let _ = write!(text, "   | dissertation:");
            for c in &cols {
                let _ = write!(text, "  {c:>11}");
            }
        }
        text.push('\n');
        for (mi, &m) in tenths.iter().enumerate() {
            let _ = write!(text, "{:>10}", format!("{:.1}", f64::from(m) / 10.0));
            for ci in 0..cols.len() {
                let _ = write!(text, "  {:>11}", fmt_num(ours(mi, ci).unwrap_or(f64::NAN)));
            }
            if let Some(d) = theirs {
                let _ = write!(text, "   |              ");
                let row = usize::try_from(m - 5).ok().and_then(|i| d.get(i));
                for ci in 0..cols.len() {
                    let _ = write!(text, "  {:>11}", row.map_or("—".into(), |r| fmt_num(r[ci])));
                }
            }
            text.push('\n');
        }
    };
    table(&mut text, "Percent overshoot (Table 5.1)", &|mi, ci| at(mi, ci).overshoot, Some(&TABLE_5_1));
    table(&mut text, "Rise time 10-90 % in s (Table 5.2)", &|mi, ci| at(mi, ci).rise, Some(&TABLE_5_2));
    table(&mut text, "Normalized cost (eq. 5.8; Fig. 5.4)", &|mi, ci| normalized(mi, ci), None);
    let failed: usize = runs.iter().map(|r| r.failures).sum();
    if failed > 0 {
        let _ = writeln!(text, "note: {failed} control steps did not solve (a safe input was applied)");
    }
    let _ = writeln!(text, "(— : never reached 90 % of the step)");
    let _ = writeln!(text, "wrote robustness.csv, the plots and summary.json into {}", o.out.display());
    let summary = json!({
        "study": "robustness",
        "full": o.full,
        "method": "linear MPC re-linearized about the measured state every step, ZOH, condensed QP",
        "setup": {
            "model": "pendulum (m = 0.5, l = 0.5, b = 0.1, g = 9.81)",
            "q0": STEP_FROM, "q_goal": STEP_TO, "duration_s": STEP_DURATION, "torque_limit": STEP_TORQUE,
            "cost": format!("10 (q - q_goal)^2 + {STEP_QD_WEIGHT} qd^2 + 0.01 tau^2"), "horizon": HORIZON, "dt": DT,
        },
        "controllers": cols,
        "multipliers": mults,
        "rows": rows_json,
    });
    finish(o, &summary, &text)
}
