//! Fixed-step integration of a model's ODE (explicit Euler, semi-implicit Euler, classical
//! RK4), in any [`Real`]: the plant of every simulation, the rollouts of sampling MPC and the
//! RK4 step of generated crates.
//!
//! Integrators own their scratch vectors ([`Integrator::new`] allocates once); stepping
//! allocates nothing.

use crate::model::{check_len, Model};
use crate::real::Real;
use crate::ModelError;
use alloc::vec;
use alloc::vec::Vec;

/// A fixed-step integration scheme.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scheme {
    /// `x⁺ = x + dt f(x, u)`.
    Euler,
    /// Mechanical models: `q̇⁺ = q̇ + dt q̈(x)`, `q⁺ = q + dt q̇⁺`, other states by Euler
    /// (symplectic for conservative systems). Free-form models: as [`Scheme::Euler`].
    SemiImplicitEuler,
    /// Classical fourth-order Runge–Kutta with the input held over the step.
    Rk4,
}

/// A fixed-step integrator with its scratch memory.
#[derive(Clone, Debug)]
pub struct Integrator {
    scheme: Scheme,
    k: [Vec<f64>; 4],
    y: Vec<f64>,
}

impl Integrator {
    /// An integrator for models with `nx` states.
    pub fn new(scheme: Scheme, nx: usize) -> Self {
        Integrator { scheme, k: core::array::from_fn(|_| vec![0.0; nx]), y: vec![0.0; nx] }
    }

    /// The scheme.
    pub fn scheme(&self) -> Scheme {
        self.scheme
    }

    /// Advances `x` by `dt` with `u` held, into `x_next`.
    #[allow(clippy::too_many_arguments)]
    pub fn step<M: Model>(
        &mut self,
        m: &M,
        x: &[f64],
        u: &[f64],
        p: &[f64],
        dt: f64,
        x_next: &mut [f64],
        ws: &mut M::Workspace,
    ) -> Result<(), ModelError> {
        let nx = m.info().nx();
        check_len("x", x, nx)?;
        check_len("x_next", x_next, nx)?;
        if self.y.len() != nx {
            *self = Integrator::new(self.scheme, nx);
        }
        let dof = m.info().dof.unwrap_or(0);
        advance(self.scheme, dof, x, dt, &mut self.k, &mut self.y, x_next, |y, out| m.xdot(y, u, p, out, ws))
    }
}

/// One step of `scheme` in any [`Real`], with ẋ given by `f(x, ẋ)`: the integrators' arithmetic,
/// shared by [`Integrator::step`] (`f64`) and the rollout engine's SIMD lanes. `dof` is the
/// number of joint coordinates of a mechanical model (0 otherwise: semi-implicit is then Euler);
/// `k` and `y` are scratch of `x`'s length.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn advance<R: Real>(
    scheme: Scheme,
    dof: usize,
    x: &[R],
    dt: R,
    k: &mut [Vec<R>; 4],
    y: &mut [R],
    x_next: &mut [R],
    mut f: impl FnMut(&[R], &mut [R]) -> Result<(), ModelError>,
) -> Result<(), ModelError> {
    let nx = x.len();
    let [k1, k2, k3, k4] = k;
    match scheme {
        Scheme::Euler => {
            f(x, k1)?;
            for i in 0..nx {
                x_next[i] = x[i] + dt * k1[i];
            }
        }
        Scheme::SemiImplicitEuler => {
            f(x, k1)?;
            for i in 0..nx {
                x_next[i] = x[i] + dt * k1[i];
            }
            // q⁺ = q + dt q̇⁺ (k1[..dof] is q̇ itself, the old velocity).
            for i in 0..dof {
                x_next[i] = x[i] + dt * x_next[dof + i];
            }
        }
        Scheme::Rk4 => {
            let half = R::lit(0.5);
            f(x, k1)?;
            for i in 0..nx {
                y[i] = x[i] + half * dt * k1[i];
            }
            f(y, k2)?;
            for i in 0..nx {
                y[i] = x[i] + half * dt * k2[i];
            }
            f(y, k3)?;
            for i in 0..nx {
                y[i] = x[i] + dt * k3[i];
            }
            f(y, k4)?;
            let (two, sixth) = (R::lit(2.0), dt / R::lit(6.0));
            for i in 0..nx {
                x_next[i] = x[i] + sixth * (k1[i] + two * k2[i] + two * k3[i] + k4[i]);
            }
        }
    }
    Ok(())
}
