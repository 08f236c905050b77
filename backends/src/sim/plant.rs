//! The simulated plant: a model with its own parameters, integrated by classical RK4.

use super::SimError;
use crate::discretize::{Integrator, Scheme};
use crate::model::Model;

/// An additive input disturbance e(t, x) (added to the controller's input before the plant sees
/// it; the sum is not clamped — a disturbance is physics, not a command).
pub type Disturbance = Box<dyn Fn(f64, &[f64], &mut [f64]) + Send + Sync>;

/// A model integrated with RK4 at a fixed step, with its own parameters.
pub struct Plant<M: Model> {
    model: M,
    params: Vec<f64>,
    step: f64,
    integrator: Integrator,
    ws: M::Workspace,
    disturbance: Option<Disturbance>,
    u_total: Vec<f64>,
    x_next: Vec<f64>,
}

impl<M: Model> Plant<M> {
    /// A plant for `model` with parameters `params`, integrated with steps of at most `step` s.
    pub fn new(model: M, params: Vec<f64>, step: f64) -> Result<Self, SimError> {
        let info = model.info();
        if params.len() != info.np() {
            return Err(SimError::Setup(format!("the plant has {} parameters, expected {}", params.len(), info.np())));
        }
        if !(step.is_finite() && step > 0.0) {
            return Err(SimError::Setup(format!("the plant step must be a positive number of seconds, got {step}")));
        }
        if let Some(i) = params.iter().position(|v| !v.is_finite()) {
            return Err(SimError::Setup(format!("plant parameter {i} is not finite")));
        }
        let (nx, nu) = (info.nx(), info.nu());
        let ws = model.workspace();
        Ok(Plant {
            integrator: Integrator::new(Scheme::Rk4, nx),
            ws,
            params,
            step,
            disturbance: None,
            u_total: vec![0.0; nu],
            x_next: vec![0.0; nx],
            model,
        })
    }

    /// Adds an input disturbance.
    pub fn with_disturbance(mut self, d: Disturbance) -> Self {
        self.disturbance = Some(d);
        self
    }

    /// The model.
    pub fn model(&self) -> &M {
        &self.model
    }

    /// The plant's parameters.
    pub fn params(&self) -> &[f64] {
        &self.params
    }

    /// The integration step.
    pub fn step_size(&self) -> f64 {
        self.step
    }

    /// Advances `x` (in place) from time `t` by `duration` seconds with input `u` held, in steps
    /// of at most the plant step. A non-finite state is an error (the plant diverged).
    pub fn advance(&mut self, x: &mut [f64], u: &[f64], t: f64, duration: f64) -> Result<(), SimError> {
        if duration <= 0.0 {
            return Ok(());
        }
        let steps = ((duration / self.step) - 1e-9).ceil().max(1.0) as usize;
        let h = duration / steps as f64;
        for s in 0..steps {
            let ts = t + s as f64 * h;
            self.u_total.copy_from_slice(u);
            if let Some(d) = &self.disturbance {
                d(ts, x, &mut self.u_total);
            }
            self.integrator
                .step(&self.model, x, &self.u_total, &self.params, h, &mut self.x_next, &mut self.ws)
                .map_err(|e| SimError::Plant { t: ts, why: e.to_string() })?;
            if self.x_next.iter().any(|v| !v.is_finite()) {
                return Err(SimError::Plant { t: ts, why: "the state became non-finite (the plant diverged)".into() });
            }
            x.copy_from_slice(&self.x_next);
        }
        Ok(())
    }
}
