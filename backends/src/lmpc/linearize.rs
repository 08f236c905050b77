//! Linearization and discretization for linear MPC.
//!
//! Continuous models: about (x̄, ū), `ẋ ≈ A x + B u + w` with `A = ∂f/∂x`, `B = ∂f/∂u` from
//! [`Model::jacobians`] and `w = f(x̄, ū) − A x̄ − B ū`; then either the exact zero-order hold of
//! eqs. 4.7–4.10 / 5.2 (through the augmented matrix exponential, no `A⁻¹`) or forward Euler.
//!
//! Discrete models (chapter 4, eqs. 4.12–4.18): a model that gives `x_{k+1} = F(x_k, u_k)`
//! directly — such as a learned network — implements [`DiscreteStep`];
//! [`affine_from_discrete`] makes the affine model `x⁺ ≈ A x + B u + w` about (x̄, ū), and
//! [`VelocityMapStep`] builds the dissertation's composite step from a learned velocity map:
//! pressures by the first-order model of eq. 4.14, velocities from the map (eq. 4.11), positions
//! by the trapezoidal rule of eq. 4.13.

use super::problem::AffineDynamics;
use crate::control::MpcError;
use crate::discretize::zero_order_hold;
use ocp_runtime::model::Model;

/// How a continuous linearization becomes discrete.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Discretization {
    /// Exact zero-order hold (matrix exponential).
    #[default]
    ZeroOrderHold,
    /// `A_d = I + dt A`, `B_d = dt B`, `w_d = dt w`.
    Euler,
}

impl std::str::FromStr for Discretization {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "zoh" | "exact" => Ok(Discretization::ZeroOrderHold),
            "euler" => Ok(Discretization::Euler),
            _ => Err(format!("unknown discretization `{s}` (use zoh or euler)")),
        }
    }
}

/// Linearizes `model` about (x̄, ū) and discretizes over `dt`.
#[allow(clippy::too_many_arguments)]
pub fn linearize<M: Model>(
    model: &M,
    x: &[f64],
    u: &[f64],
    p: &[f64],
    dt: f64,
    how: Discretization,
    ws: &mut M::Workspace,
) -> Result<AffineDynamics, MpcError> {
    let info = model.info();
    let (nx, nu) = (info.nx(), info.nu());
    if !(dt.is_finite() && dt > 0.0) {
        return Err(MpcError::Setting(format!("the step must be a positive number of seconds, not {dt}")));
    }
    if x.iter().chain(u).chain(p).any(|v| !v.is_finite()) {
        return Err(MpcError::NotFinite("the linearization point (x, u or p)"));
    }
    let mut f = vec![0.0; nx];
    let mut a = vec![0.0; nx * nx];
    let mut b = vec![0.0; nx * nu];
    model.jacobians(x, u, p, &mut f, &mut a, &mut b, ws)?;
    if f.iter().chain(&a).chain(&b).any(|v| !v.is_finite()) {
        return Err(MpcError::NotFinite("the model's ẋ or Jacobians at this state"));
    }
    let w = affine_offset(f, &a, &b, x, u);
    match how {
        Discretization::ZeroOrderHold => {
            let d = zero_order_hold(&a, &b, &w, nx, nu, dt)?;
            Ok(AffineDynamics { nx, nu, a: d.a, b: d.b, w: d.w })
        }
        Discretization::Euler => {
            let mut ad: Vec<f64> = a.iter().map(|v| v * dt).collect();
            for i in 0..nx {
                ad[i * nx + i] += 1.0;
            }
            Ok(AffineDynamics {
                nx,
                nu,
                a: ad,
                b: b.iter().map(|v| v * dt).collect(),
                w: w.iter().map(|v| v * dt).collect(),
            })
        }
    }
}

/// `w = f − A x̄ − B ū`: the offset of the affine model `f ≈ A x + B u + w` about (x̄, ū).
fn affine_offset(mut f: Vec<f64>, a: &[f64], b: &[f64], x: &[f64], u: &[f64]) -> Vec<f64> {
    let (nx, nu) = (x.len(), u.len());
    for (i, wi) in f.iter_mut().enumerate() {
        *wi -= (0..nx).map(|j| a[i * nx + j] * x[j]).sum::<f64>() + (0..nu).map(|j| b[i * nu + j] * u[j]).sum::<f64>();
    }
    f
}

/// A model given as a discrete step `x_{k+1} = F(x_k, u_k)` with its Jacobians.
pub trait DiscreteStep {
    /// States.
    fn nx(&self) -> usize;
    /// Inputs.
    fn nu(&self) -> usize;
    /// `next = F(x, u)`, `a = ∂F/∂x` (row-major), `b = ∂F/∂u`.
    fn step_jacobians(
        &self,
        x: &[f64],
        u: &[f64],
        next: &mut [f64],
        a: &mut [f64],
        b: &mut [f64],
    ) -> Result<(), MpcError>;
}

/// `x⁺ ≈ A (x − x̄) + B (u − ū) + F(x̄, ū) = A x + B u + w` (eqs. 4.12 and 4.15).
pub fn affine_from_discrete(step: &dyn DiscreteStep, x: &[f64], u: &[f64]) -> Result<AffineDynamics, MpcError> {
    let (nx, nu) = (step.nx(), step.nu());
    if x.len() != nx || u.len() != nu {
        return Err(MpcError::Dimension { what: "linearization point", expected: nx + nu, found: x.len() + u.len() });
    }
    let mut next = vec![0.0; nx];
    let mut a = vec![0.0; nx * nx];
    let mut b = vec![0.0; nx * nu];
    step.step_jacobians(x, u, &mut next, &mut a, &mut b)?;
    if next.iter().chain(&a).chain(&b).any(|v| !v.is_finite()) {
        return Err(MpcError::NotFinite("the discrete step or its Jacobians"));
    }
    let w = affine_offset(next, &a, &b, x, u);
    Ok(AffineDynamics { nx, nu, a, b, w })
}

/// A learned velocity map `q̇_{k+1} = f(x_k, u_k)` (eq. 4.11) with its Jacobians.
pub trait VelocityMap {
    /// Number of joints (velocities).
    fn dof(&self) -> usize;
    /// `qd_next = f(x, u)`, `fx = ∂f/∂x` (`dof × nx`), `fu = ∂f/∂u` (`dof × nu`).
    fn eval(&self, x: &[f64], u: &[f64], qd_next: &mut [f64], fx: &mut [f64], fu: &mut [f64]) -> Result<(), MpcError>;
}

/// The chapter-4 composite discrete model with state `x = [p; q̇; q]` (pressures, velocities,
/// positions) and input `u = p_ref`: `p⁺ = α dt p_ref + (I − α dt) p` (eq. 4.14, α per pressure
/// channel), `q̇⁺ = f(x, u)` (eq. 4.11), `q⁺ = q + dt/2 (q̇ + q̇⁺)` (eq. 4.13); its Jacobian is
/// eq. 4.16–4.17.
pub struct VelocityMapStep<V> {
    /// The learned map.
    pub map: V,
    /// First-order pressure rates α (one per pressure and input).
    pub alpha: Vec<f64>,
    /// The step.
    pub dt: f64,
}

impl<V: VelocityMap> DiscreteStep for VelocityMapStep<V> {
    fn nx(&self) -> usize {
        self.alpha.len() + 2 * self.map.dof()
    }

    fn nu(&self) -> usize {
        self.alpha.len()
    }

    fn step_jacobians(
        &self,
        x: &[f64],
        u: &[f64],
        next: &mut [f64],
        a: &mut [f64],
        b: &mut [f64],
    ) -> Result<(), MpcError> {
        let (np, n) = (self.alpha.len(), self.map.dof());
        let nx = np + 2 * n;
        let nu = np;
        let dt = self.dt;
        let mut qd_next = vec![0.0; n];
        let mut fx = vec![0.0; n * nx];
        let mut fu = vec![0.0; n * nu];
        self.map.eval(x, u, &mut qd_next, &mut fx, &mut fu)?;
        a.iter_mut().for_each(|v| *v = 0.0);
        b.iter_mut().for_each(|v| *v = 0.0);
        for i in 0..np {
            let ad = self.alpha[i] * dt;
            next[i] = ad * u[i] + (1.0 - ad) * x[i];
            a[i * nx + i] = 1.0 - ad;
            b[i * nu + i] = ad;
        }
        for i in 0..n {
            let (rv, rq) = (np + i, np + n + i);
            next[rv] = qd_next[i];
            next[rq] = x[rq] + 0.5 * dt * (x[rv] + qd_next[i]);
            for j in 0..nx {
                a[rv * nx + j] = fx[i * nx + j];
                a[rq * nx + j] = 0.5 * dt * fx[i * nx + j];
            }
            a[rq * nx + rq] += 1.0;
            a[rq * nx + rv] += 0.5 * dt;
            for j in 0..nu {
                b[rv * nu + j] = fu[i * nu + j];
                b[rq * nu + j] = 0.5 * dt * fu[i * nu + j];
            }
        }
        Ok(())
    }
}
