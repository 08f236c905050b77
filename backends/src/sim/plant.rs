//! The simulated plant: a model with its own parameters, integrated by classical RK4, with
//! optional input disturbances and — for mechanical models — generalized-force disturbances on
//! the joints (an unmodeled offset torque, or a spring whose equilibrium is offset: section 7.4.1).

use super::error::SimError;
use ocp_runtime::linalg::{cholesky_in_place, cholesky_solve};
use ocp_runtime::model::Model;

/// A disturbance e(t, x): writes what it adds into the last argument (the inputs for
/// [`Plant::with_disturbance`], the generalized forces for [`Plant::with_joint_torque`]).
pub type Disturbance = Box<dyn Fn(f64, &[f64], &mut [f64]) + Send + Sync>;

/// A model integrated with RK4 at a fixed step, with its own parameters.
pub struct Plant<M: Model> {
    model: M,
    params: Vec<f64>,
    step: f64,
    ws: M::Workspace,
    disturbance: Option<Disturbance>,
    joint_torque: Option<Disturbance>,
    dof: usize,
    u_total: Vec<f64>,
    k: [Vec<f64>; 4],
    y: Vec<f64>,
    tau: Vec<f64>,
    mass: Vec<f64>,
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
        let (nx, nu, dof) = (info.nx(), info.nu(), info.dof.unwrap_or(0));
        let ws = model.workspace();
        Ok(Plant {
            ws,
            params,
            step,
            disturbance: None,
            joint_torque: None,
            dof,
            u_total: vec![0.0; nu],
            k: std::array::from_fn(|_| vec![0.0; nx]),
            y: vec![0.0; nx],
            tau: vec![0.0; dof],
            mass: vec![0.0; dof * dof],
            model,
        })
    }

    /// Adds an input disturbance (added to the controller's input before the plant sees it; the
    /// sum is not clamped — a disturbance is physics, not a command).
    pub fn with_disturbance(mut self, d: Disturbance) -> Self {
        self.disturbance = Some(d);
        self
    }

    /// Adds generalized forces τ_d(t, x) on the joints of a mechanical model: q̈ gains M(q)⁻¹ τ_d.
    /// A spring of stiffness k whose equilibrium is offset by q₀ is τ_d = k q₀. An error for a
    /// model without a chain.
    pub fn with_joint_torque(mut self, d: Disturbance) -> Result<Self, SimError> {
        if self.dof == 0 {
            return Err(SimError::Setup("joint torques need a mechanical model (a chain)".into()));
        }
        self.joint_torque = Some(d);
        Ok(self)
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

    /// ẋ(t, x) with `u` and the disturbances, into `self.k[stage]`.
    fn rate(&mut self, stage: usize, t: f64, x: &[f64], u: &[f64]) -> Result<(), SimError> {
        let fail = |e: ocp_runtime::ModelError| SimError::Plant { t, why: e.to_string() };
        self.u_total.copy_from_slice(u);
        if let Some(d) = &self.disturbance {
            d(t, x, &mut self.u_total);
        }
        let Plant { model, params, ws, k, .. } = self;
        model.xdot(x, &self.u_total, params, &mut k[stage], ws).map_err(fail)?;
        if let Some(d) = &self.joint_torque {
            let n = self.dof;
            self.tau.iter_mut().for_each(|v| *v = 0.0);
            d(t, x, &mut self.tau);
            self.model.mass_matrix(&x[..n], &self.params, &mut self.mass, &mut self.ws).map_err(fail)?;
            cholesky_in_place(&mut self.mass, n)
                .map_err(|_| SimError::Plant { t, why: "the mass matrix is not positive definite".into() })?;
            cholesky_solve(&self.mass, n, &mut self.tau);
            for i in 0..n {
                self.k[stage][n + i] += self.tau[i];
            }
        }
        Ok(())
    }

    /// Advances `x` (in place) from time `t` by `duration` seconds with input `u` held, in RK4
    /// steps of at most the plant step (disturbances evaluated at each stage's time). A
    /// non-finite state is an error (the plant diverged).
    pub fn advance(&mut self, x: &mut [f64], u: &[f64], t: f64, duration: f64) -> Result<(), SimError> {
        if duration <= 0.0 {
            return Ok(());
        }
        let nx = x.len();
        let steps = ((duration / self.step) - 1e-9).ceil().max(1.0) as usize;
        let h = duration / steps as f64;
        for s in 0..steps {
            let ts = t + s as f64 * h;
            self.rate(0, ts, x, u)?;
            for (stage, (c, tc)) in [(0.5, 0.5), (0.5, 0.5), (1.0, 1.0)].into_iter().enumerate() {
                let mut y = std::mem::take(&mut self.y);
                for i in 0..nx {
                    y[i] = x[i] + c * h * self.k[stage][i];
                }
                let r = self.rate(stage + 1, ts + tc * h, &y, u);
                self.y = y;
                r?;
            }
            let [k1, k2, k3, k4] = &self.k;
            for i in 0..nx {
                x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
            if x.iter().any(|v| !v.is_finite()) {
                return Err(SimError::Plant { t: ts, why: "the state became non-finite (the plant diverged)".into() });
            }
        }
        Ok(())
    }
}
