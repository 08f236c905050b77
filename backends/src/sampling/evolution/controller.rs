//! The EMPC/NEMPC controller [`Evolution`]: generations bred, evaluated by the rollout engine and
//! selected; the parents shifted between control steps; the optional iLQR feedback pass and the
//! closed-loop inputs the parents keep (see the [module docs](super)).

#![allow(clippy::needless_range_loop)] // index loops over states, inputs and steps read like the equations

use super::breed::{breed_child, project, pseudo_inverse};
use super::settings::{EvolutionDynamics, EvolutionSettings, Norm};
use crate::control::{ControlStep, Controller, CostEvaluator, MpcError, NonlinearProblem};
use crate::ddp::{DdpCore, DdpSettings};
use crate::discretize::Integrator;
use crate::lmpc::linearize::linearize;
use crate::parameterize::{free_inputs, interpolation_matrix};
use crate::sampling::batch::{interpolate, BatchDynamics, RolloutBatch, RolloutFeedback};
use crate::sampling::batched::{closed_loop_inputs_lanes, LaneScratch};
use crate::sampling::engine::RolloutEngine;
use crate::sampling::rng::Stream;
use crate::sampling::status::step_status;
use ocp_runtime::lanes::LANES;
use ocp_runtime::model::Model;
use rayon::prelude::*;
use std::sync::Arc;
use std::time::Instant;

/// The EMPC/NEMPC controller.
pub struct Evolution<M: Model> {
    model: Arc<M>,
    problem: NonlinearProblem,
    settings: EvolutionSettings,
    engine: Box<dyn RolloutEngine>,
    phi: Vec<f64>,
    knots: usize,
    anchor: Vec<usize>,
    parents: Vec<f64>,
    parent_costs: Vec<f64>,
    population: Vec<f64>,
    costs: Vec<f64>,
    order: Vec<usize>,
    plan: Vec<f64>,
    generation: u64,
    last_u: Vec<f64>,
    goal_state: Option<Vec<f64>>,
    goal_input: Option<Vec<f64>>,
    periodic: Vec<bool>,
    ws: M::Workspace,
    feedback: Option<FeedbackGains>,
    /// The parents' closed-loop inputs of the last replay (`parents × T × nu`, reused).
    replay: Vec<f64>,
}

/// The iLQR pass that gives the feedback of [`EvolutionSettings::feedback`].
struct FeedbackGains {
    core: DdpCore,
    eval: CostEvaluator,
    settings: DdpSettings,
    /// Whether `core` holds gains for this control step.
    ready: bool,
    /// Φ⁺ = (ΦᵀΦ)⁻¹Φᵀ, `knots × T` (`None`: Φ has dependent columns).
    phi_pinv: Option<Vec<f64>>,
    /// Φ⁺ k of this control step (`knots × nu`).
    step: Vec<f64>,
}

impl<M: Model> Evolution<M> {
    /// A controller for `problem` on `model`, evaluating populations with `engine`.
    pub fn new(
        model: Arc<M>,
        problem: NonlinearProblem,
        settings: EvolutionSettings,
        engine: Box<dyn RolloutEngine>,
    ) -> Result<Self, MpcError> {
        problem.validate(&*model)?;
        settings.validate()?;
        let t = problem.horizon;
        let knots = free_inputs(settings.parameterization, t);
        // Φ (and its pseudo-inverse with feedback), the population with its children, the costs.
        let (tf, kf, pf) = (t as f64, knots as f64, settings.population as f64);
        crate::control::check_memory(
            "EMPC/NEMPC",
            2.0 * tf * kf + pf * (3.0 * kf * problem.nu() as f64 + 1.0),
            "the population, the horizon or the number of knots",
        )?;
        let phi = interpolation_matrix(settings.parameterization, t)
            .map_err(|e| MpcError::Parameterization(e.to_string()))?;
        // the step at which each knot acts alone (its largest weight), for shifting
        let anchor = (0..knots)
            .map(|j| (0..t).max_by(|&a, &b| phi[a * knots + j].total_cmp(&phi[b * knots + j])).unwrap_or(0))
            .collect();
        let nu = problem.nu();
        let mut last_u = vec![0.0; nu];
        problem.clamp_input(&mut last_u);
        let ws = model.workspace();
        let feedback = settings.feedback.then(|| FeedbackGains {
            core: DdpCore::new(problem.nx(), nu, t, &problem),
            eval: CostEvaluator::new(problem.cost.clone()),
            settings: DdpSettings::default(),
            ready: false,
            phi_pinv: pseudo_inverse(&phi, t, knots),
            step: vec![0.0; knots * nu],
        });
        Ok(Evolution {
            feedback,
            replay: Vec::new(),
            model,
            phi,
            knots,
            anchor,
            parents: Vec::new(),
            parent_costs: Vec::new(),
            population: vec![0.0; settings.population * knots * nu],
            costs: vec![0.0; settings.population],
            order: Vec::new(),
            plan: Vec::new(),
            generation: 0,
            last_u,
            goal_state: None,
            goal_input: None,
            periodic: vec![false; problem.nx()],
            settings,
            problem,
            engine,
            ws,
        })
    }

    /// The settings.
    pub fn settings(&self) -> &EvolutionSettings {
        &self.settings
    }

    /// The problem (its references are the current goal).
    pub fn problem(&self) -> &NonlinearProblem {
        &self.problem
    }

    /// Where the rollouts run.
    pub fn engine_description(&self) -> String {
        self.engine.describe()
    }

    /// The goal state that scales the mutation noise (`None`: the noise is `sigma + sigma_min`
    /// of each half range; NaN entries are ignored).
    pub fn set_goal_state(&mut self, goal: Option<Vec<f64>>) -> Result<(), MpcError> {
        if let Some(g) = &goal {
            if g.len() != self.problem.nx() {
                return Err(MpcError::Dimension { what: "goal state", expected: self.problem.nx(), found: g.len() });
            }
        }
        self.goal_state = goal;
        Ok(())
    }

    /// Marks the states that are angles (period 2π): their distance to the goal is wrapped into
    /// (−π, π], so a joint that turned a full revolution counts as at its goal.
    pub fn set_periodic_states(&mut self, periodic: Vec<bool>) -> Result<(), MpcError> {
        if periodic.len() != self.problem.nx() {
            return Err(MpcError::Dimension {
                what: "periodic states",
                expected: self.problem.nx(),
                found: periodic.len(),
            });
        }
        self.periodic = periodic;
        Ok(())
    }

    /// The input held by App. A's step-to-goal individual (`None`: no such individual).
    pub fn set_goal_input(&mut self, u: Option<Vec<f64>>) -> Result<(), MpcError> {
        if let Some(g) = &u {
            if g.len() != self.problem.nu() || g.iter().any(|v| !v.is_finite()) {
                return Err(MpcError::Dimension { what: "goal input", expected: self.problem.nu(), found: g.len() });
            }
        }
        self.goal_input = u;
        Ok(())
    }

    /// The best plan of the last step (`T × nu`, empty before the first step).
    pub fn plan(&self) -> &[f64] {
        &self.plan
    }

    /// The parents' knots (`parents × knots × nu`) and costs, best first.
    pub fn parents(&self) -> (&[f64], &[f64]) {
        (&self.parents, &self.parent_costs)
    }

    fn half_ranges(&self) -> Vec<f64> {
        self.problem
            .input_bounds
            .iter()
            .map(|&(lo, hi)| if lo.is_finite() && hi.is_finite() && hi > lo { 0.5 * (hi - lo) } else { 1.0 })
            .collect()
    }

    fn distance(&self, x: &[f64]) -> f64 {
        let Some(g) = &self.goal_state else { return 1.0 };
        let tau = std::f64::consts::TAU;
        let e = x.iter().zip(g).zip(&self.periodic).filter(|((_, g), _)| g.is_finite()).map(|((x, g), &p)| {
            let d = x - g;
            if p { (d + std::f64::consts::PI).rem_euclid(tau) - std::f64::consts::PI } else { d }.abs()
        });
        match self.settings.norm {
            Norm::L1 => e.sum(),
            Norm::L2 => e.map(|v| v * v).sum::<f64>().sqrt(),
            Norm::Inf => e.fold(0.0, f64::max),
        }
    }

    /// Shifts the parents by one control step.
    fn shift_parents(&mut self) {
        let (nu, p, t) = (self.problem.nu(), self.knots, self.problem.horizon);
        let mut traj = vec![0.0; t * nu];
        for i in 0..self.parent_costs.len() {
            let knots = &mut self.parents[i * p * nu..(i + 1) * p * nu];
            interpolate(&self.phi, p, nu, knots, &mut traj);
            for j in 0..p {
                let k = (self.anchor[j] + 1).min(t - 1);
                knots[j * nu..(j + 1) * nu].copy_from_slice(&traj[k * nu..(k + 1) * nu]);
            }
        }
    }

    /// Fills the population of generation `self.generation`.
    fn breed(&mut self, sigma: &[f64]) {
        let s = &self.settings;
        let (nu, p) = (self.problem.nu(), self.knots);
        let per = p * nu;
        let bounds = &self.problem.input_bounds;
        let np = self.parent_costs.len();
        let mut next = 0;
        if np > 0 && s.elitism {
            self.population[..np * per].copy_from_slice(&self.parents[..np * per]);
            next = np;
        }
        if let Some(g) = &self.goal_input {
            if next < s.population {
                for j in 0..p {
                    for l in 0..nu {
                        self.population[next * per + j * nu + l] = g[l].clamp(bounds[l].0, bounds[l].1);
                    }
                }
                next += 1;
            }
        }
        if np == 0 && s.hold_individual && next < s.population && self.last_u.len() == nu {
            for j in 0..p {
                for l in 0..nu {
                    self.population[next * per + j * nu + l] = self.last_u[l].clamp(bounds[l].0, bounds[l].1);
                }
            }
            next += 1;
        }
        if let Some(fb) = self.feedback.as_ref().filter(|f| f.ready && f.phi_pinv.is_some() && np > 0) {
            let mut alpha = 1.0;
            for _ in 0..s.ilqr_steps.min(s.population - next) {
                for v in 0..per {
                    let l = v % nu;
                    self.population[next * per + v] =
                        (self.parents[v] + alpha * fb.step[v]).clamp(bounds[l].0, bounds[l].1);
                }
                next += 1;
                alpha *= 0.5;
            }
        }
        // every child is a pure function of its stream, so the children are made in parallel
        // (rayon) with the same values as one by one
        let (parents, generation) = (&self.parents[..np * per], self.generation);
        let children = &mut self.population[next * per..s.population * per];
        children.par_chunks_mut(per).with_min_len(16).enumerate().for_each_init(
            || vec![0.0; per],
            |normals, (o, child)| {
                let rs = Stream::new(s.seed, generation, (next + o) as u64);
                breed_child(s, &rs, parents, p, nu, bounds, sigma, child, normals);
            },
        );
    }

    /// Keeps the `parents` lowest costs of the population, best first.
    fn select(&mut self) {
        let n = self.settings.parents;
        let per = self.knots * self.problem.nu();
        for c in self.costs.iter_mut() {
            if !c.is_finite() {
                *c = f64::INFINITY;
            }
        }
        self.order.clear();
        self.order.extend(0..self.costs.len());
        let costs = &self.costs;
        self.order.select_nth_unstable_by(n - 1, |&a, &b| costs[a].total_cmp(&costs[b]).then(a.cmp(&b)));
        self.order[..n].sort_by(|&a, &b| costs[a].total_cmp(&costs[b]).then(a.cmp(&b)));
        self.parents.resize(n * per, 0.0);
        self.parent_costs.resize(n, 0.0);
        for (r, &i) in self.order[..n].iter().enumerate() {
            self.parents[r * per..(r + 1) * per].copy_from_slice(&self.population[i * per..(i + 1) * per]);
            self.parent_costs[r] = self.costs[i];
        }
    }

    /// After feedback rollouts, each parent's cost is that of its closed-loop inputs
    /// `clamp(ū_k + K_k (x_k − x̄_k))`, not of its knots ū: replaces the knots by the
    /// closed-loop inputs (projected onto the knots by least squares, clamped), so the plan
    /// that is applied and shifted is the one that was scored.
    fn adopt_closed_loop_inputs(&mut self, x0: &[f64]) {
        let Some(fb) = self.feedback.as_ref().filter(|f| f.ready) else { return };
        let Some(pinv) = &fb.phi_pinv else { return };
        let (nx, nu, t, p) = (self.problem.nx(), self.problem.nu(), self.problem.horizon, self.knots);
        let per = p * nu;
        let feedback = RolloutFeedback { states: &fb.core.xs[..t * nx], gains: fb.core.gains() };
        let (pb, model, phi) = (&self.problem, &*self.model, &self.phi);
        let np = self.parent_costs.len();
        if t * nu == 0 {
            return;
        }
        let mut closed = std::mem::take(&mut self.replay);
        closed.resize(np * t * nu, 0.0);
        {
            // each parent's replay is independent: in parallel, four at a time on lanes where the
            // model has them (the path that scored them), else one by one
            let batch = RolloutBatch {
                problem: pb,
                phi,
                knots: p,
                dynamics: BatchDynamics::Model,
                x0,
                u_prev: &self.last_u,
                population: &self.parents[..np * per],
                feedback: Some(feedback),
            };
            let lanes = model.has_lanes();
            let scratch = || {
                let one = (vec![0.0; nx], vec![0.0; nx], Integrator::new(pb.scheme, nx), model.workspace());
                (one, lanes.then(|| LaneScratch::new(&batch)))
            };
            closed.par_chunks_mut(LANES * t * nu).enumerate().for_each_init(scratch, |(one, ls), (g, traj)| {
                let (first, count) = (g * LANES, traj.len() / (t * nu));
                if let Some(ls) = ls {
                    if closed_loop_inputs_lanes(model, &batch, first, count, traj, ls) {
                        return;
                    }
                }
                let (x, xn, integrator, ws) = one;
                for (o, inputs) in traj.chunks_exact_mut(t * nu).enumerate() {
                    interpolate(phi, p, nu, &batch.population[(first + o) * per..(first + o + 1) * per], inputs);
                    x.copy_from_slice(x0);
                    for k in 0..t {
                        let u = &mut inputs[k * nu..(k + 1) * nu];
                        pb.clamp_input(u);
                        feedback.apply(k, x, u);
                        pb.clamp_input(u);
                        if pb.step(model, integrator, x, u, xn, ws).is_err() {
                            break;
                        }
                        std::mem::swap(x, xn);
                    }
                }
            });
        }
        for (knots, inputs) in self.parents[..np * per].chunks_mut(per).zip(closed.chunks_exact(t * nu)) {
            project(pinv, t, p, nu, inputs, knots);
            for (v, &(lo, hi)) in knots.chunks_mut(nu).flat_map(|kn| kn.iter_mut().zip(&pb.input_bounds)) {
                *v = v.clamp(lo, hi);
            }
        }
        self.replay = closed;
    }

    fn fallback(&mut self, why: String, started: Instant) -> ControlStep {
        let nu = self.problem.nu();
        let t = self.problem.horizon;
        let mut u = if self.plan.len() >= 2 * nu { self.plan[nu..2 * nu].to_vec() } else { self.last_u.clone() };
        if u.iter().any(|v| !v.is_finite()) {
            u = vec![0.0; nu];
        }
        self.problem.clamp_input(&mut u);
        if self.plan.len() == t * nu && t > 1 {
            self.plan.copy_within(nu.., 0);
        }
        self.last_u.copy_from_slice(&u);
        ControlStep::failed(u, why, started.elapsed().as_secs_f64())
    }
}

impl<M: Model> Controller for Evolution<M> {
    fn name(&self) -> &str {
        match self.settings.dynamics {
            EvolutionDynamics::Nonlinear => "nempc",
            EvolutionDynamics::Linearized(_) => "empc",
        }
    }

    fn control(&mut self, x: &[f64]) -> ControlStep {
        let started = Instant::now();
        let (nx, nu, t) = (self.problem.nx(), self.problem.nu(), self.problem.horizon);
        if x.len() != nx {
            return self.fallback(format!("the state has {} values, the model {nx}", x.len()), started);
        }
        if x.iter().any(|v| !v.is_finite()) {
            return self.fallback("the state is not finite".into(), started);
        }
        let mut linearize_time_s = 0.0;
        let affine = match self.settings.dynamics {
            EvolutionDynamics::Nonlinear => None,
            EvolutionDynamics::Linearized(how) => {
                let t0 = Instant::now();
                let lin =
                    linearize(&*self.model, x, &self.last_u, &self.problem.params, self.problem.dt, how, &mut self.ws);
                linearize_time_s = t0.elapsed().as_secs_f64();
                match lin {
                    Ok(d) => Some(d),
                    Err(e) => return self.fallback(format!("linearization failed: {e}"), started),
                }
            }
        };
        if self.settings.shift && !self.parent_costs.is_empty() {
            self.shift_parents();
        }
        if let Some(fb) = &mut self.feedback {
            fb.ready = false;
            if !self.parent_costs.is_empty() {
                interpolate(&self.phi, self.knots, nu, &self.parents[..self.knots * nu], &mut fb.core.us);
                let pb = &self.problem;
                let (m, eval, ws) = (&*self.model, &mut fb.eval, &mut self.ws);
                // a failed pass (model failure, no positive definite Q_uu) only means open-loop rollouts
                fb.ready = fb.core.feedback_gains(m, pb, eval, ws, x, &self.last_u, &fb.settings).unwrap_or(false);
                if let (true, Some(pinv)) = (fb.ready, &fb.phi_pinv) {
                    project(pinv, t, self.knots, nu, fb.core.steps(), &mut fb.step);
                }
            }
        }
        let d = self.distance(x);
        let sigma: Vec<f64> =
            self.half_ranges().iter().map(|r| (self.settings.sigma * d + self.settings.sigma_min) * r).collect();
        let generations = if self.parent_costs.is_empty() {
            self.settings.generations.max(self.settings.cold_generations)
        } else {
            self.settings.generations
        };
        for _ in 0..generations {
            self.breed(&sigma);
            let batch = RolloutBatch {
                problem: &self.problem,
                phi: &self.phi,
                knots: self.knots,
                dynamics: match &affine {
                    Some(a) => BatchDynamics::Affine(a),
                    None => BatchDynamics::Model,
                },
                x0: x,
                u_prev: &self.last_u,
                population: &self.population,
                feedback: self
                    .feedback
                    .as_ref()
                    .filter(|f| f.ready)
                    .map(|f| RolloutFeedback { states: &f.core.xs[..t * nx], gains: f.core.gains() }),
            };
            if let Err(e) = self.engine.evaluate(&batch, &mut self.costs) {
                return self.fallback(format!("rollouts failed: {e}"), started);
            }
            self.select();
            self.generation += 1;
        }
        self.adopt_closed_loop_inputs(x);
        if !self.parent_costs[0].is_finite() {
            self.parents.clear();
            self.parent_costs.clear();
            return self.fallback("every rollout diverged".into(), started);
        }
        let per = self.knots * nu;
        self.plan.resize(t * nu, 0.0);
        interpolate(&self.phi, self.knots, nu, &self.parents[..per], &mut self.plan);
        for k in 0..t {
            self.problem.clamp_input(&mut self.plan[k * nu..(k + 1) * nu]);
        }
        let u = self.plan[..nu].to_vec();
        self.last_u.copy_from_slice(&u);
        ControlStep {
            u,
            status: step_status(&self.costs, self.engine.take_notice()),
            plan: self.plan.clone(),
            objective: self.parent_costs[0],
            linearize_time_s,
            assembly_time_s: 0.0,
            solve_time_s: started.elapsed().as_secs_f64() - linearize_time_s,
            iterations: self.settings.generations,
            solution: None,
        }
    }

    fn set_references(&mut self, r: &[f64]) -> Result<(), MpcError> {
        self.problem.set_references(r)
    }

    fn set_last_input(&mut self, u: &[f64]) {
        if u.len() == self.last_u.len() && u.iter().all(|v| v.is_finite()) {
            self.last_u.copy_from_slice(u);
            self.problem.clamp_input(&mut self.last_u);
        }
    }

    fn set_goal_state(&mut self, goal: &[f64]) {
        let _ = Evolution::set_goal_state(self, Some(goal.to_vec()));
    }

    fn reset(&mut self) {
        self.parents.clear();
        self.parent_costs.clear();
        self.plan.clear();
    }
}
