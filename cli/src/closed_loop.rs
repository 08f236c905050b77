//! One closed-loop run of a file's problem, shared by `ocp simulate` and `ocp demo`: the
//! scenario's plant (the model with its `mismatch` factors, `disturbance` inputs and joint
//! torques, RK4 at the
//! `plant_rate`), its reference schedule and noise, a controller built from the problem (QP
//! linear MPC or one of the nonlinear solvers), the run through `ocp_backends::sim`, the metrics
//! (Table 4.3's step metrics per tracked channel, the actual cost of eq. 5.4, solve times) and
//! the files (trajectory CSV, JSON summary, plots).

use crate::controllers::{self, Built, Overrides, QpOverrides, NONLINEAR_SOLVERS};
use crate::{source, Failure};
use ocp_backends::sim::metrics::{self, ChannelSummary, SolveTimeStats, StepMetrics, StepRules};
use ocp_backends::sim::{simulate, Disturbance, Plant, Progress, Scenario, ScheduleEntry, SimResult};
use ocp_backends::Model;
use ocp_cas::Tape;
use ocp_dsl::ir;
use ocp_plots::{self as plots, Panel, PlotOutcome, Series};
use serde_json::{json, Value};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// How to run: which controller, its overrides and the scenario's adjustments.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// `qp`, `empc`, `nempc`, `mppi` or `ddp` (default: the problem's solver).
    pub controller: Option<String>,
    /// Nonlinear-solver overrides.
    pub overrides: Overrides,
    /// QP overrides.
    pub qp: QpOverrides,
    /// Multiply every time of the scenario (schedule and duration) by this (`ocp demo --hold`).
    pub time_scale: f64,
    /// Replace the plant rate (Hz).
    pub plant_rate: Option<f64>,
    /// Replace the duration (s).
    pub duration: Option<f64>,
    /// Show a progress bar on a terminal.
    pub progress: bool,
}

/// One tracked channel: a state that a reference commands.
#[derive(Clone, Debug)]
pub struct Channel {
    /// Display name (`q[2]`).
    pub name: String,
    /// State index.
    pub state: usize,
    /// Reference index.
    pub reference: usize,
    /// Step metrics per schedule window.
    pub steps: Vec<StepMetrics>,
    /// Table 4.3's summary over the windows.
    pub summary: Option<ChannelSummary>,
    /// Integrated tracking error ∫|r − y| dt over the whole run.
    pub iae: f64,
}

/// A finished run with everything to report.
pub struct Outcome {
    /// Model name.
    pub model: String,
    /// Problem name.
    pub problem: String,
    /// Scenario name (or `default`).
    pub scenario: String,
    /// Controller kind.
    pub controller: String,
    /// Where rollouts ran.
    pub device: String,
    /// Notices (GPU fallback, rate warnings).
    pub notices: Vec<String>,
    /// State names.
    pub states: Vec<String>,
    /// Input names.
    pub inputs: Vec<String>,
    /// Reference names.
    pub references: Vec<String>,
    /// The recorded run.
    pub result: SimResult,
    /// The actual cost (eq. 5.4).
    pub actual_cost: f64,
    /// Tracked channels.
    pub channels: Vec<Channel>,
    /// The average over channels (Table 4.3's "Total Average").
    pub average: Option<ChannelSummary>,
    /// Solve-time statistics.
    pub solve: Option<SolveTimeStats>,
    /// Start times of the schedule windows.
    pub windows: Vec<(f64, f64)>,
    /// Wall-clock seconds of the whole run.
    pub wall_s: f64,
}

/// The scenario `name` of problem `pi` (or the problem's only/first scenario; `None` if it has none).
pub fn pick_scenario(program: &ir::Program, pi: usize, name: Option<&str>) -> Result<Option<usize>, Failure> {
    let own: Vec<usize> = (0..program.scenarios.len()).filter(|&i| program.scenarios[i].problem == pi).collect();
    match name {
        Some(n) => match program.scenarios.iter().position(|s| s.name == n) {
            Some(i) if program.scenarios[i].problem == pi => Ok(Some(i)),
            Some(_) => Err(Failure::new(format!(
                "scenario {n} is for problem {}, not {}",
                program.problems
                    [program.scenarios[program.scenarios.iter().position(|s| s.name == n).unwrap_or(0)].problem]
                    .name,
                program.problems[pi].name
            ))),
            None => Err(Failure::new(format!(
                "no scenario `{n}`; scenarios: {}",
                if program.scenarios.is_empty() {
                    "none".to_string()
                } else {
                    program.scenarios.iter().map(|s| s.name.clone()).collect::<Vec<_>>().join(", ")
                }
            ))),
        },
        None => Ok(own.first().copied()),
    }
}

/// The tracked (state, reference) pairs of a problem, by the naming rule of `ocp plan --goal`.
fn tracked(model: &ir::Model, problem: &ir::Problem) -> Vec<(String, usize, usize)> {
    let mut out = Vec::new();
    for rg in &problem.reference_groups {
        if let Some(sg) = crate::plan::tracked_group(rg, &model.states) {
            for i in 0..rg.size() {
                let name = if sg.len.is_some() { format!("{}[{i}]", sg.name) } else { sg.name.clone() };
                out.push((name, sg.start + i, rg.start + i));
            }
        }
    }
    out
}

/// The goal state of a reference vector (NaN where no reference tracks a state).
fn goal_state(nx: usize, tracked: &[(String, usize, usize)], refs: &[f64]) -> Vec<f64> {
    let mut g = vec![f64::NAN; nx];
    for (_, s, r) in tracked {
        g[*s] = refs[*r];
    }
    g
}

/// Disturbances e(t) of a scenario (input or joint index, expression) as a plant disturbance: a
/// Tape of t and the plant's parameters.
fn disturbance(
    program: &ir::Program,
    model: &ir::Model,
    sc: &ir::Scenario,
    terms: &[(usize, ocp_cas::ExprId)],
    plant_params: &[f64],
) -> Result<Option<Disturbance>, Failure> {
    if terms.is_empty() {
        return Ok(None);
    }
    let mut inputs = vec![sc.time];
    inputs.extend(model.param_syms());
    let outputs: Vec<_> = terms.iter().map(|(_, e)| *e).collect();
    let tape = Tape::compile(&program.ctx, &outputs, &inputs)
        .map_err(|e| Failure::new(format!("scenario {}: the disturbance: {e}", sc.name)))?;
    let which: Vec<usize> = terms.iter().map(|(i, _)| *i).collect();
    let params = plant_params.to_vec();
    let state = Mutex::new((tape.workspace(), vec![0.0; 1 + params.len()], vec![0.0; which.len()]));
    Ok(Some(Box::new(move |t: f64, _x: &[f64], u: &mut [f64]| {
        let Ok(mut guard) = state.lock() else { return };
        let (ws, inp, out) = &mut *guard;
        inp[0] = t;
        inp[1..].copy_from_slice(&params);
        if tape.eval(inp, out, ws).is_ok() {
            for (k, &i) in which.iter().enumerate() {
                if out[k].is_finite() {
                    u[i] += out[k];
                }
            }
        }
    })))
}

/// Runs problem `pi` of `program` (parameters `params`) under scenario `si` (or a 5 s default
/// from rest with the problem's references when `None`), the model through the Tape interpreter.
pub fn run(
    program: &mut ir::Program,
    pi: usize,
    si: Option<usize>,
    params: Vec<f64>,
    o: &RunOptions,
) -> Result<Outcome, Failure> {
    let wall = std::time::Instant::now();
    let model = controllers::interpreted(program, pi)?;
    let mut out = run_with(program, pi, si, params, o, model)?;
    out.wall_s = wall.elapsed().as_secs_f64();
    Ok(out)
}

/// [`run`] with a given implementation of the problem's model (generated Rust, say) for both the
/// plant and the controller. The scenario `si` may belong to another problem with the same
/// references.
pub fn run_with<M: Model + 'static>(
    program: &mut ir::Program,
    pi: usize,
    si: Option<usize>,
    params: Vec<f64>,
    o: &RunOptions,
    model: Arc<M>,
) -> Result<Outcome, Failure> {
    let wall = std::time::Instant::now();
    let pb = program.problems[pi].clone();
    let model_ir = program.models[pb.model].clone();
    let (nx, nr) = (model_ir.states.vars.len(), pb.references.len());
    let kind = o.controller.clone().unwrap_or_else(|| {
        if NONLINEAR_SOLVERS.contains(&pb.solver.kind.as_str()) {
            pb.solver.kind.clone()
        } else {
            "qp".into()
        }
    });
    let scale = if o.time_scale > 0.0 { o.time_scale } else { 1.0 };
    let default_refs: Vec<f64> = pb.references.iter().map(|r| r.default).collect();
    let sc_ir = si.map(|i| program.scenarios[i].clone());
    let mut notices = Vec::new();
    // The schedule: the problem's references at t = 0, changed by each `at`.
    let tracked = tracked(&model_ir, &pb);
    let mut schedule = vec![ScheduleEntry {
        time: 0.0,
        references: default_refs.clone(),
        goal_state: Some(goal_state(nx, &tracked, &default_refs)),
    }];
    let (mut duration, mut control_rate, mut plant_rate, x0, mut noise, seed, mut plant_params) =
        (5.0, 1.0 / pb.step, 1000.0, vec![0.0; nx], Vec::new(), 0, params.clone());
    let (mut dist, mut torque) = (None, None);
    if let Some(sc) = &sc_ir {
        duration = sc.duration * scale;
        control_rate = sc.control_rate;
        plant_rate = sc.plant_rate;
        noise = sc.noise.clone();
        for &(i, f) in &sc.mismatch {
            plant_params[i] *= f;
        }
        for (t, changes) in &sc.schedule {
            let mut r = schedule.last().map(|e| e.references.clone()).unwrap_or_default();
            for &(j, v) in changes {
                r[j] = v;
            }
            let entry =
                ScheduleEntry { time: t * scale, goal_state: Some(goal_state(nx, &tracked, &r)), references: r };
            if entry.time <= 0.0 {
                schedule[0] = ScheduleEntry { time: 0.0, ..entry };
            } else {
                schedule.push(entry);
            }
        }
        dist = disturbance(program, &model_ir, sc, &sc.disturbances, &plant_params)?;
        torque = disturbance(program, &model_ir, sc, &sc.joint_torques, &plant_params)?;
    }
    let x0 = sc_ir.as_ref().map(|s| s.initial_state.clone()).unwrap_or(x0);
    let seed = sc_ir.as_ref().map(|s| s.seed).unwrap_or(seed);
    if let Some(d) = o.duration {
        duration = d;
    }
    if let Some(p) = o.plant_rate {
        plant_rate = p;
    }
    if !(duration.is_finite() && duration > 0.0) {
        return Err(Failure::new(format!("--duration: expected a positive number of seconds, got {duration}")));
    }
    if !(plant_rate.is_finite() && plant_rate > 0.0) {
        return Err(Failure::new(format!("the plant rate must be positive, got {plant_rate}")));
    }
    if !(control_rate.is_finite() && control_rate > 0.0) {
        control_rate = 1.0 / pb.step;
    }
    if (control_rate * pb.step - 1.0).abs() > 1e-6 {
        notices.push(format!(
            "note: the controller runs at {control_rate} Hz but its model is discretized at the problem's step {} s",
            pb.step
        ));
    }
    let references = schedule[0].references.clone();
    let Built { mut controller, problem, device, notice, .. } = if kind == "qp" {
        controllers::build_qp_with(program, pi, params.clone(), references, &o.qp, model.clone())?
    } else if NONLINEAR_SOLVERS.contains(&kind.as_str()) {
        controllers::build_with(program, pi, &kind, params.clone(), references, &o.overrides, model.clone())?
    } else {
        return Err(Failure::new(format!("--controller: unknown `{kind}` (use qp, {})", NONLINEAR_SOLVERS.join(", "))));
    };
    notices.extend(notice);
    notices.extend(controllers::steps_notice(
        "the plant",
        duration * plant_rate,
        "simulated seconds × plant rate, RK4 steps",
    ));
    if o.progress {
        // Up front: a notice may say what the run will cost.
        for n in &notices {
            source::eprint(&format!("{n}\n"));
        }
    }
    let mut plant =
        Plant::new(model, plant_params, 1.0 / plant_rate).map_err(|e| Failure::new(format!("the plant: {e}")))?;
    if let Some(d) = dist {
        plant = plant.with_disturbance(d);
    }
    if let Some(d) = torque {
        plant = plant.with_joint_torque(d).map_err(|e| Failure::new(format!("the plant: {e}")))?;
    }
    let scenario = Scenario {
        duration,
        control_period: 1.0 / control_rate,
        x0,
        schedule: schedule.clone(),
        noise,
        seed,
        u_initial: None,
    };
    let steps = (duration * control_rate).ceil() as u64;
    let bar = (o.progress && std::io::IsTerminal::is_terminal(&std::io::stderr())).then(|| {
        let b = indicatif::ProgressBar::new(steps);
        if let Ok(style) = indicatif::ProgressStyle::with_template(&format!(
            "{kind:>6} {{bar:40}} {{pos}}/{{len}} steps, {{elapsed}} (eta {{eta}})"
        )) {
            b.set_style(style);
        }
        b
    });
    let mut on_step = |p: Progress| {
        if let Some(b) = &bar {
            b.set_position(p.step as u64);
        }
    };
    let result = simulate(&mut plant, controller.as_mut(), &scenario, nr, &mut on_step)
        .map_err(|e| Failure::new(format!("the simulation: {e}")))?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let actual_cost = result.actual_cost(&problem.cost, &params);
    // Step windows: one per schedule entry, to the next entry or the end.
    let end = result.t.last().copied().unwrap_or(duration);
    let windows: Vec<(f64, f64)> = schedule
        .iter()
        .enumerate()
        .map(|(k, e)| (e.time, schedule.get(k + 1).map_or(end, |n| n.time)))
        .filter(|(a, b)| b > a)
        .collect();
    let rules = StepRules::default();
    let channels: Vec<Channel> = tracked
        .iter()
        .map(|(name, s, r)| {
            let y = result.state(*s);
            let steps: Vec<StepMetrics> = windows
                .iter()
                .zip(&schedule)
                .filter_map(|(&(t0, t1), e)| metrics::step_metrics(&result.t, &y, e.references[*r], t0, t1, &rules))
                .collect();
            let summary = metrics::summarize_channel(&steps);
            let n = result.steps();
            let iae = metrics::integrated_abs_error(&result.t[..n], &y[..n], &result.reference(*r));
            Channel { name: name.clone(), state: *s, reference: *r, steps, summary, iae }
        })
        .collect();
    let summaries: Vec<ChannelSummary> = channels.iter().filter_map(|c| c.summary.clone()).collect();
    Ok(Outcome {
        model: model_ir.name.clone(),
        problem: pb.name.clone(),
        scenario: sc_ir.map(|s| s.name).unwrap_or_else(|| "default".into()),
        controller: kind,
        device,
        notices,
        states: model_ir.states.vars.iter().map(|v| v.name.clone()).collect(),
        inputs: model_ir.inputs.vars.iter().map(|v| v.name.clone()).collect(),
        references: pb.references.iter().map(|r| r.var.name.clone()).collect(),
        solve: metrics::solve_time_stats(&result.solve_time_s, result.period),
        average: metrics::average_summaries(&summaries),
        result,
        actual_cost,
        channels,
        windows,
        wall_s: wall.elapsed().as_secs_f64(),
    })
}

fn num(v: f64) -> Value {
    if v.is_finite() {
        json!(v)
    } else {
        Value::Null
    }
}

fn summary_json(s: &ChannelSummary) -> Value {
    json!({
        "steady_state_error": num(s.steady_state_error),
        "rise_time_s": num(s.rise_time),
        "overshoot_percent": num(s.overshoot_percent),
        "settling_time_s": num(s.settling_time),
        "itae": num(s.itae),
        "steps": s.steps,
        "unreached": s.unreached,
    })
}

impl Outcome {
    /// The JSON summary.
    pub fn json(&self, files: &[PathBuf]) -> Value {
        let r = &self.result;
        json!({
            "model": self.model,
            "problem": self.problem,
            "scenario": self.scenario,
            "controller": self.controller,
            "device": self.device,
            "duration_s": num(r.t.last().copied().unwrap_or(0.0)),
            "control_period_s": num(r.period),
            "steps": r.steps(),
            "actual_cost": num(self.actual_cost),
            "channels": self.channels.iter().map(|c| json!({
                "name": c.name,
                "summary": c.summary.as_ref().map(summary_json),
                "iae": num(c.iae),
                "steps": c.steps.iter().map(|s| json!({
                    "initial": num(s.initial), "target": num(s.target),
                    "rise_time_s": s.rise_time.map(num), "overshoot_percent": s.overshoot_percent.map(num),
                    "settling_time_s": s.settling_time.map(num), "steady_state_error": num(s.steady_state_error),
                    "itae": num(s.itae), "iae": num(s.iae),
                })).collect::<Vec<_>>(),
            })).collect::<Vec<_>>(),
            "average": self.average.as_ref().map(summary_json),
            "solve_time_s": self.solve.as_ref().map(|s| json!({
                "median": num(s.median), "p99": num(s.p99), "max": num(s.max), "mean": num(s.mean),
                "overruns": s.overruns, "period": num(s.period),
            })),
            "failures": r.failures(),
            "first_failure": r.first_failure.as_ref().map(|(t, m)| json!({"t": num(*t), "message": m})),
            "recoveries": r.recoveries.iter().map(|(t, m)| json!({"t": num(*t), "message": m})).collect::<Vec<_>>(),
            "aborted": r.aborted,
            "notices": self.notices,
            "wall_s": num(self.wall_s),
            "files": files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>(),
        })
    }

    /// The metrics table (Table 4.3's columns per tracked channel) and the run's figures.
    pub fn table(&self) -> String {
        let mut s = String::new();
        let r = &self.result;
        let _ = writeln!(
            s,
            "{} / {} / scenario {}: controller {} ({}), {:.2} s simulated in {} steps of {:.4} s, {:.1} s wall",
            self.model,
            self.problem,
            self.scenario,
            self.controller,
            self.device,
            r.t.last().copied().unwrap_or(0.0),
            r.steps(),
            r.period,
            self.wall_s
        );
        if !self.channels.is_empty() {
            let _ = writeln!(
                s,
                "  {:<10} {:>12} {:>14} {:>12} {:>13} {:>10}   (medians over {} steps)",
                "channel",
                "ss error",
                "rise 10-90 s",
                "overshoot %",
                "settling s",
                "ITAE",
                self.windows.len()
            );
            let row = |s: &mut String, name: &str, c: &ChannelSummary| {
                let unreached = if c.unreached > 0 { format!(" ({} unreached)", c.unreached) } else { String::new() };
                let _ = writeln!(
                    s,
                    "  {:<10} {:>12.4} {:>14.3} {:>12.2} {:>13.3} {:>10.4}{unreached}",
                    name, c.steady_state_error, c.rise_time, c.overshoot_percent, c.settling_time, c.itae
                );
            };
            for c in &self.channels {
                match &c.summary {
                    Some(sum) => row(&mut s, &c.name, sum),
                    None => {
                        let _ = writeln!(s, "  {:<10} (no steps)", c.name);
                    }
                }
            }
            if let Some(a) = &self.average {
                row(&mut s, "average", a);
            }
        }
        let _ = writeln!(s, "  actual cost (eq. 5.4)  {:.6}", self.actual_cost);
        if let Some(st) = &self.solve {
            let _ = writeln!(
                s,
                "  solve time             median {:.3} ms, p99 {:.3} ms, max {:.3} ms; {} of {} steps over the {:.1} ms period",
                st.median * 1e3,
                st.p99 * 1e3,
                st.max * 1e3,
                st.overruns,
                st.count,
                st.period * 1e3
            );
        }
        if r.failures() > 0 {
            let (t, m) = r.first_failure.clone().unwrap_or_default();
            let _ = writeln!(s, "  {} steps not solved; the first at t = {t:.3} s: {m}", r.failures());
        }
        for (t, m) in &r.recoveries {
            let _ = writeln!(s, "  recovered at t = {t:.3} s: {m}");
        }
        if let Some(a) = &r.aborted {
            let _ = writeln!(s, "  the run stopped early: {a}");
        }
        s
    }

    /// Writes `trajectory.csv`, `summary.json` and the plots into `dir` (`prefix` before each
    /// name); returns the files and plot warnings.
    pub fn write(&self, dir: &Path, prefix: &str) -> Result<(Vec<PathBuf>, Vec<String>), Failure> {
        std::fs::create_dir_all(dir).map_err(|e| Failure::new(format!("{}: {e}", dir.display())))?;
        let mut files = Vec::new();
        let csv = dir.join(format!("{prefix}trajectory.csv"));
        std::fs::write(&csv, self.csv()).map_err(|e| Failure::new(format!("{}: {e}", csv.display())))?;
        files.push(csv);
        let mut plots = self.plots(dir, prefix);
        files.append(&mut plots.written);
        let json_path = dir.join(format!("{prefix}summary.json"));
        files.push(json_path.clone());
        let text = serde_json::to_string_pretty(&self.json(&files)).unwrap_or_default();
        std::fs::write(&json_path, text + "\n").map_err(|e| Failure::new(format!("{}: {e}", json_path.display())))?;
        Ok((files, plots.warnings))
    }

    fn csv(&self) -> String {
        let r = &self.result;
        let mut s = String::from("t");
        for n in self.states.iter().chain(&self.inputs).chain(&self.references) {
            let _ = write!(s, ",{n}");
        }
        s.push_str(",solve_time_s,status\n");
        for k in 0..r.t.len() {
            let _ = write!(s, "{}", r.t[k]);
            for i in 0..r.nx {
                let _ = write!(s, ",{}", r.x.get(k * r.nx + i).copied().unwrap_or(f64::NAN));
            }
            let stepped = k < r.steps();
            for j in 0..r.nu {
                if stepped {
                    let _ = write!(s, ",{}", r.u[k * r.nu + j]);
                } else {
                    s.push(',');
                }
            }
            for j in 0..r.nr {
                if stepped {
                    let _ = write!(s, ",{}", r.r[k * r.nr + j]);
                } else {
                    s.push(',');
                }
            }
            if stepped {
                let _ = writeln!(s, ",{},{}", r.solve_time_s[k], r.status[k]);
            } else {
                s.push_str(",,\n");
            }
        }
        s
    }

    fn plots(&self, dir: &Path, prefix: &str) -> PlotOutcome {
        let r = &self.result;
        let mut out = PlotOutcome::default();
        let title = format!("{} / {} — {}", self.model, self.scenario, self.controller);
        // Tracked states against their commands (one panel each, at most 8), else the first states.
        let t_steps: Vec<f64> = r.t[..r.steps()].to_vec();
        let panels: Vec<Panel> = if self.channels.is_empty() {
            (0..r.nx.min(8))
                .map(|i| Panel {
                    title: self.states[i].clone(),
                    y_label: self.states[i].clone(),
                    series: vec![Series { name: self.states[i].clone(), x: r.t.clone(), y: r.state(i), dashed: false }],
                })
                .collect()
        } else {
            self.channels
                .iter()
                .take(8)
                .map(|c| Panel {
                    title: c.name.clone(),
                    y_label: c.name.clone(),
                    series: vec![
                        Series { name: c.name.clone(), x: r.t.clone(), y: r.state(c.state), dashed: false },
                        Series {
                            name: format!("{} command", c.name),
                            x: t_steps.clone(),
                            y: r.reference(c.reference),
                            dashed: true,
                        },
                    ],
                })
                .collect()
        };
        out.merge(plots::line_panels(&dir.join(format!("{prefix}states")), &title, "time (s)", &panels));
        let inputs = Panel {
            title: "inputs".into(),
            y_label: "u".into(),
            series: (0..r.nu)
                .map(|j| Series { name: self.inputs[j].clone(), x: t_steps.clone(), y: r.input(j), dashed: false })
                .collect(),
        };
        out.merge(plots::line_panels(&dir.join(format!("{prefix}inputs")), &title, "time (s)", &[inputs]));
        let ms: Vec<f64> = r.solve_time_s.iter().map(|s| s * 1e3).collect();
        out.merge(plots::histogram(
            &dir.join(format!("{prefix}solve_times")),
            &format!("{title}: solve times"),
            "solve time (ms)",
            &ms,
            40,
            Some((r.period * 1e3, "control period")),
        ));
        out
    }
}

/// Creates `dir` if needed and checks that files can be written there, so that a run whose
/// results could not be saved fails before it starts, not after.
pub fn writable_dir(dir: &Path) -> Result<(), Failure> {
    let bad = |e: std::io::Error| Failure::new(format!("{}: not a writable directory ({e})", dir.display()));
    std::fs::create_dir_all(dir).map_err(bad)?;
    let probe = dir.join(format!(".ocp-write-test-{}", std::process::id()));
    std::fs::write(&probe, b"").map_err(bad)?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}
