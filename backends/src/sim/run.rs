//! The closed loop: a scenario, the simulation loop and its recorded result.

use super::error::SimError;
use super::plant::Plant;
use crate::control::{Controller, CostEvaluator, MpcStatus, NonlinearProblem};
use crate::sampling::rng::Stream;
use ocp_dsl::cost::CostKernels;
use ocp_runtime::model::Model;
use std::sync::Arc;
use std::time::Instant;

/// The most memory a run's recorded trajectory may take (states, measurements, inputs,
/// references, solve times and statuses of every control step).
pub const MAX_RECORD_BYTES: usize = 4_000_000_000;

/// From time `time` on, the controller's references are `references` (and, where given, its goal
/// state, which scales EMPC/NEMPC's mutation noise; NaN entries mean "no goal for that state").
#[derive(Clone, Debug, PartialEq)]
pub struct ScheduleEntry {
    /// Seconds from the start.
    pub time: f64,
    /// The full reference vector of the problem.
    pub references: Vec<f64>,
    /// The goal state, if known.
    pub goal_state: Option<Vec<f64>>,
}

/// A closed-loop run: duration, rates, initial state, reference schedule and measurement noise.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    /// Simulated seconds.
    pub duration: f64,
    /// Seconds between controller calls.
    pub control_period: f64,
    /// The initial (true) state.
    pub x0: Vec<f64>,
    /// The reference schedule, in increasing time, starting at t = 0.
    pub schedule: Vec<ScheduleEntry>,
    /// Gaussian measurement noise: (state index, standard deviation).
    pub noise: Vec<(usize, f64)>,
    /// Seed of the noise.
    pub seed: u64,
    /// The input applied before the first step (u_{−1}; zeros when `None`).
    pub u_initial: Option<Vec<f64>>,
}

/// Where a running simulation is (for progress bars).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Progress {
    /// Control steps done.
    pub step: usize,
    /// Control steps in all.
    pub steps: usize,
}

/// The recorded closed loop, sampled at the control instants.
#[derive(Clone, Debug, PartialEq)]
pub struct SimResult {
    /// States.
    pub nx: usize,
    /// Inputs.
    pub nu: usize,
    /// References.
    pub nr: usize,
    /// Control period in seconds.
    pub period: f64,
    /// Times t_0..t_n of the control instants and the end (n + 1 values; n when the run was
    /// aborted).
    pub t: Vec<f64>,
    /// True states x(t_0..t_n), row-major (n + 1) × nx (n rows when aborted).
    pub x: Vec<f64>,
    /// Measured states y_0..y_{n−1}, row-major n × nx.
    pub y: Vec<f64>,
    /// Applied inputs u_0..u_{n−1} (the controller's, without disturbance), row-major n × nu.
    pub u: Vec<f64>,
    /// References in force at each step, row-major n × nr.
    pub r: Vec<f64>,
    /// The input before the first step.
    pub u_initial: Vec<f64>,
    /// Wall-clock seconds of each controller call.
    pub solve_time_s: Vec<f64>,
    /// The status word of each step (`solved`, `max_iterations`, `failed`, …).
    pub status: Vec<&'static str>,
    /// The time and message of the first step that did not end `solved`.
    pub first_failure: Option<(f64, String)>,
    /// Every recovery (a fallback took over inside the controller, e.g. the CPU for a failed GPU):
    /// time and what happened.
    pub recoveries: Vec<(f64, String)>,
    /// Why the run stopped early (the plant diverged), if it did.
    pub aborted: Option<String>,
}

impl SimResult {
    /// Control steps recorded.
    pub fn steps(&self) -> usize {
        self.solve_time_s.len()
    }

    /// State `i` at the control instants t_0..t_n.
    pub fn state(&self, i: usize) -> Vec<f64> {
        self.x.chunks(self.nx.max(1)).map(|row| row[i]).collect()
    }

    /// Input `j` at the control steps.
    pub fn input(&self, j: usize) -> Vec<f64> {
        self.u.chunks(self.nu.max(1)).map(|row| row[j]).collect()
    }

    /// Reference `j` at the control steps.
    pub fn reference(&self, j: usize) -> Vec<f64> {
        self.r.chunks(self.nr.max(1)).map(|row| row[j]).collect()
    }

    /// Steps whose solve took longer than the control period.
    pub fn overruns(&self) -> usize {
        self.solve_time_s.iter().filter(|&&s| s > self.period).count()
    }

    /// Steps that failed or were infeasible (the controller applied its safe input).
    pub fn failures(&self) -> usize {
        self.status.iter().filter(|s| !matches!(**s, "solved" | "not_converged" | "recovered")).count()
    }

    /// Steps whose solver stopped short of its tolerance (its plan applied all the same).
    pub fn not_converged(&self) -> usize {
        self.status.iter().filter(|s| **s == "not_converged").count()
    }

    /// Eq. 5.4: Σ_k ℓ(x_k, u_k, u_{k−1}, p, r_k) over the recorded steps with the cost `cost` at
    /// parameters `params` (the controller's model, not the plant's). NaN when a term is not
    /// finite or the sizes do not match.
    pub fn actual_cost(&self, cost: &Arc<CostKernels>, params: &[f64]) -> f64 {
        if cost.nx != self.nx || cost.nu != self.nu || cost.nr != self.nr || cost.np != params.len() {
            return f64::NAN;
        }
        let mut pb = NonlinearProblem::new(cost.clone(), 1, self.period, params.to_vec(), vec![(0.0, 0.0); self.nu]);
        let mut ev = CostEvaluator::new(cost.clone());
        let mut total = 0.0;
        let mut u_prev = self.u_initial.clone();
        for k in 0..self.steps() {
            pb.references.copy_from_slice(&self.r[k * self.nr..(k + 1) * self.nr]);
            let u = &self.u[k * self.nu..(k + 1) * self.nu];
            total += ev.stage(&self.x[k * self.nx..(k + 1) * self.nx], u, &u_prev, &pb);
            u_prev.copy_from_slice(u);
        }
        total
    }
}

/// Runs `controller` against `plant` over `scenario`, calling `progress` after every step.
///
/// Setup errors (sizes, rates) are `Err`; a plant that diverges ends the run early with
/// [`SimResult::aborted`] set, and controller failures are recorded per step (the controller
/// always returns a safe input).
pub fn simulate<M: Model>(
    plant: &mut Plant<M>,
    controller: &mut dyn Controller,
    scenario: &Scenario,
    nr: usize,
    progress: &mut dyn FnMut(Progress),
) -> Result<SimResult, SimError> {
    let info = plant.model().info();
    let (nx, nu) = (info.nx(), info.nu());
    let sc = scenario;
    if sc.x0.len() != nx {
        return Err(SimError::Setup(format!("the initial state has {} entries, expected {nx}", sc.x0.len())));
    }
    if sc.x0.iter().any(|v| !v.is_finite()) {
        return Err(SimError::Setup("the initial state is not finite".into()));
    }
    if !(sc.duration.is_finite() && sc.duration > 0.0) {
        return Err(SimError::Setup(format!("the duration must be positive, got {}", sc.duration)));
    }
    if !(sc.control_period.is_finite() && sc.control_period > 0.0) {
        return Err(SimError::Setup(format!("the control period must be positive, got {}", sc.control_period)));
    }
    if let Some((i, _)) = sc.noise.iter().find(|(i, s)| *i >= nx || !(s.is_finite() && *s >= 0.0)) {
        return Err(SimError::Setup(format!("measurement noise on state {i}: bad index or deviation")));
    }
    if sc.schedule.first().is_none_or(|e| e.time > 0.0) {
        return Err(SimError::Setup("the reference schedule must have an entry at t = 0".into()));
    }
    for (k, e) in sc.schedule.iter().enumerate() {
        if e.references.len() != nr {
            return Err(SimError::Setup(format!(
                "schedule entry {k} has {} references, expected {nr}",
                e.references.len()
            )));
        }
        if k > 0 && e.time < sc.schedule[k - 1].time {
            return Err(SimError::Setup("the schedule's times must increase".into()));
        }
    }
    let u_initial = match &sc.u_initial {
        Some(u) if u.len() == nu => u.clone(),
        Some(u) => return Err(SimError::Setup(format!("the initial input has {} entries, expected {nu}", u.len()))),
        None => vec![0.0; nu],
    };
    let steps = ((sc.duration / sc.control_period) - 1e-9).ceil().max(1.0) as usize;
    // The run keeps its trajectory in memory: refuse up front what would not fit.
    let per_step = 8 * (2 * nx + nu + nr + 2) + std::mem::size_of::<&str>();
    let bytes = (steps as f64 + 1.0) * per_step as f64;
    if bytes > MAX_RECORD_BYTES as f64 {
        return Err(SimError::Setup(format!(
            "{} s at {} Hz is {steps} control steps, whose trajectory would take about {:.1} GB in memory \
             (the limit is {} GB): shorten the duration or lower the control rate",
            sc.duration,
            1.0 / sc.control_period,
            bytes / 1e9,
            MAX_RECORD_BYTES / 1_000_000_000
        )));
    }
    let mut res = SimResult {
        nx,
        nu,
        nr,
        period: sc.control_period,
        t: Vec::with_capacity(steps + 1),
        x: Vec::with_capacity((steps + 1) * nx),
        y: Vec::with_capacity(steps * nx),
        u: Vec::with_capacity(steps * nu),
        r: Vec::with_capacity(steps * nr),
        u_initial: u_initial.clone(),
        solve_time_s: Vec::with_capacity(steps),
        status: Vec::with_capacity(steps),
        first_failure: None,
        recoveries: Vec::new(),
        aborted: None,
    };
    controller.set_last_input(&u_initial);
    let mut x = sc.x0.clone();
    let mut y = vec![0.0; nx];
    let mut refs: Vec<f64> = sc.schedule[0].references.clone();
    let mut next_entry = 0;
    for k in 0..steps {
        let t = k as f64 * sc.control_period;
        while next_entry < sc.schedule.len() && sc.schedule[next_entry].time <= t + 1e-9 {
            let e = &sc.schedule[next_entry];
            controller
                .set_references(&e.references)
                .map_err(|err| SimError::Setup(format!("schedule entry {next_entry}: {err}")))?;
            if let Some(g) = &e.goal_state {
                controller.set_goal_state(g);
            }
            refs.clone_from(&e.references);
            next_entry += 1;
        }
        y.copy_from_slice(&x);
        for &(i, sd) in &sc.noise {
            y[i] += sd * Stream::new(sc.seed, k as u64, i as u64).normal(0);
        }
        let t0 = Instant::now();
        let step = controller.control(&y);
        let solve = t0.elapsed().as_secs_f64();
        let valid = step.u.len() == nu && step.u.iter().all(|v| v.is_finite());
        let u = if valid { step.u.clone() } else { vec![0.0; nu] };
        res.t.push(t);
        res.x.extend_from_slice(&x);
        res.y.extend_from_slice(&y);
        res.u.extend_from_slice(&u);
        res.r.extend_from_slice(&refs);
        res.solve_time_s.push(solve);
        // A controller breaking its contract (a finite input of the right size) is a failure.
        let status = if valid {
            step.status.clone()
        } else {
            MpcStatus::Failed(format!("the {} controller returned {:?}; zeros applied", controller.name(), step.u))
        };
        res.status.push(status.word());
        if !status.plan_applied() && res.first_failure.is_none() {
            res.first_failure = Some((t, status.to_string()));
        }
        if let MpcStatus::Recovered(why) = &step.status {
            res.recoveries.push((t, why.clone()));
        }
        let t_next = ((k + 1) as f64 * sc.control_period).min(sc.duration);
        if let Err(e) = plant.advance(&mut x, &u, t, t_next - t) {
            res.aborted = Some(e.to_string());
            progress(Progress { step: k + 1, steps });
            return Ok(res);
        }
        progress(Progress { step: k + 1, steps });
    }
    res.t.push(sc.duration.min(steps as f64 * sc.control_period));
    res.x.extend_from_slice(&x);
    Ok(res)
}
