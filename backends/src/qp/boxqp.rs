//! A dense solver for `min ½ zᵀ P z + qᵀ z + c  s.t.  lo ≤ z ≤ hi` with P positive definite: the
//! knot-parameterized condensed MPC QP when only inputs are bounded (linear knots, hold and full
//! parameterizations keep every input a convex combination of knots, so input bounds are knot
//! bounds).
//!
//! Method: the primal-dual active-set iteration of Hintermüller, Ito and Kunisch (a semismooth
//! Newton method: guess the active bounds, solve the free variables' equations with a Cholesky
//! factorization of `P_FF` by faer, re-guess from the primal values and the bound multipliers),
//! warm-started from the previous solution's active set. It usually ends in a few iterations;
//! should it cycle, a primal active-set method (feasible, monotone, finite) takes over from the
//! best point found.

use super::{QpRef, QpSolution, QpSolver, QpStatus};
use faer::linalg::solvers::Solve;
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
#[derive(Default)]
pub struct BoxQpSolver {
    last_active: Vec<Act>,
    /// Optimality tolerance on the gradient (relative to 1 + ‖q‖∞).
    pub tol: f64,
}

impl BoxQpSolver {
    /// Tolerance 1e-10.
    pub fn new() -> Self {
        BoxQpSolver { last_active: Vec::new(), tol: 1e-10 }
    }
}

/// Solves for the free variables with the others fixed at their bounds: `P_FF z_F = −q_F − P_FA z_A`.
fn solve_free(p: &[f64], q: &[f64], n: usize, act: &[Act], z: &mut [f64]) -> Result<(), &'static str> {
    let free: Vec<usize> = (0..n).filter(|&i| act[i] == Act::Free).collect();
    if free.is_empty() {
        return Ok(());
    }
    let nf = free.len();
    let pff = Mat::from_fn(nf, nf, |i, j| p[free[j] * n + free[i]]);
    let mut rhs = Mat::from_fn(nf, 1, |i, _| {
        let fi = free[i];
        let mut r = -q[fi];
        for j in 0..n {
            if act[j] != Act::Free {
                r -= p[j * n + fi] * z[j];
            }
        }
        r
    });
    let llt = pff.llt(Side::Lower).map_err(|_| "P is not positive definite on the free variables")?;
    llt.solve_in_place(rhs.as_mut());
    for (i, &fi) in free.iter().enumerate() {
        z[fi] = rhs[(i, 0)];
    }
    Ok(())
}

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

/// Whether (z, act) satisfies the KKT conditions to `tol`.
fn optimal(g: &[f64], z: &[f64], lo: &[f64], hi: &[f64], act: &[Act], tol: f64) -> bool {
    (0..z.len()).all(|i| match act[i] {
        Act::Free => g[i].abs() <= tol && z[i] >= lo[i] - tol && z[i] <= hi[i] + tol,
        Act::Lower => g[i] >= -tol,
        Act::Upper => g[i] <= tol,
    })
}

fn fix_at_bounds(z: &mut [f64], lo: &[f64], hi: &[f64], act: &[Act]) {
    for i in 0..z.len() {
        match act[i] {
            Act::Lower => z[i] = lo[i],
            Act::Upper => z[i] = hi[i],
            Act::Free => {}
        }
    }
}

/// Primal-dual active set; `None` when it did not settle within `max_iter`.
fn pdas(p: &[f64], q: &[f64], lo: &[f64], hi: &[f64], act: &mut Vec<Act>, tol: f64, iters: &mut usize) -> Result<Option<Vec<f64>>, &'static str> {
    let n = q.len();
    let max_iter = 2 * n + 10;
    let mut z = vec![0.0; n];
    for _ in 0..max_iter {
        *iters += 1;
        fix_at_bounds(&mut z, lo, hi, act);
        solve_free(p, q, n, act, &mut z)?;
        let g = gradient(p, q, n, &z);
        if optimal(&g, &z, lo, hi, act, tol) {
            return Ok(Some(z));
        }
        let mut next = act.clone();
        for i in 0..n {
            next[i] = match act[i] {
                Act::Free if z[i] < lo[i] => Act::Lower,
                Act::Free if z[i] > hi[i] => Act::Upper,
                Act::Free => Act::Free,
                Act::Lower if g[i] < 0.0 => Act::Free,
                Act::Upper if g[i] > 0.0 => Act::Free,
                a => a,
            };
        }
        if next == *act {
            return Ok(Some(z));
        }
        *act = next;
    }
    Ok(None)
}

/// Primal active set from a feasible start (finite: the objective decreases strictly).
fn primal_active_set(p: &[f64], q: &[f64], lo: &[f64], hi: &[f64], start: &[f64], tol: f64, iters: &mut usize) -> Result<(Vec<f64>, bool), &'static str> {
    let n = q.len();
    let mut z: Vec<f64> = (0..n).map(|i| start[i].clamp(lo[i], hi[i])).collect();
    let mut act: Vec<Act> = (0..n)
        .map(|i| if z[i] <= lo[i] { Act::Lower } else if z[i] >= hi[i] { Act::Upper } else { Act::Free })
        .collect();
    for _ in 0..(10 * n + 50) {
        *iters += 1;
        let mut target = z.clone();
        solve_free(p, q, n, &act, &mut target)?;
        // step towards the subproblem's minimizer, stopping at the first bound hit
        let mut alpha = 1.0f64;
        let mut blocking = None;
        for i in 0..n {
            if act[i] != Act::Free {
                continue;
            }
            let d = target[i] - z[i];
            if d < 0.0 && lo[i].is_finite() {
                let a = (lo[i] - z[i]) / d;
                if a < alpha {
                    alpha = a;
                    blocking = Some((i, Act::Lower));
                }
            } else if d > 0.0 && hi[i].is_finite() {
                let a = (hi[i] - z[i]) / d;
                if a < alpha {
                    alpha = a;
                    blocking = Some((i, Act::Upper));
                }
            }
        }
        for i in 0..n {
            if act[i] == Act::Free {
                z[i] += alpha.max(0.0) * (target[i] - z[i]);
            }
        }
        if let Some((i, a)) = blocking {
            act[i] = a;
            fix_at_bounds(&mut z, lo, hi, &act);
            continue;
        }
        // at the subproblem's minimizer: release the bound with the most wrong-signed multiplier
        let g = gradient(p, q, n, &z);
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
            Some(i) => act[i] = Act::Free,
            None => return Ok((z, true)),
        }
    }
    Ok((z, false))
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
        let fail = |why: String, n: usize| QpSolution {
            status: QpStatus::Failed(why),
            z: vec![0.0; n],
            y: Vec::new(),
            objective: f64::NAN,
            iterations: 0,
            solve_time_s: t0.elapsed().as_secs_f64(),
        };
        let QpRef::Dense(d) = qp else {
            return fail("the box-QP solver takes dense QPs only (use clarabel)".into(), qp.n());
        };
        let n = d.n;
        if d.m > 0 {
            return fail(format!("the box-QP solver takes simple bounds only, this QP has {} general rows (use clarabel)", d.m), n);
        }
        if d.p.len() != n * n || d.q.len() != n || d.lo.len() != n || d.hi.len() != n {
            return fail("QP dimensions do not agree".into(), n);
        }
        if !(d.p.iter().chain(&d.q).all(|v| v.is_finite())) || d.lo.iter().chain(&d.hi).any(|v| v.is_nan()) {
            return fail("the QP data contain NaN or infinite values".into(), n);
        }
        if let Some(i) = (0..n).find(|&i| d.lo[i] > d.hi[i]) {
            let label = d.bound_labels.get(i).cloned().unwrap_or(super::RowLabel::Variable(i));
            return QpSolution {
                status: QpStatus::Infeasible(vec![label]),
                z: vec![0.0; n],
                y: Vec::new(),
                objective: f64::NAN,
                iterations: 0,
                solve_time_s: t0.elapsed().as_secs_f64(),
            };
        }
        let tol = self.tol * (1.0 + d.q.iter().fold(0.0f64, |a, b| a.max(b.abs())));
        let mut act = if self.last_active.len() == n {
            self.last_active.clone()
        } else if let Some(w) = warm.filter(|w| w.len() == n) {
            (0..n)
                .map(|i| if w[i] <= d.lo[i] { Act::Lower } else if w[i] >= d.hi[i] { Act::Upper } else { Act::Free })
                .collect()
        } else {
            vec![Act::Free; n]
        };
        // an unbounded side cannot be active
        for i in 0..n {
            if (act[i] == Act::Lower && !d.lo[i].is_finite()) || (act[i] == Act::Upper && !d.hi[i].is_finite()) {
                act[i] = Act::Free;
            }
        }
        let mut iterations = 0;
        let result = match pdas(&d.p, &d.q, &d.lo, &d.hi, &mut act, tol, &mut iterations) {
            Ok(Some(z)) => Ok((z, true)),
            Ok(None) => {
                let start: Vec<f64> = warm.filter(|w| w.len() == n).map(|w| w.to_vec()).unwrap_or_else(|| vec![0.0; n]);
                primal_active_set(&d.p, &d.q, &d.lo, &d.hi, &start, tol, &mut iterations)
            }
            Err(e) => Err(e),
        };
        match result {
            Ok((z, converged)) => {
                let g = gradient(&d.p, &d.q, n, &z);
                // multipliers: y = −g on active bounds (positive on upper), 0 on free variables
                let mut y = vec![0.0; n];
                self.last_active.clear();
                for i in 0..n {
                    let a = if z[i] <= d.lo[i] && g[i] >= 0.0 {
                        Act::Lower
                    } else if z[i] >= d.hi[i] && g[i] <= 0.0 {
                        Act::Upper
                    } else {
                        Act::Free
                    };
                    if a != Act::Free {
                        y[i] = -g[i];
                    }
                    self.last_active.push(a);
                }
                let objective = qp.objective(&z);
                QpSolution {
                    status: if converged { QpStatus::Solved } else { QpStatus::MaxIterations },
                    z,
                    y,
                    objective,
                    iterations,
                    solve_time_s: t0.elapsed().as_secs_f64(),
                }
            }
            Err(why) => {
                self.last_active.clear();
                fail(why.into(), n)
            }
        }
    }
}
