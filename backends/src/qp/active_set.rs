//! A dense solver for `min ½ zᵀ P z + qᵀ z + c  s.t.  lo ≤ z ≤ hi` with P positive definite: the
//! knot-parameterized condensed MPC QP when only inputs are bounded (linear knots, hold and full
//! parameterizations keep every input a convex combination of knots, so input bounds are knot
//! bounds).
//!
//! Method: a primal active-set method. The iterate stays feasible; each iteration steps towards
//! the minimizer over the free variables (the others held at their bounds) and either stops at
//! the first bound in the way, which becomes active, or reaches it and releases the active bound
//! whose multiplier has the wrong sign. The objective decreases strictly, so no active set
//! repeats and the method ends. The Cholesky factor of `P_FF` is factorized once (faer) and then
//! updated: a released variable appends a row (one triangular solve), a newly bounded one is
//! deleted with Givens rotations — O(n²) per iteration instead of a new O(n³) factorization. The
//! active set of the last solve is the next solve's starting guess (in MPC the active set changes
//! little from one step to the next).
//!
//! [`BoxQpSolver`] is a [`QpSolver`] (for dense QPs without general rows) and a [`BoxQp`] (the
//! bare box QP, with the free set and its factor at the solution).

use super::boxqp::{BoxQp, BoxQpError, BoxQpInfo};
use super::solver::{QpSolution, QpSolver, QpStatus};
use super::storage::{QpRef, RowLabel};
use faer::{Mat, Side};
use std::time::Instant;

/// Which bound a variable sits on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Act {
    Free,
    Lower,
    Upper,
}

/// The dense box-QP solver; keeps the last active set as a warm start.
pub struct BoxQpSolver {
    last_active: Vec<Act>,
    /// The factor of `P_FF` over the free set of the last solution ([`BoxQp::solve_free`]).
    last_factor: Option<Factor>,
    /// Optimality tolerance on the gradient, relative to 1 + ‖q‖∞.
    pub tol: f64,
}

impl Default for BoxQpSolver {
    fn default() -> Self {
        Self::new()
    }
}

impl BoxQpSolver {
    /// Tolerance 1e-10.
    pub fn new() -> Self {
        BoxQpSolver { last_active: Vec::new(), last_factor: None, tol: 1e-10 }
    }

    /// The method on validated data (finite `p`, `q`; `lo ≤ hi`, no NaN): the starting active
    /// set (the last one, else from `warm`, else the clamped unconstrained minimizer), a few
    /// primal-dual iterations, then the primal active-set method. Forgets the last active set
    /// when the primal method fails.
    fn run(
        &mut self,
        p: &[f64],
        q: &[f64],
        lo: &[f64],
        hi: &[f64],
        warm: Option<&[f64]>,
    ) -> Result<Outcome, &'static str> {
        let n = q.len();
        let tol = self.tol * (1.0 + q.iter().fold(0.0f64, |a, b| a.max(b.abs())));
        let mut start = if self.last_active.len() == n {
            self.last_active.clone()
        } else if let Some(w) = warm.filter(|w| w.len() == n) {
            (0..n)
                .map(|i| {
                    if w[i] <= lo[i] {
                        Act::Lower
                    } else if w[i] >= hi[i] {
                        Act::Upper
                    } else {
                        Act::Free
                    }
                })
                .collect()
        } else {
            vec![Act::Free; n]
        };
        for i in 0..n {
            let fixed = lo[i] == hi[i];
            if fixed {
                start[i] = Act::Lower;
            } else if (start[i] == Act::Lower && !lo[i].is_finite()) || (start[i] == Act::Upper && !hi[i].is_finite()) {
                start[i] = Act::Free;
            }
        }
        let mut guess = None;
        if start.iter().all(|a| *a == Act::Free) {
            guess = Some(clamped_newton(p, q, lo, hi, &mut start)?);
        }
        let mut pdas_iters = 0;
        if let Ok(z) = primal_dual_sets(p, q, lo, hi, &mut start, 8, &mut pdas_iters) {
            guess = Some(z);
        }
        let out = active_set(p, q, lo, hi, &start, guess.as_deref(), tol);
        if out.is_err() {
            self.last_active.clear();
        }
        out
    }
}

/// The lower Cholesky factor of `P_FF` for an ordered free list, row-major with stride `n`.
struct Factor {
    n: usize,
    free: Vec<usize>,
    l: Vec<f64>,
}

impl Factor {
    fn new(p: &[f64], n: usize, free: Vec<usize>) -> Result<Self, &'static str> {
        let nf = free.len();
        let mut f = Factor { n, free, l: vec![0.0; n * n] };
        if nf == 0 {
            return Ok(f);
        }
        let pff = Mat::from_fn(nf, nf, |i, j| p[f.free[j] * n + f.free[i]]);
        let llt = pff.llt(Side::Lower).map_err(|_| "P is not positive definite")?;
        let lm = llt.L();
        for i in 0..nf {
            for j in 0..=i {
                f.l[i * n + j] = lm[(i, j)];
            }
        }
        Ok(f)
    }

    fn len(&self) -> usize {
        self.free.len()
    }

    /// Solves `L Lᵀ x = b` in place (b ordered like `free`).
    fn solve(&self, b: &mut [f64]) {
        let (n, nf) = (self.n, self.len());
        for i in 0..nf {
            let row = &self.l[i * n..i * n + i];
            let s: f64 = row.iter().zip(&b[..i]).map(|(a, x)| a * x).sum();
            b[i] = (b[i] - s) / self.l[i * n + i];
        }
        for i in (0..nf).rev() {
            let mut s = b[i];
            for k in i + 1..nf {
                s -= self.l[k * n + i] * b[k];
            }
            b[i] = s / self.l[i * n + i];
        }
    }

    /// Appends variable `v` to the free list.
    fn append(&mut self, p: &[f64], v: usize) -> Result<(), &'static str> {
        let (n, nf) = (self.n, self.len());
        let mut row: Vec<f64> = self.free.iter().map(|&j| p[v * n + j]).collect();
        for i in 0..nf {
            let s: f64 = (0..i).map(|k| self.l[i * n + k] * row[k]).sum();
            row[i] = (row[i] - s) / self.l[i * n + i];
        }
        let d = p[v * n + v] - row.iter().map(|x| x * x).sum::<f64>();
        if !(d > 1e-14 * p[v * n + v].abs()) {
            return Err("P is not positive definite (or too ill-conditioned) on the free variables");
        }
        self.l[nf * n..nf * n + nf].copy_from_slice(&row);
        self.l[nf * n + nf] = d.sqrt();
        self.free.push(v);
        Ok(())
    }

    /// Removes the variable at position `k` of the free list (Givens rotations restore the
    /// triangle).
    fn delete(&mut self, k: usize) {
        let (n, nf) = (self.n, self.len());
        // drop row k: rows below move up and carry one entry right of the diagonal
        for i in k..nf - 1 {
            for j in 0..=i + 1 {
                self.l[i * n + j] = self.l[(i + 1) * n + j];
            }
        }
        for j in 0..nf {
            self.l[(nf - 1) * n + j] = 0.0;
        }
        // rotate columns (j, j+1) to zero the entry (j, j+1), for j = k..nf−2
        for j in k..nf.saturating_sub(1) {
            let a = self.l[j * n + j];
            let b = self.l[j * n + j + 1];
            let r = a.hypot(b);
            if r == 0.0 {
                continue;
            }
            let (c, s) = (a / r, b / r);
            for i in j..nf - 1 {
                let x = self.l[i * n + j];
                let y = self.l[i * n + j + 1];
                self.l[i * n + j] = c * x + s * y;
                self.l[i * n + j + 1] = -s * x + c * y;
            }
        }
        for i in 0..nf {
            self.l[i * n + nf - 1] = 0.0;
        }
        self.free.remove(k);
        // keep the diagonal positive
        let nf = self.len();
        for j in 0..nf {
            if self.l[j * n + j] < 0.0 {
                for i in j..nf {
                    self.l[i * n + j] = -self.l[i * n + j];
                }
            }
        }
    }
}

/// g = P z + q.
fn gradient(p: &[f64], q: &[f64], n: usize, z: &[f64]) -> Vec<f64> {
    let mut g = q.to_vec();
    for j in 0..n {
        let zj = z[j];
        if zj != 0.0 {
            for (gi, pij) in g.iter_mut().zip(&p[j * n..(j + 1) * n]) {
                *gi += pij * zj;
            }
        }
    }
    g
}

struct Outcome {
    z: Vec<f64>,
    act: Vec<Act>,
    iterations: usize,
    converged: bool,
    /// The factor over the free variables of `act`.
    fac: Factor,
}

/// The first guess of a cold start: the unconstrained minimizer, clamped; variables it puts
/// outside their bounds start active.
fn clamped_newton(p: &[f64], q: &[f64], lo: &[f64], hi: &[f64], start: &mut [Act]) -> Result<Vec<f64>, &'static str> {
    let n = q.len();
    let fac = Factor::new(p, n, (0..n).collect())?;
    let mut z: Vec<f64> = q.iter().map(|v| -v).collect();
    fac.solve(&mut z);
    for i in 0..n {
        if start[i] == Act::Free {
            if z[i] < lo[i] {
                start[i] = Act::Lower;
            } else if z[i] > hi[i] {
                start[i] = Act::Upper;
            }
        }
    }
    Ok(z)
}

/// A few primal-dual active-set iterations (Hintermüller–Ito–Kunisch): re-guess the active
/// set from the primal values of the free variables and the multipliers of the bounded ones.
/// Often exact within a few iterations; the primal method then only confirms (or repairs) it.
fn primal_dual_sets(
    p: &[f64],
    q: &[f64],
    lo: &[f64],
    hi: &[f64],
    act: &mut [Act],
    max_iter: usize,
    iters: &mut usize,
) -> Result<Vec<f64>, &'static str> {
    let n = q.len();
    let mut z = vec![0.0; n];
    for _ in 0..max_iter {
        *iters += 1;
        for i in 0..n {
            z[i] = match act[i] {
                Act::Lower => lo[i],
                Act::Upper => hi[i],
                Act::Free => 0.0,
            };
        }
        let fac = Factor::new(p, n, (0..n).filter(|&i| act[i] == Act::Free).collect())?;
        let g0 = gradient(p, q, n, &z);
        let mut d: Vec<f64> = fac.free.iter().map(|&v| -g0[v]).collect();
        fac.solve(&mut d);
        for (k, &v) in fac.free.iter().enumerate() {
            z[v] = d[k];
        }
        let g = gradient(p, q, n, &z);
        let mut changed = false;
        for i in 0..n {
            let next = match act[i] {
                Act::Free if z[i] < lo[i] => Act::Lower,
                Act::Free if z[i] > hi[i] => Act::Upper,
                Act::Lower if g[i] < 0.0 && lo[i] < hi[i] => Act::Free,
                Act::Upper if g[i] > 0.0 && lo[i] < hi[i] => Act::Free,
                a => a,
            };
            changed |= next != act[i];
            act[i] = next;
        }
        if !changed {
            break;
        }
    }
    Ok(z)
}

fn active_set(
    p: &[f64],
    q: &[f64],
    lo: &[f64],
    hi: &[f64],
    start: &[Act],
    guess: Option<&[f64]>,
    tol: f64,
) -> Result<Outcome, &'static str> {
    let n = q.len();
    let mut act = start.to_vec();
    // a feasible start: active variables at their bounds, free ones at the guess, clamped
    let mut z: Vec<f64> = (0..n)
        .map(|i| match act[i] {
            Act::Lower => lo[i],
            Act::Upper => hi[i],
            Act::Free => guess.map_or(0.0, |g| g[i]).clamp(lo[i], hi[i]),
        })
        .collect();
    let mut fac = Factor::new(p, n, (0..n).filter(|&i| act[i] == Act::Free).collect())?;
    let mut g = gradient(p, q, n, &z);
    let max_iter = 20 * n + 100;
    let mut d = vec![0.0; n];
    for it in 1..=max_iter {
        let nf = fac.len();
        // Newton step on the free variables
        let mut step = false;
        if nf > 0 {
            for (k, &v) in fac.free.iter().enumerate() {
                d[k] = -g[v];
            }
            fac.solve(&mut d[..nf]);
            let size = d[..nf].iter().fold(0.0f64, |a, b| a.max(b.abs()));
            let zsize = fac.free.iter().fold(1.0f64, |a, &v| a.max(z[v].abs()));
            if size > 1e-15 * zsize {
                step = true;
            }
        }
        if step {
            let mut alpha = 1.0f64;
            let mut blocking: Option<(usize, Act)> = None;
            for (k, &v) in fac.free.iter().enumerate() {
                let dv = d[k];
                if dv < 0.0 && lo[v].is_finite() {
                    let a = (lo[v] - z[v]) / dv;
                    if a < alpha {
                        alpha = a.max(0.0);
                        blocking = Some((k, Act::Lower));
                    }
                } else if dv > 0.0 && hi[v].is_finite() {
                    let a = (hi[v] - z[v]) / dv;
                    if a < alpha {
                        alpha = a.max(0.0);
                        blocking = Some((k, Act::Upper));
                    }
                }
            }
            if alpha > 0.0 {
                for (k, &v) in fac.free.iter().enumerate() {
                    let dz = alpha * d[k];
                    z[v] += dz;
                    for (gi, pij) in g.iter_mut().zip(&p[v * n..(v + 1) * n]) {
                        *gi += pij * dz;
                    }
                }
            }
            if let Some((k, a)) = blocking {
                let v = fac.free[k];
                let target = if a == Act::Lower { lo[v] } else { hi[v] };
                let dz = target - z[v];
                z[v] = target;
                for (gi, pij) in g.iter_mut().zip(&p[v * n..(v + 1) * n]) {
                    *gi += pij * dz;
                }
                act[v] = a;
                fac.delete(k);
                continue;
            }
        }
        // at the subproblem's minimizer: release the bound whose multiplier is most wrong
        let mut worst = (tol, None);
        for i in 0..n {
            let wrong = match act[i] {
                Act::Lower => -g[i],
                Act::Upper => g[i],
                Act::Free => 0.0,
            };
            if wrong > worst.0 {
                worst = (wrong, Some(i));
            }
        }
        match worst.1 {
            Some(i) => {
                act[i] = Act::Free;
                fac.append(p, i)?;
            }
            None => {
                // polish: one exact Newton step on the free set from a fresh gradient
                let g = gradient(p, q, n, &z);
                let nf = fac.len();
                for (k, &v) in fac.free.iter().enumerate() {
                    d[k] = -g[v];
                }
                fac.solve(&mut d[..nf]);
                let inside = fac.free.iter().enumerate().all(|(k, &v)| z[v] + d[k] >= lo[v] && z[v] + d[k] <= hi[v]);
                if inside {
                    for (k, &v) in fac.free.iter().enumerate() {
                        z[v] += d[k];
                    }
                }
                return Ok(Outcome { z, act, iterations: it, converged: true, fac });
            }
        }
    }
    Ok(Outcome { z, act, iterations: max_iter, converged: false, fac })
}

impl QpSolver for BoxQpSolver {
    fn name(&self) -> &'static str {
        "boxqp"
    }

    fn supports(&self, qp: QpRef<'_>) -> bool {
        matches!(qp, QpRef::Dense(d) if d.m == 0)
    }

    fn solve(&mut self, qp: QpRef<'_>, warm: Option<&[f64]>) -> QpSolution {
        let t0 = Instant::now();
        let answer = |status: QpStatus, n: usize| QpSolution {
            status,
            z: vec![0.0; n],
            y: Vec::new(),
            objective: f64::NAN,
            iterations: 0,
            solve_time_s: t0.elapsed().as_secs_f64(),
        };
        let QpRef::Dense(d) = qp else {
            return answer(QpStatus::Failed("the box-QP solver takes dense QPs only (use clarabel)".into()), qp.n());
        };
        let n = d.n;
        if d.m > 0 {
            let why =
                format!("the box-QP solver takes simple bounds only, this QP has {} general rows (use clarabel)", d.m);
            return answer(QpStatus::Failed(why), n);
        }
        if let Err(why) = qp.check_dimensions() {
            return answer(QpStatus::Failed(format!("QP dimensions do not agree: {why}")), n);
        }
        if !(d.p.iter().chain(&d.q).all(|v| v.is_finite())) || d.lo.iter().chain(&d.hi).any(|v| v.is_nan()) {
            return answer(QpStatus::Failed("the QP data contain NaN or infinite values".into()), n);
        }
        if let Some(i) = (0..n).find(|&i| d.lo[i] > d.hi[i]) {
            let label = d.bound_labels.get(i).cloned().unwrap_or(RowLabel::Variable(i));
            return answer(QpStatus::Infeasible(vec![label]), n);
        }
        match self.run(&d.p, &d.q, &d.lo, &d.hi, warm) {
            Ok(out) => {
                let g = gradient(&d.p, &d.q, n, &out.z);
                let y: Vec<f64> = (0..n).map(|i| if out.act[i] == Act::Free { 0.0 } else { -g[i] }).collect();
                self.last_active = out.act;
                self.last_factor = Some(out.fac);
                let objective = qp.objective(&out.z);
                QpSolution {
                    status: if out.converged { QpStatus::Solved } else { QpStatus::MaxIterations },
                    z: out.z,
                    y,
                    objective,
                    iterations: out.iterations,
                    solve_time_s: t0.elapsed().as_secs_f64(),
                }
            }
            Err(why) => {
                self.last_factor = None;
                answer(QpStatus::Failed(why.into()), n)
            }
        }
    }
}

impl BoxQp for BoxQpSolver {
    /// [`BoxQp::solve_box`] by the active-set method of [`QpSolver::solve`] (the same steps and
    /// the same last-active-set warm start; `x` is the warm start where there is no last active
    /// set of this size). Checks the data: NaN or infinite `h`, `g` and NaN or empty bounds are
    /// errors.
    fn solve_box(
        &mut self,
        h: &[f64],
        g: &[f64],
        lo: &[f64],
        hi: &[f64],
        x: &mut [f64],
    ) -> Result<BoxQpInfo, BoxQpError> {
        self.last_factor = None;
        if !h.iter().chain(g).all(|v| v.is_finite()) {
            return Err(BoxQpError::NotFinite);
        }
        if let Some(i) = (0..g.len()).find(|&i| lo[i].is_nan() || hi[i].is_nan() || lo[i] > hi[i]) {
            return Err(BoxQpError::EmptyBounds(i));
        }
        for i in 0..x.len() {
            if !x[i].is_finite() {
                x[i] = 0.0;
            }
            x[i] = x[i].clamp(lo[i], hi[i]);
        }
        let out = self.run(h, g, lo, hi, Some(x)).map_err(|_| BoxQpError::NotPositiveDefinite)?;
        x.copy_from_slice(&out.z);
        self.last_active = out.act;
        self.last_factor = Some(out.fac);
        Ok(BoxQpInfo { iterations: out.iterations, converged: out.converged })
    }

    fn free_indices(&self) -> &[usize] {
        self.last_factor.as_ref().map_or(&[], |f| &f.free)
    }

    fn solve_free(&self, rhs: &mut [f64]) {
        if let Some(f) = &self.last_factor {
            f.solve(rhs);
        }
    }
}
