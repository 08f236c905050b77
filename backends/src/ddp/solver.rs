//! The iLQR iteration on a [`NonlinearProblem`]: derivatives along the nominal trajectory, the
//! backward pass (unconstrained or box-constrained) and the line-searched forward rollout.

use super::jacobian::{discrete_jacobians, StepJacobianScratch};
use super::settings::{DdpConstraint, DdpSettings};
use crate::control::{CostEvaluator, NonlinearProblem};
use crate::discretize::Integrator;
use crate::qp::{BoxQp, ProjectedNewton};
use ocp_runtime::linalg::{cholesky_in_place, cholesky_solve};
use ocp_runtime::model::Model;

/// What one solve did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct SolveInfo {
    /// Backward passes that were completed (with their forward line search).
    pub iterations: usize,
    /// J of the final nominal trajectory.
    pub cost: f64,
    /// Whether the relative decrease fell below the tolerance.
    pub converged: bool,
    /// The regularization μ passed its maximum (Q_uu never positive definite, or no step
    /// decreased the cost): the solve stopped there.
    pub regularization_limit: bool,
}

/// Buffers of the iteration (sizes fixed by nx, nu and T; nothing allocates per iteration).
#[derive(Clone, Debug)]
pub(crate) struct DdpCore {
    nx: usize,
    nu: usize,
    t: usize,
    /// Nominal states `(T + 1) × nx` and inputs `T × nu` (clamped), and their cost.
    pub xs: Vec<f64>,
    pub us: Vec<f64>,
    pub cost: f64,
    xs_new: Vec<f64>,
    us_new: Vec<f64>,
    fx: Vec<f64>,
    fu: Vec<f64>,
    lx: Vec<f64>,
    lu: Vec<f64>,
    lxx: Vec<f64>,
    luu: Vec<f64>,
    lux: Vec<f64>,
    kff: Vec<f64>,
    kfb: Vec<f64>,
    vx: Vec<f64>,
    vxx: Vec<f64>,
    qx: Vec<f64>,
    qu: Vec<f64>,
    qxx: Vec<f64>,
    quu: Vec<f64>,
    quu_reg: Vec<f64>,
    qux: Vec<f64>,
    vf: Vec<f64>,
    vu: Vec<f64>,
    quu_k: Vec<f64>,
    quu_kk: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    col: Vec<f64>,
    derivs: Vec<f64>,
    z: Vec<f64>,
    xn: Vec<f64>,
    box_qp: ProjectedNewton,
    jac: StepJacobianScratch,
    integrator: Integrator,
}

/// `ρ ‖viol(x)‖²`'s gradient and (diagonal) Hessian added to `gx`, `hxx`.
fn add_violation_derivatives(pb: &NonlinearProblem, x: &[f64], gx: &mut [f64], hxx: &mut [f64]) {
    let nx = x.len();
    let rho = pb.state_penalty;
    for (i, (&v, &(lo, hi))) in x.iter().zip(&pb.state_bounds).enumerate() {
        let d = if v < lo {
            v - lo
        } else if v > hi {
            v - hi
        } else {
            continue;
        };
        gx[i] += 2.0 * rho * d;
        hxx[i * nx + i] += 2.0 * rho;
    }
}

/// Central differences of `f` over `z` into `out = [f, ∇f, ∇²f]`: gradient with steps
/// ε^{1/3} max(1, |z_i|), Hessian with ε^{1/4} max(1, |z_i|).
fn numeric_derivatives(z: &mut [f64], out: &mut [f64], mut f: impl FnMut(&[f64]) -> f64) {
    let n = z.len();
    let f0 = f(z);
    out[0] = f0;
    let hg = |v: f64| f64::EPSILON.cbrt() * v.abs().max(1.0);
    let hh = |v: f64| f64::EPSILON.sqrt().sqrt() * v.abs().max(1.0);
    for i in 0..n {
        let v = z[i];
        let h = hg(v);
        z[i] = v + h;
        let fp = f(z);
        z[i] = v - h;
        let fm = f(z);
        z[i] = v;
        out[1 + i] = (fp - fm) / (2.0 * h);
        let h = hh(v);
        z[i] = v + h;
        let fp = f(z);
        z[i] = v - h;
        let fm = f(z);
        z[i] = v;
        out[1 + n + i * n + i] = (fp - 2.0 * f0 + fm) / (h * h);
    }
    for i in 0..n {
        for j in i + 1..n {
            let (vi, vj) = (z[i], z[j]);
            let (hi, hj) = (hh(vi), hh(vj));
            let mut e = |si: f64, sj: f64, z: &mut [f64]| {
                z[i] = vi + si * hi;
                z[j] = vj + sj * hj;
                let r = f(z);
                z[i] = vi;
                z[j] = vj;
                r
            };
            let d = (e(1.0, 1.0, z) - e(1.0, -1.0, z) - e(-1.0, 1.0, z) + e(-1.0, -1.0, z)) / (4.0 * hi * hj);
            out[1 + n + i * n + j] = d;
            out[1 + n + j * n + i] = d;
        }
    }
}

/// The nominal trajectory and gains of a forward pass `u = ū + α k + K (x − x̄)`.
struct Feedback<'a> {
    alpha: f64,
    xs: &'a [f64],
    us: &'a [f64],
    kff: &'a [f64],
    kfb: &'a [f64],
}

/// Rolls out from `x0`: the inputs in `us` (clamped in place), or with `feedback` the inputs
/// `ū + α k + K (x − x̄)` (clamped, written to `us`); states into `xs`. Returns J (`+∞` when not
/// finite or the model fails), summed exactly as [`NonlinearProblem::rollout`] sums it.
#[allow(clippy::too_many_arguments)]
fn rollout<M: Model>(
    model: &M,
    pb: &NonlinearProblem,
    eval: &mut CostEvaluator,
    ws: &mut M::Workspace,
    integrator: &mut Integrator,
    x0: &[f64],
    u_prev: &[f64],
    xs: &mut [f64],
    us: &mut [f64],
    feedback: Option<Feedback<'_>>,
) -> f64 {
    let (nx, nu, t) = (pb.nx(), pb.nu(), pb.horizon);
    xs[..nx].copy_from_slice(x0);
    let mut cost = 0.0;
    let mut finite = true;
    for k in 0..t {
        if let Some(fb) = &feedback {
            for a in 0..nu {
                let mut v = fb.us[k * nu + a] + fb.alpha * fb.kff[k * nu + a];
                for j in 0..nx {
                    v += fb.kfb[(k * nu + a) * nx + j] * (xs[k * nx + j] - fb.xs[k * nx + j]);
                }
                us[k * nu + a] = v;
            }
        }
        pb.clamp_input(&mut us[k * nu..(k + 1) * nu]);
        let (done, rest) = xs.split_at_mut((k + 1) * nx);
        let x = &done[k * nx..];
        let u = &us[k * nu..(k + 1) * nu];
        let up = if k == 0 { u_prev } else { &us[(k - 1) * nu..k * nu] };
        cost += eval.stage(x, u, up, pb);
        let xn = &mut rest[..nx];
        if pb.step(model, integrator, x, u, xn, ws).is_err() {
            finite = false;
            xn.fill(f64::NAN);
            break;
        }
        cost += pb.state_violation(xn);
    }
    if finite {
        cost += eval.terminal(&xs[t * nx..], pb);
    }
    if !finite || !cost.is_finite() {
        f64::INFINITY
    } else {
        cost
    }
}

impl DdpCore {
    pub fn new(nx: usize, nu: usize, t: usize, pb: &NonlinearProblem) -> DdpCore {
        let nz = nx + nu;
        DdpCore {
            nx,
            nu,
            t,
            xs: vec![0.0; (t + 1) * nx],
            us: vec![0.0; t * nu],
            cost: f64::INFINITY,
            xs_new: vec![0.0; (t + 1) * nx],
            us_new: vec![0.0; t * nu],
            fx: vec![0.0; t * nx * nx],
            fu: vec![0.0; t * nx * nu],
            lx: vec![0.0; (t + 1) * nx],
            lu: vec![0.0; t * nu],
            lxx: vec![0.0; (t + 1) * nx * nx],
            luu: vec![0.0; t * nu * nu],
            lux: vec![0.0; t * nu * nx],
            kff: vec![0.0; t * nu],
            kfb: vec![0.0; t * nu * nx],
            vx: vec![0.0; nx],
            vxx: vec![0.0; nx * nx],
            qx: vec![0.0; nx],
            qu: vec![0.0; nu],
            qxx: vec![0.0; nx * nx],
            quu: vec![0.0; nu * nu],
            quu_reg: vec![0.0; nu * nu],
            qux: vec![0.0; nu * nx],
            vf: vec![0.0; nx * nx],
            vu: vec![0.0; nx * nu],
            quu_k: vec![0.0; nu],
            quu_kk: vec![0.0; nu * nx],
            lo: vec![0.0; nu],
            hi: vec![0.0; nu],
            col: vec![0.0; nu],
            derivs: vec![0.0; 1 + nz + nz * nz],
            z: vec![0.0; nz],
            xn: vec![0.0; nx],
            box_qp: ProjectedNewton::new(),
            jac: StepJacobianScratch::new(nx, nu),
            integrator: Integrator::new(pb.scheme, nx),
        }
    }

    /// Whether the buffers fit `pb`.
    pub fn fits(&self, pb: &NonlinearProblem) -> bool {
        self.nx == pb.nx() && self.nu == pb.nu() && self.t == pb.horizon && self.integrator.scheme() == pb.scheme
    }

    /// Rolls out the nominal inputs in `us` (clamped in place) from `x0`: sets `xs` and `cost`.
    pub fn rollout_nominal<M: Model>(
        &mut self,
        model: &M,
        pb: &NonlinearProblem,
        eval: &mut CostEvaluator,
        ws: &mut M::Workspace,
        x0: &[f64],
        u_prev: &[f64],
    ) -> f64 {
        self.cost = rollout(model, pb, eval, ws, &mut self.integrator, x0, u_prev, &mut self.xs, &mut self.us, None);
        self.cost
    }

    /// Feedback gains around the nominal inputs in `us`: their rollout from `x0` (into `xs` and
    /// `cost`), the derivatives along it and one backward pass with `s.constraint`, μ raised
    /// from `s.regularization` until Q_uu is positive definite; the gains are then in
    /// [`Self::gains`]. `Ok(false)` when the rollout is not finite or μ would pass
    /// `s.regularization_max`; `Err` when the model fails along the trajectory.
    #[allow(clippy::too_many_arguments)]
    pub fn feedback_gains<M: Model>(
        &mut self,
        model: &M,
        pb: &NonlinearProblem,
        eval: &mut CostEvaluator,
        ws: &mut M::Workspace,
        x0: &[f64],
        u_prev: &[f64],
        s: &DdpSettings,
    ) -> Result<bool, String> {
        if !self.rollout_nominal(model, pb, eval, ws, x0, u_prev).is_finite() {
            return Ok(false);
        }
        self.derivatives(model, pb, eval, ws, u_prev)?;
        let mut mu = s.regularization;
        loop {
            self.kff.fill(0.0);
            if self.backward(pb, mu, s.constraint).is_some() {
                return Ok(true);
            }
            mu = (mu * s.regularization_factor).max(s.regularization_min);
            if mu > s.regularization_max {
                return Ok(false);
            }
        }
    }

    /// The feedback gains K_0..K_{T−1} of the last backward pass (`T × nu × nx`).
    pub fn gains(&self) -> &[f64] {
        &self.kfb
    }

    /// The feedforward steps k_0..k_{T−1} of the last backward pass (`T × nu`).
    pub fn steps(&self) -> &[f64] {
        &self.kff
    }

    /// Cost and dynamics derivatives along the nominal trajectory.
    fn derivatives<M: Model>(
        &mut self,
        model: &M,
        pb: &NonlinearProblem,
        eval: &mut CostEvaluator,
        ws: &mut M::Workspace,
        u_prev: &[f64],
    ) -> Result<(), String> {
        let (nx, nu, t) = (self.nx, self.nu, self.t);
        let nz = nx + nu;
        for k in 0..t {
            let x = &self.xs[k * nx..(k + 1) * nx];
            let u = &self.us[k * nu..(k + 1) * nu];
            let up = if k == 0 { u_prev } else { &self.us[(k - 1) * nu..k * nu] };
            discrete_jacobians(
                pb,
                model,
                x,
                u,
                &mut self.xn,
                &mut self.fx[k * nx * nx..(k + 1) * nx * nx],
                &mut self.fu[k * nx * nu..(k + 1) * nx * nu],
                &mut self.jac,
                ws,
            )
            .map_err(|e| format!("the model failed at step {k} of the horizon: {e}"))?;
            let d = &mut self.derivs;
            let symbolic = match eval.stage_derivatives(x, u, up, pb) {
                Some(v) if v.iter().all(|v| v.is_finite()) => {
                    d.copy_from_slice(v);
                    true
                }
                _ => false,
            };
            if !symbolic {
                self.z[..nx].copy_from_slice(x);
                self.z[nx..].copy_from_slice(u);
                numeric_derivatives(&mut self.z, d, |z| eval.stage(&z[..nx], &z[nx..], up, pb));
                if d.iter().any(|v| !v.is_finite()) {
                    return Err(format!("the stage cost's derivatives are not finite at step {k}"));
                }
            }
            let (g, h) = d[1..].split_at(nz);
            self.lx[k * nx..(k + 1) * nx].copy_from_slice(&g[..nx]);
            self.lu[k * nu..(k + 1) * nu].copy_from_slice(&g[nx..]);
            for i in 0..nx {
                self.lxx[(k * nx + i) * nx..(k * nx + i + 1) * nx].copy_from_slice(&h[i * nz..i * nz + nx]);
            }
            for i in 0..nu {
                let row = &h[(nx + i) * nz..(nx + i + 1) * nz];
                self.luu[(k * nu + i) * nu..(k * nu + i + 1) * nu].copy_from_slice(&row[nx..]);
                self.lux[(k * nu + i) * nx..(k * nu + i + 1) * nx].copy_from_slice(&row[..nx]);
            }
            if k > 0 {
                // ρ‖viol(x_k)‖² is charged after the step that reached x_k.
                let (lx, lxx) = (&mut self.lx[k * nx..(k + 1) * nx], &mut self.lxx[k * nx * nx..(k + 1) * nx * nx]);
                add_violation_derivatives(pb, x, lx, lxx);
            }
        }
        let x = &self.xs[t * nx..];
        let nd = 1 + nx + nx * nx;
        let d = &mut self.derivs[..nd];
        let symbolic = match eval.terminal_derivatives(x, pb) {
            Some(v) if v.iter().all(|v| v.is_finite()) => {
                d.copy_from_slice(v);
                true
            }
            _ => false,
        };
        if !symbolic {
            self.z[..nx].copy_from_slice(x);
            numeric_derivatives(&mut self.z[..nx], d, |z| eval.terminal(z, pb));
            if d.iter().any(|v| !v.is_finite()) {
                return Err("the terminal cost's derivatives are not finite".into());
            }
        }
        self.lx[t * nx..].copy_from_slice(&d[1..1 + nx]);
        self.lxx[t * nx * nx..].copy_from_slice(&d[1 + nx..]);
        let (lx, lxx) = (&mut self.lx[t * nx..], &mut self.lxx[t * nx * nx..]);
        add_violation_derivatives(pb, x, lx, lxx);
        Ok(())
    }

    /// The backward pass with regularization `mu` on Q_uu: gains into `kff`, `kfb`; returns the
    /// expected-change terms `(Σ kᵀ Q_u, ½ Σ kᵀ Q_uu k)`, or `None` where Q_uu (on the free
    /// inputs) is not positive definite.
    fn backward(&mut self, pb: &NonlinearProblem, mu: f64, constraint: DdpConstraint) -> Option<(f64, f64)> {
        let (nx, nu, t) = (self.nx, self.nu, self.t);
        self.vx.copy_from_slice(&self.lx[t * nx..]);
        self.vxx.copy_from_slice(&self.lxx[t * nx * nx..]);
        let (mut dv1, mut dv2) = (0.0, 0.0);
        for k in (0..t).rev() {
            let fx = &self.fx[k * nx * nx..(k + 1) * nx * nx];
            let fu = &self.fu[k * nx * nu..(k + 1) * nx * nu];
            // VF = V'xx fx, VU = V'xx fu.
            for i in 0..nx {
                for j in 0..nx {
                    let mut s = 0.0;
                    for m in 0..nx {
                        s += self.vxx[i * nx + m] * fx[m * nx + j];
                    }
                    self.vf[i * nx + j] = s;
                }
                for j in 0..nu {
                    let mut s = 0.0;
                    for m in 0..nx {
                        s += self.vxx[i * nx + m] * fu[m * nu + j];
                    }
                    self.vu[i * nu + j] = s;
                }
            }
            for i in 0..nx {
                let mut s = self.lx[k * nx + i];
                for m in 0..nx {
                    s += fx[m * nx + i] * self.vx[m];
                }
                self.qx[i] = s;
                for j in 0..nx {
                    let mut s = self.lxx[(k * nx + i) * nx + j];
                    for m in 0..nx {
                        s += fx[m * nx + i] * self.vf[m * nx + j];
                    }
                    self.qxx[i * nx + j] = s;
                }
            }
            for a in 0..nu {
                let mut s = self.lu[k * nu + a];
                for m in 0..nx {
                    s += fu[m * nu + a] * self.vx[m];
                }
                self.qu[a] = s;
                for b in 0..nu {
                    let mut s = self.luu[(k * nu + a) * nu + b];
                    for m in 0..nx {
                        s += fu[m * nu + a] * self.vu[m * nu + b];
                    }
                    self.quu[a * nu + b] = s;
                }
                for j in 0..nx {
                    let mut s = self.lux[(k * nu + a) * nx + j];
                    for m in 0..nx {
                        s += fu[m * nu + a] * self.vf[m * nx + j];
                    }
                    self.qux[a * nx + j] = s;
                }
            }
            // Symmetrize Q_uu (rounding) and regularize.
            for a in 0..nu {
                for b in 0..a {
                    let s = 0.5 * (self.quu[a * nu + b] + self.quu[b * nu + a]);
                    self.quu[a * nu + b] = s;
                    self.quu[b * nu + a] = s;
                }
            }
            self.quu_reg.copy_from_slice(&self.quu);
            for a in 0..nu {
                self.quu_reg[a * nu + a] += mu;
            }
            let kff = &mut self.kff[k * nu..(k + 1) * nu];
            let kfb = &mut self.kfb[k * nu * nx..(k + 1) * nu * nx];
            match constraint {
                DdpConstraint::Clamp => {
                    cholesky_in_place(&mut self.quu_reg, nu).ok()?;
                    for (v, q) in kff.iter_mut().zip(&self.qu) {
                        *v = -q;
                    }
                    cholesky_solve(&self.quu_reg, nu, kff);
                    for j in 0..nx {
                        for a in 0..nu {
                            self.col[a] = -self.qux[a * nx + j];
                        }
                        cholesky_solve(&self.quu_reg, nu, &mut self.col);
                        for a in 0..nu {
                            kfb[a * nx + j] = self.col[a];
                        }
                    }
                }
                DdpConstraint::BoxQp => {
                    let u = &self.us[k * nu..(k + 1) * nu];
                    for (a, (&(lo, hi), &ua)) in pb.input_bounds.iter().zip(u).enumerate() {
                        self.lo[a] = lo - ua;
                        self.hi[a] = hi - ua;
                    }
                    // Warm start: the last solution at this step (kff still holds it).
                    self.box_qp.solve_box(&self.quu_reg, &self.qu, &self.lo, &self.hi, kff).ok()?;
                    kfb.fill(0.0);
                    let free = self.box_qp.free_indices();
                    let nf = free.len();
                    for j in 0..nx {
                        for (f, &a) in free.iter().enumerate() {
                            self.col[f] = -self.qux[a * nx + j];
                        }
                        self.box_qp.solve_free(&mut self.col[..nf]);
                        for (f, &a) in free.iter().enumerate() {
                            kfb[a * nx + j] = self.col[f];
                        }
                    }
                }
            }
            // Value update valid for any k, K (Tassa, Erez & Todorov 2012):
            // Vx = Qx + Kᵀ Quu k + Kᵀ Qu + Quxᵀ k,  Vxx = Qxx + Kᵀ Quu K + Kᵀ Qux + Quxᵀ K.
            for a in 0..nu {
                let mut s = 0.0;
                for (q, v) in self.quu[a * nu..(a + 1) * nu].iter().zip(kff.iter()) {
                    s += q * v;
                }
                self.quu_k[a] = s;
                for j in 0..nx {
                    let mut s = 0.0;
                    for b in 0..nu {
                        s += self.quu[a * nu + b] * kfb[b * nx + j];
                    }
                    self.quu_kk[a * nx + j] = s;
                }
                dv1 += kff[a] * self.qu[a];
                dv2 += 0.5 * kff[a] * self.quu_k[a];
            }
            for i in 0..nx {
                let mut s = self.qx[i];
                for a in 0..nu {
                    s += kfb[a * nx + i] * (self.quu_k[a] + self.qu[a]) + self.qux[a * nx + i] * kff[a];
                }
                self.vx[i] = s;
                for j in 0..nx {
                    let mut s = self.qxx[i * nx + j];
                    for a in 0..nu {
                        s += kfb[a * nx + i] * (self.quu_kk[a * nx + j] + self.qux[a * nx + j])
                            + self.qux[a * nx + i] * kfb[a * nx + j];
                    }
                    self.vxx[i * nx + j] = s;
                }
            }
            for i in 0..nx {
                for j in 0..i {
                    let s = 0.5 * (self.vxx[i * nx + j] + self.vxx[j * nx + i]);
                    self.vxx[i * nx + j] = s;
                    self.vxx[j * nx + i] = s;
                }
            }
            if !self.vx.iter().chain(&self.vxx).all(|v| v.is_finite()) {
                return None;
            }
        }
        Some((dv1, dv2))
    }

    /// Up to `max_iterations` iLQR iterations from the nominal trajectory in `xs`, `us`, `cost`
    /// (set by [`DdpCore::rollout_nominal`]). `Err` when the model fails on the nominal
    /// trajectory's derivatives.
    #[allow(clippy::too_many_arguments)]
    pub fn solve<M: Model>(
        &mut self,
        model: &M,
        pb: &NonlinearProblem,
        eval: &mut CostEvaluator,
        ws: &mut M::Workspace,
        x0: &[f64],
        u_prev: &[f64],
        max_iterations: usize,
        s: &DdpSettings,
    ) -> Result<SolveInfo, String> {
        let mut mu = s.regularization;
        let mut info = SolveInfo { iterations: 0, cost: self.cost, converged: false, regularization_limit: false };
        self.kff.fill(0.0);
        let mut fresh = false;
        'outer: while info.iterations < max_iterations {
            if !fresh {
                self.derivatives(model, pb, eval, ws, u_prev)?;
                fresh = true;
            }
            info.iterations += 1;
            // Backward pass, raising μ until Q_uu is positive definite.
            let (dv1, dv2) = loop {
                match self.backward(pb, mu, s.constraint) {
                    Some(dv) => break dv,
                    None => {
                        mu = (mu * s.regularization_factor).max(s.regularization_min);
                        if mu > s.regularization_max {
                            info.regularization_limit = true;
                            break 'outer;
                        }
                        self.kff.fill(0.0);
                    }
                }
            };
            let expected_full = -(dv1 + dv2);
            if expected_full <= s.tolerance * self.cost.abs() {
                info.converged = true;
                break;
            }
            // Forward line search.
            let mut alpha = 1.0;
            let mut accepted = None;
            for _ in 0..s.line_search_steps {
                let feedback = Feedback { alpha, xs: &self.xs, us: &self.us, kff: &self.kff, kfb: &self.kfb };
                let (xs, us) = (&mut self.xs_new, &mut self.us_new);
                let j = rollout(model, pb, eval, ws, &mut self.integrator, x0, u_prev, xs, us, Some(feedback));
                let expected = -(alpha * dv1 + alpha * alpha * dv2);
                if j < self.cost && (expected <= 0.0 || self.cost - j >= s.armijo * expected) {
                    accepted = Some(j);
                    break;
                }
                alpha *= s.line_search_factor;
            }
            match accepted {
                Some(j) => {
                    let decrease = (self.cost - j) / self.cost.abs().max(f64::MIN_POSITIVE);
                    std::mem::swap(&mut self.xs, &mut self.xs_new);
                    std::mem::swap(&mut self.us, &mut self.us_new);
                    self.cost = j;
                    info.cost = j;
                    fresh = false;
                    mu /= s.regularization_factor;
                    if mu < s.regularization_min {
                        mu = 0.0;
                    }
                    if decrease < s.tolerance {
                        info.converged = true;
                        break;
                    }
                }
                None => {
                    mu = (mu * s.regularization_factor).max(s.regularization_min);
                    if mu > s.regularization_max {
                        info.regularization_limit = true;
                        break;
                    }
                }
            }
        }
        info.cost = self.cost;
        Ok(info)
    }
}
