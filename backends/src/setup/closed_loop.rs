//! One closed-loop run of a file's problem: the scenario's plant (the model with its `mismatch`
//! factors, `disturbance` inputs and joint torques, RK4 at the `plant_rate`), its reference
//! schedule and noise, the problem's controller ([`super::qp`] or [`super::nonlinear`]), the run
//! through [`crate::sim`], and the metrics (Table 4.3's step metrics per tracked channel, the
//! actual cost of eq. 5.4, solve times). `ocp simulate`, `ocp demo` and the example of a crate
//! `ocp build` writes all run here; files and plots are the caller's.

use super::build::{nonlinear, qp, steps_notice, Built, EngineChoice, Overrides, QpOverrides, NONLINEAR_SOLVERS};
use super::error::SetupError;
use crate::control::NonlinearProblem;
use crate::sim::metrics::{self, ChannelSummary, SolveTimeStats, StepMetrics, StepRules};
use crate::sim::{simulate, Disturbance, Plant, Progress, Scenario, ScheduleEntry, SimResult};
use ocp_cas::Tape;
use ocp_dsl::ir;
use ocp_runtime::Model;
use std::fmt::Write as _;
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
}

/// What a caller hears of a run (a progress bar, say); every method defaults to nothing.
pub trait Observer {
    /// Before the first step: the notices (what the run will cost, fallbacks), the number of
    /// control steps and the controller's kind.
    fn start(&mut self, _notices: &[String], _steps: u64, _controller: &str) {}
    /// After every control step.
    fn step(&mut self, _progress: Progress) {}
    /// After the last step.
    fn finish(&mut self) {}
}

/// Hears nothing.
impl Observer for () {}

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
pub fn pick_scenario(program: &ir::Program, pi: usize, name: Option<&str>) -> Result<Option<usize>, SetupError> {
    let own: Vec<usize> = (0..program.scenarios.len()).filter(|&i| program.scenarios[i].problem == pi).collect();
    match name {
        Some(n) => match program.scenarios.iter().position(|s| s.name == n) {
            Some(i) if program.scenarios[i].problem == pi => Ok(Some(i)),
            Some(_) => Err(SetupError::invalid(
                "scenario",
                format!(
                    "scenario {n} is for problem {}, not {}",
                    program.problems
                        [program.scenarios[program.scenarios.iter().position(|s| s.name == n).unwrap_or(0)].problem]
                        .name,
                    program.problems[pi].name
                ),
            )),
            None => Err(SetupError::invalid(
                "scenario",
                format!(
                    "no scenario `{n}`; scenarios: {}",
                    if program.scenarios.is_empty() {
                        "none".to_string()
                    } else {
                        program.scenarios.iter().map(|s| s.name.clone()).collect::<Vec<_>>().join(", ")
                    }
                ),
            )),
        },
        None => Ok(own.first().copied()),
    }
}

/// The state group a reference group tracks: a state group `s` of the same size as a reference
/// group named `s_goal`, `s_ref`, `s_des`, `s_cmd`, `s_d` or `goal_s` (`ocp plan --goal`'s rule).
pub fn tracked_group<'a>(reference: &ir::Group, states: &'a ir::VarList) -> Option<&'a ir::Group> {
    let r = reference.name.as_str();
    states.groups.iter().find(|g| {
        let s = g.name.as_str();
        g.size() == reference.size()
            && ["_goal", "_ref", "_des", "_cmd", "_d"].iter().any(|suf| r == format!("{s}{suf}"))
            || r == format!("goal_{s}")
    })
}

/// The tracked (state, reference) pairs of a problem (display name, state index, reference
/// index), by [`tracked_group`]'s rule.
pub fn tracked(model: &ir::Model, problem: &ir::Problem) -> Vec<(String, usize, usize)> {
    let mut out = Vec::new();
    for rg in &problem.reference_groups {
        if let Some(sg) = tracked_group(rg, &model.states) {
            for i in 0..rg.size() {
                let name = if sg.len.is_some() { format!("{}[{i}]", sg.name) } else { sg.name.clone() };
                out.push((name, sg.start + i, rg.start + i));
            }
        }
    }
    out
}

/// The goal state of a reference vector (NaN where no reference tracks a state).
pub fn goal_state(nx: usize, tracked: &[(String, usize, usize)], refs: &[f64]) -> Vec<f64> {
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
) -> Result<Option<Disturbance>, SetupError> {
    if terms.is_empty() {
        return Ok(None);
    }
    let mut inputs = vec![sc.time];
    inputs.extend(model.param_syms());
    let outputs: Vec<_> = terms.iter().map(|(_, e)| *e).collect();
    let tape = Tape::compile(&program.ctx, &outputs, &inputs)
        .map_err(|e| SetupError::Disturbance { scenario: sc.name.clone(), source: e })?;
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

/// Runs problem `pi` of `program` (parameters `params`) in closed loop under scenario `si` (or a
/// 5 s default from rest with the problem's references when `None`; `si` may belong to another
/// problem with the same references), `model` implementing the problem's model for both the
/// plant and the controller (the Tape interpreter or generated Rust), and measures it; `engine`
/// places a sampling controller's rollouts ([`super::cpu_engine`] or a GPU's), `observer` hears of
/// the start (the notices, the number of control steps) and of every step.
#[allow(clippy::too_many_arguments)]
pub fn run_with<M, E>(
    program: &mut ir::Program,
    pi: usize,
    si: Option<usize>,
    params: Vec<f64>,
    o: &RunOptions,
    model: Arc<M>,
    engine: E,
    observer: &mut dyn Observer,
) -> Result<Outcome, SetupError>
where
    M: Model + 'static,
    E: FnOnce(&mut ir::Program, usize, &Arc<M>, &NonlinearProblem, &str) -> Result<EngineChoice, SetupError>,
{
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
        return Err(SetupError::invalid("duration", format!("expected a positive number of seconds, got {duration}")));
    }
    if !(plant_rate.is_finite() && plant_rate > 0.0) {
        return Err(SetupError::invalid("plant-rate", format!("the plant rate must be positive, got {plant_rate}")));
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
        qp(program, pi, params.clone(), references, &o.qp, model.clone())?
    } else if NONLINEAR_SOLVERS.contains(&kind.as_str()) {
        nonlinear(program, pi, &kind, params.clone(), references, &o.overrides, model.clone(), engine)?
    } else {
        return Err(SetupError::invalid(
            "controller",
            format!("unknown `{kind}` (use qp, {})", NONLINEAR_SOLVERS.join(", ")),
        ));
    };
    notices.extend(notice);
    notices.extend(steps_notice("the plant", duration * plant_rate, "simulated seconds × plant rate, RK4 steps"));
    let mut plant = Plant::new(model, plant_params, 1.0 / plant_rate).map_err(SetupError::Plant)?;
    if let Some(d) = dist {
        plant = plant.with_disturbance(d);
    }
    if let Some(d) = torque {
        plant = plant.with_joint_torque(d).map_err(SetupError::Plant)?;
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
    observer.start(&notices, steps, &kind);
    let result = simulate(&mut plant, controller.as_mut(), &scenario, nr, &mut |p: Progress| observer.step(p))
        .map_err(SetupError::Simulation)?;
    observer.finish();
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

impl Outcome {
    /// The run as a text table: the channels' step metrics, the actual cost, solve times, failures.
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
}
