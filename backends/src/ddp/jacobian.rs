//! The exact Jacobians of the discrete step [`NonlinearProblem::step`]: forward-mode chain rule
//! through the stages of the integrator, with the continuous Jacobians A = ∂f/∂x, B = ∂f/∂u of
//! [`Model::jacobians`] at every stage point (no finite differences).
//!
//! For one RK4 step of length h from `c` (whose derivatives with respect to the step's initial
//! state and input are `C_x`, `C_u`), with `k_i = f(y_i, u)`:
//!
//! ```text
//! y_1 = c,   y_2 = c + h/2 k_1,   y_3 = c + h/2 k_2,   y_4 = c + h k_3
//! ∂k_i/∂x = A_i ∂y_i/∂x,   ∂k_i/∂u = A_i ∂y_i/∂u + B_i          (A_i, B_i at (y_i, u))
//! c⁺ = c + h/6 (k_1 + 2 k_2 + 2 k_3 + k_4)   and the same combination of the derivatives
//! ```
//!
//! repeated for every sub-step (the input is held, so `∂u/∂u = I` in every stage). Euler is the
//! one-stage case; semi-implicit Euler of a mechanical model (`q⁺ = q + h q̇⁺`) adds `h` times the
//! new velocity rows to the position rows.

use crate::control::NonlinearProblem;
use crate::discretize::Scheme;
use ocp_runtime::{check_len, Model, ModelError};

/// Scratch memory of [`discrete_jacobians`] (allocated once per size; stepping allocates nothing).
#[derive(Clone, Debug, Default)]
pub struct StepJacobianScratch {
    nx: usize,
    nu: usize,
    /// Current state of the sub-step loop and its derivatives.
    c: Vec<f64>,
    cx: Vec<f64>,
    cu: Vec<f64>,
    /// Stage point and its derivatives.
    y: Vec<f64>,
    yx: Vec<f64>,
    yu: Vec<f64>,
    /// Continuous Jacobians at the stage point.
    a: Vec<f64>,
    b: Vec<f64>,
    /// Stage slopes k_i and their derivatives.
    k: [Vec<f64>; 4],
    kx: [Vec<f64>; 4],
    ku: [Vec<f64>; 4],
}

impl StepJacobianScratch {
    /// Scratch for a model with `nx` states and `nu` inputs.
    pub fn new(nx: usize, nu: usize) -> StepJacobianScratch {
        StepJacobianScratch {
            nx,
            nu,
            c: vec![0.0; nx],
            cx: vec![0.0; nx * nx],
            cu: vec![0.0; nx * nu],
            y: vec![0.0; nx],
            yx: vec![0.0; nx * nx],
            yu: vec![0.0; nx * nu],
            a: vec![0.0; nx * nx],
            b: vec![0.0; nx * nu],
            k: std::array::from_fn(|_| vec![0.0; nx]),
            kx: std::array::from_fn(|_| vec![0.0; nx * nx]),
            ku: std::array::from_fn(|_| vec![0.0; nx * nu]),
        }
    }
}

/// One stage: `k = f(y, u)`, `kx = A yx`, `ku = A yu + B` (y and its derivatives in the scratch).
#[allow(clippy::too_many_arguments)]
fn stage<M: Model>(
    model: &M,
    u: &[f64],
    p: &[f64],
    s: &mut StepJacobianScratch,
    i: usize,
    ws: &mut M::Workspace,
) -> Result<(), ModelError> {
    let (nx, nu) = (s.nx, s.nu);
    model.jacobians(&s.y, u, p, &mut s.k[i], &mut s.a, &mut s.b, ws)?;
    let (kx, ku) = (&mut s.kx[i], &mut s.ku[i]);
    kx.fill(0.0);
    ku.copy_from_slice(&s.b);
    for r in 0..nx {
        for m in 0..nx {
            let arm = s.a[r * nx + m];
            if arm == 0.0 {
                continue;
            }
            for j in 0..nx {
                kx[r * nx + j] += arm * s.yx[m * nx + j];
            }
            for j in 0..nu {
                ku[r * nu + j] += arm * s.yu[m * nu + j];
            }
        }
    }
    Ok(())
}

/// `y = c + w k_i` and the same for the derivatives.
fn stage_point(s: &mut StepJacobianScratch, i: usize, w: f64) {
    for r in 0..s.nx {
        s.y[r] = s.c[r] + w * s.k[i][r];
    }
    for (y, (c, k)) in s.yx.iter_mut().zip(s.cx.iter().zip(&s.kx[i])) {
        *y = c + w * k;
    }
    for (y, (c, k)) in s.yu.iter_mut().zip(s.cu.iter().zip(&s.ku[i])) {
        *y = c + w * k;
    }
}

/// The discrete step `x⁺ = step(x, u)` of `problem` (its scheme, `dt` and `substeps`, the input
/// held) and its exact Jacobians `fx = ∂x⁺/∂x` (`nx × nx`) and `fu = ∂x⁺/∂u` (`nx × nu`), both
/// row-major, by the chain rule through every stage of the integrator with [`Model::jacobians`]
/// at each stage point. `x_next` is computed from the ẋ that [`Model::jacobians`] returns with
/// the same operations as [`NonlinearProblem::step`], so it equals that step up to the rounding
/// of the two ẋ paths (bit for bit where they agree).
#[allow(clippy::too_many_arguments)]
pub fn discrete_jacobians<M: Model>(
    problem: &NonlinearProblem,
    model: &M,
    x: &[f64],
    u: &[f64],
    x_next: &mut [f64],
    fx: &mut [f64],
    fu: &mut [f64],
    scratch: &mut StepJacobianScratch,
    ws: &mut M::Workspace,
) -> Result<(), ModelError> {
    let (nx, nu) = (model.info().nx(), model.info().nu());
    check_len("x", x, nx)?;
    check_len("u", u, nu)?;
    check_len("x_next", x_next, nx)?;
    check_len("fx", fx, nx * nx)?;
    check_len("fu", fu, nx * nu)?;
    if scratch.nx != nx || scratch.nu != nu || scratch.c.len() != nx {
        *scratch = StepJacobianScratch::new(nx, nu);
    }
    let s = scratch;
    let p = &problem.params;
    let h = problem.dt / problem.substeps.max(1) as f64;
    s.c.copy_from_slice(x);
    s.cx.fill(0.0);
    for i in 0..nx {
        s.cx[i * nx + i] = 1.0;
    }
    s.cu.fill(0.0);
    for _ in 0..problem.substeps.max(1) {
        // Stage 1 at c itself.
        s.y.copy_from_slice(&s.c);
        s.yx.copy_from_slice(&s.cx);
        s.yu.copy_from_slice(&s.cu);
        stage(model, u, p, s, 0, ws)?;
        match problem.scheme {
            Scheme::Euler => {
                combine(s, |k| h * k[0]);
            }
            Scheme::SemiImplicitEuler => {
                combine(s, |k| h * k[0]);
                // q⁺ = q + h q̇⁺ on the position rows (the velocity rows are already new).
                let n = model.info().dof.unwrap_or(0).min(nx / 2);
                for i in 0..n {
                    s.c[i] = s.y[i] + h * s.c[n + i];
                    for j in 0..nx {
                        s.cx[i * nx + j] = s.yx[i * nx + j] + h * s.cx[(n + i) * nx + j];
                    }
                    for j in 0..nu {
                        s.cu[i * nu + j] = s.yu[i * nu + j] + h * s.cu[(n + i) * nu + j];
                    }
                }
            }
            Scheme::Rk4 => {
                stage_point(s, 0, 0.5 * h);
                stage(model, u, p, s, 1, ws)?;
                stage_point(s, 1, 0.5 * h);
                stage(model, u, p, s, 2, ws)?;
                stage_point(s, 2, h);
                stage(model, u, p, s, 3, ws)?;
                combine(s, |k| h / 6.0 * (k[0] + 2.0 * k[1] + 2.0 * k[2] + k[3]));
            }
        }
    }
    x_next.copy_from_slice(&s.c);
    fx.copy_from_slice(&s.cx);
    fu.copy_from_slice(&s.cu);
    Ok(())
}

/// `c ← c + g(k)` elementwise for the state and both derivative blocks; the old `c` (and its
/// derivatives) are left in `y` (and `yx`, `yu`) for the semi-implicit position update.
fn combine(s: &mut StepJacobianScratch, g: impl Fn([f64; 4]) -> f64) {
    let StepJacobianScratch { c, cx, cu, y, yx, yu, k, kx, ku, .. } = s;
    y.copy_from_slice(c);
    yx.copy_from_slice(cx);
    yu.copy_from_slice(cu);
    for (i, v) in c.iter_mut().enumerate() {
        *v = y[i] + g([k[0][i], k[1][i], k[2][i], k[3][i]]);
    }
    for (i, v) in cx.iter_mut().enumerate() {
        *v = yx[i] + g([kx[0][i], kx[1][i], kx[2][i], kx[3][i]]);
    }
    for (i, v) in cu.iter_mut().enumerate() {
        *v = yu[i] + g([ku[0][i], ku[1][i], ku[2][i], ku[3][i]]);
    }
}
