//! Model-predictive path integral control (information-theoretic MPPI, Williams et al. 2017, the
//! baseline of chapter 6): around a nominal input sequence `U` (`T × nu`), sample `K`
//! perturbations `ε_k ~ N(0, Σ)` (Σ diagonal), roll out `V_k = clamp(U + ε_k)` through the
//! [`RolloutEngine`], score `S_k = J(V_k) + λ Σ_t U_tᵀ Σ⁻¹ ε̃_{k,t}` (ε̃ = V − U, the perturbation
//! actually applied), weight `w_k = exp(−(S_k − min S) / λ)` and update
//! `U ← U + Σ_k w_k ε̃_k / Σ_k w_k`. Sample 0 is the nominal itself. The first input of `U` is
//! applied; `U` is shifted by one step for the next call (the last input repeated), so every
//! solve is warm-started, the first from zero inputs (clamped).

#![allow(clippy::needless_range_loop)] // index loops over states, inputs and steps read like the equations

use super::batch::{BatchDynamics, RolloutBatch};
use super::engine::RolloutEngine;
use super::rng::Stream;
use crate::control::{ControlStep, Controller, MpcError, NonlinearProblem};
use ocp_runtime::model::Model;
use rayon::prelude::*;
use std::sync::Arc;
use std::time::Instant;

/// Settings of [`Mppi`].
#[derive(Clone, Debug, PartialEq)]
pub struct MppiSettings {
    /// Samples K per iteration.
    pub samples: usize,
    /// Temperature λ.
    pub lambda: f64,
    /// Standard deviation of the perturbation, relative to each input's half range (absolute
    /// where the input is unbounded).
    pub sigma: f64,
    /// Updates of U per control step.
    pub iterations: usize,
    /// Seed of the random streams.
    pub seed: u64,
}

impl Default for MppiSettings {
    fn default() -> Self {
        MppiSettings { samples: 500, lambda: 1.0, sigma: 0.3, iterations: 1, seed: 0 }
    }
}

impl MppiSettings {
    /// Checks the values.
    pub fn validate(&self) -> Result<(), MpcError> {
        if self.samples < 2 {
            return Err(MpcError::Setting(format!("MPPI needs at least 2 samples, not {}", self.samples)));
        }
        if !(self.lambda > 0.0) || !self.lambda.is_finite() {
            return Err(MpcError::Setting(format!("lambda must be positive, not {}", self.lambda)));
        }
        if !(self.sigma > 0.0) || !self.sigma.is_finite() {
            return Err(MpcError::Setting(format!("sigma must be positive, not {}", self.sigma)));
        }
        if self.iterations == 0 {
            return Err(MpcError::Setting("iterations must be at least 1".into()));
        }
        Ok(())
    }
}

/// The MPPI controller.
pub struct Mppi<M: Model> {
    _model: Arc<M>,
    problem: NonlinearProblem,
    settings: MppiSettings,
    engine: Box<dyn RolloutEngine>,
    phi: Vec<f64>,
    nominal: Vec<f64>,
    samples: Vec<f64>,
    costs: Vec<f64>,
    sigma: Vec<f64>,
    last_u: Vec<f64>,
    generation: u64,
}

impl<M: Model> Mppi<M> {
    /// A controller for `problem` evaluating samples with `engine`.
    pub fn new(
        model: Arc<M>,
        problem: NonlinearProblem,
        settings: MppiSettings,
        engine: Box<dyn RolloutEngine>,
    ) -> Result<Self, MpcError> {
        problem.validate(&*model)?;
        settings.validate()?;
        let (t, nu) = (problem.horizon, problem.nu());
        let (tf, samples) = (t as f64, settings.samples as f64);
        crate::control::check_memory(
            "MPPI",
            tf * tf + samples * (tf * nu as f64 + 1.0),
            "the number of samples or the horizon",
        )?;
        let mut phi = vec![0.0; t * t];
        for k in 0..t {
            phi[k * t + k] = 1.0;
        }
        let sigma = problem
            .input_bounds
            .iter()
            .map(|&(lo, hi)| settings.sigma * if lo.is_finite() && hi.is_finite() { 0.5 * (hi - lo) } else { 1.0 })
            .collect();
        let mut nominal = vec![0.0; t * nu];
        for k in 0..t {
            problem.clamp_input(&mut nominal[k * nu..(k + 1) * nu]);
        }
        let last_u = nominal[..nu].to_vec();
        Ok(Mppi {
            _model: model,
            phi,
            samples: vec![0.0; settings.samples * t * nu],
            costs: vec![0.0; settings.samples],
            nominal,
            sigma,
            last_u,
            generation: 0,
            settings,
            problem,
            engine,
        })
    }

    /// The nominal input sequence (`T × nu`).
    pub fn plan(&self) -> &[f64] {
        &self.nominal
    }

    /// Where the rollouts run.
    pub fn engine_description(&self) -> String {
        self.engine.describe()
    }

    /// One MPPI update of the nominal sequence from `x`; returns the lowest rollout cost J.
    fn iterate(&mut self, x: &[f64]) -> Result<f64, MpcError> {
        let (t, nu, k) = (self.problem.horizon, self.problem.nu(), self.settings.samples);
        let per = t * nu;
        let bounds = &self.problem.input_bounds;
        // every sample is a pure function of its stream: drawn in parallel
        let (seed, generation, sigma, nominal) = (self.settings.seed, self.generation, &self.sigma, &self.nominal);
        self.samples[..k * per].par_chunks_mut(per).with_min_len(16).enumerate().for_each_init(
            || vec![0.0; per],
            |eps, (s, v)| {
                if s == 0 {
                    eps.fill(0.0);
                } else {
                    Stream::new(seed, generation, s as u64).normals(0, eps);
                }
                for i in 0..per {
                    let l = i % nu;
                    v[i] = (nominal[i] + sigma[l] * eps[i]).clamp(bounds[l].0, bounds[l].1);
                }
            },
        );
        self.generation += 1;
        let batch = RolloutBatch {
            problem: &self.problem,
            phi: &self.phi,
            knots: t,
            dynamics: BatchDynamics::Model,
            x0: x,
            u_prev: &self.last_u,
            population: &self.samples,
            feedback: None,
        };
        self.engine.evaluate(&batch, &mut self.costs)?;
        let lambda = self.settings.lambda;
        let best_rollout = self.costs.iter().copied().fold(f64::INFINITY, f64::min);
        // S_k = J_k + λ Σ_t U_tᵀ Σ⁻¹ ε̃
        for s in 0..k {
            let v = &self.samples[s * per..(s + 1) * per];
            let mut c = 0.0;
            for i in 0..per {
                let l = i % nu;
                c += self.nominal[i] * (v[i] - self.nominal[i]) / (self.sigma[l] * self.sigma[l]);
            }
            self.costs[s] += lambda * c;
            if !self.costs[s].is_finite() {
                self.costs[s] = f64::INFINITY;
            }
        }
        let best = self.costs.iter().copied().fold(f64::INFINITY, f64::min);
        if !best.is_finite() {
            return Err(MpcError::Diverged("every MPPI rollout"));
        }
        let mut total = 0.0;
        let mut update = vec![0.0; per];
        for s in 0..k {
            let w = (-(self.costs[s] - best) / lambda).exp();
            if w > 0.0 {
                total += w;
                let v = &self.samples[s * per..(s + 1) * per];
                for i in 0..per {
                    update[i] += w * (v[i] - self.nominal[i]);
                }
            }
        }
        for i in 0..per {
            let l = i % nu;
            self.nominal[i] = (self.nominal[i] + update[i] / total).clamp(bounds[l].0, bounds[l].1);
        }
        Ok(best_rollout)
    }

    fn safe(&self) -> Vec<f64> {
        let nu = self.problem.nu();
        let mut u = if self.nominal.len() >= 2 * nu { self.nominal[nu..2 * nu].to_vec() } else { self.last_u.clone() };
        self.problem.clamp_input(&mut u);
        u
    }
}

impl<M: Model> Controller for Mppi<M> {
    fn name(&self) -> &str {
        "mppi"
    }

    fn control(&mut self, x: &[f64]) -> ControlStep {
        let started = Instant::now();
        let (nx, nu) = (self.problem.nx(), self.problem.nu());
        let fail = |me: &mut Self, why: String| {
            let u = me.safe();
            me.nominal.copy_within(nu.., 0);
            me.last_u.copy_from_slice(&u);
            ControlStep::failed(u, why, started.elapsed().as_secs_f64())
        };
        if x.len() != nx {
            return fail(self, format!("the state has {} values, the model {nx}", x.len()));
        }
        if x.iter().any(|v| !v.is_finite()) {
            return fail(self, "the state is not finite".into());
        }
        let mut objective = f64::NAN;
        for _ in 0..self.settings.iterations {
            match self.iterate(x) {
                Ok(b) => objective = b,
                Err(e) => return fail(self, e.to_string()),
            }
        }
        let plan = self.nominal.clone();
        let u = plan[..nu].to_vec();
        // shift for the next step (the last input stays in place: it is repeated)
        self.nominal.copy_within(nu.., 0);
        self.last_u.copy_from_slice(&u);
        ControlStep {
            u,
            status: super::status::step_status(&self.costs, self.engine.take_notice()),
            plan,
            objective,
            linearize_time_s: 0.0,
            assembly_time_s: 0.0,
            solve_time_s: started.elapsed().as_secs_f64(),
            iterations: self.settings.iterations,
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

    fn reset(&mut self) {
        let nu = self.problem.nu();
        self.nominal.fill(0.0);
        for k in 0..self.problem.horizon {
            self.problem.clamp_input(&mut self.nominal[k * nu..(k + 1) * nu]);
        }
    }
}
