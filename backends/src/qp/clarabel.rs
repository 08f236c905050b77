//! Clarabel (interior point) behind [`QpSolver`].
//!
//! Clarabel has no box cone, so bounds become rows of a nonnegative cone (`z ≤ hi` and
//! `−z ≤ −lo`, finite sides only) and equal bounds rows of the zero cone. Between calls the
//! solver object is kept: when the QP has the same pattern and the same finite bounds as last
//! time, only values are written (`update_P/q/A/b`, which need presolve off), so the symbolic
//! factorization is reused. Clarabel has no user warm start; `warm` is ignored.

use super::csc::Csc;
use super::solver::{QpSolution, QpSolver, QpStatus};
use super::storage::{QpRef, RowLabel};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use std::time::Instant;

/// Where a Clarabel row came from.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Source {
    /// Simple bound of variable i (sign +1: upper, −1: lower, 0: fixed).
    Bound(usize, i8),
    /// Equality row i.
    Equality(usize),
    /// General row i (sign as for bounds).
    General(usize, i8),
}

/// The Clarabel form of one QP: `min ½xᵀPx + qᵀx  s.t.  A x + s = b, s ∈ {0}ᵐ⁰ × ℝ₊ᵐ¹`.
struct Conic {
    p: CscMatrix<f64>,
    q: Vec<f64>,
    a: CscMatrix<f64>,
    b: Vec<f64>,
    n_zero: usize,
    sources: Vec<Source>,
}

/// The rows of the conic form: (source, sign) with zero-cone rows first.
fn plan_rows(qp: QpRef<'_>) -> (Vec<Source>, usize) {
    let mut zero = Vec::new();
    let mut nonneg = Vec::new();
    let (lo, hi, n_eq, glo, ghi) = match qp {
        QpRef::Sparse(s) => (&s.lo, &s.hi, s.e_rhs.len(), &s.glo, &s.ghi),
        QpRef::Dense(d) => (&d.lo, &d.hi, 0, &d.glo, &d.ghi),
    };
    for i in 0..n_eq {
        zero.push(Source::Equality(i));
    }
    let mut sides = |l: f64, h: f64, make: &dyn Fn(i8) -> Source| {
        if l == h {
            zero.push(make(0));
        } else {
            if h.is_finite() {
                nonneg.push(make(1));
            }
            if l.is_finite() {
                nonneg.push(make(-1));
            }
        }
    };
    for i in 0..lo.len() {
        sides(lo[i], hi[i], &|s| Source::Bound(i, s));
    }
    for i in 0..glo.len() {
        sides(glo[i], ghi[i], &|s| Source::General(i, s));
    }
    let n_zero = zero.len();
    zero.extend(nonneg);
    (zero, n_zero)
}

/// Column `j` of the general rows and of the equalities as (row, value) lists.
fn build_conic(qp: QpRef<'_>) -> Conic {
    let (sources, n_zero) = plan_rows(qp);
    let n = qp.n();
    let m = sources.len();
    // For each source row, its Clarabel row and sign (a variable or row may map to two rows).
    let mut bound_rows: Vec<Vec<(usize, f64)>> = vec![Vec::new(); n];
    let (n_eq, n_g) = (qp.n_eq(), qp.n_general());
    let mut eq_rows = vec![usize::MAX; n_eq];
    let mut g_rows: Vec<Vec<(usize, f64)>> = vec![Vec::new(); n_g];
    let mut b = vec![0.0; m];
    let (lo, hi, glo, ghi) = match qp {
        QpRef::Sparse(s) => (&s.lo, &s.hi, &s.glo, &s.ghi),
        QpRef::Dense(d) => (&d.lo, &d.hi, &d.glo, &d.ghi),
    };
    for (r, src) in sources.iter().enumerate() {
        match *src {
            Source::Bound(i, s) => {
                bound_rows[i].push((r, if s < 0 { -1.0 } else { 1.0 }));
                b[r] = if s < 0 { -lo[i] } else { hi[i] };
            }
            Source::Equality(i) => {
                eq_rows[i] = r;
                if let QpRef::Sparse(sp) = qp {
                    b[r] = sp.e_rhs[i];
                }
            }
            Source::General(i, s) => {
                g_rows[i].push((r, if s < 0 { -1.0 } else { 1.0 }));
                b[r] = if s < 0 { -glo[i] } else { ghi[i] };
            }
        }
    }
    let mut a = Csc::building(m, n);
    for j in 0..n {
        match qp {
            QpRef::Sparse(s) => {
                for k in s.e.colptr[j]..s.e.colptr[j + 1] {
                    a.push(eq_rows[s.e.rowval[k]], s.e.nzval[k]);
                }
                for k in s.g.colptr[j]..s.g.colptr[j + 1] {
                    for &(r, sign) in &g_rows[s.g.rowval[k]] {
                        a.push(r, sign * s.g.nzval[k]);
                    }
                }
            }
            QpRef::Dense(d) => {
                for i in 0..d.m {
                    for &(r, sign) in &g_rows[i] {
                        a.push(r, sign * d.g[j * d.m + i]);
                    }
                }
            }
        }
        for &(r, sign) in &bound_rows[j] {
            a.push(r, sign);
        }
        a.end_column();
    }
    let p = match qp {
        QpRef::Sparse(s) => s.p.clone(),
        QpRef::Dense(d) => {
            let mut p = Csc::building(n, n);
            for j in 0..n {
                for i in 0..=j {
                    p.push(i, d.p[j * n + i]);
                }
                p.end_column();
            }
            p
        }
    };
    let q = match qp {
        QpRef::Sparse(s) => s.q.clone(),
        QpRef::Dense(d) => d.q.clone(),
    };
    Conic {
        p: CscMatrix::new(n, n, p.colptr, p.rowval, p.nzval),
        q,
        a: CscMatrix::new(m, n, a.colptr, a.rowval, a.nzval),
        b,
        n_zero,
        sources,
    }
}

/// Clarabel with its solver object kept between calls.
pub struct ClarabelSolver {
    settings: DefaultSettings<f64>,
    kept: Option<Kept>,
}

struct Kept {
    solver: DefaultSolver<f64>,
    p_pattern: (Vec<usize>, Vec<usize>),
    a_pattern: (Vec<usize>, Vec<usize>),
    sources: Vec<Source>,
}

impl Default for ClarabelSolver {
    fn default() -> Self {
        Self::new()
    }
}

impl ClarabelSolver {
    /// Default tolerances (1e-8), presolve off so that data updates are allowed.
    pub fn new() -> Self {
        let settings = DefaultSettings {
            verbose: false,
            presolve_enable: false,
            input_sparse_dropzeros: false,
            max_iter: 200,
            ..DefaultSettings::default()
        };
        ClarabelSolver { settings, kept: None }
    }

    /// With feasibility and gap tolerances `tol` (Clarabel's `tol_feas`, `tol_gap_abs`, `tol_gap_rel`).
    pub fn with_tolerance(tol: f64) -> Self {
        let mut s = Self::new();
        s.settings.tol_feas = tol;
        s.settings.tol_gap_abs = tol;
        s.settings.tol_gap_rel = tol;
        s
    }

    /// Sets the iteration limit (default 200).
    pub fn set_max_iter(&mut self, max_iter: u32) {
        self.settings.max_iter = max_iter.max(1);
        self.kept = None;
    }

    fn failed(n: usize, why: String, t0: Instant) -> QpSolution {
        QpSolution {
            status: QpStatus::Failed(why),
            z: vec![0.0; n],
            y: Vec::new(),
            objective: f64::NAN,
            iterations: 0,
            solve_time_s: t0.elapsed().as_secs_f64(),
        }
    }
}

fn all_finite(qp: QpRef<'_>) -> bool {
    let fin = |v: &[f64]| v.iter().all(|x| x.is_finite());
    match qp {
        QpRef::Sparse(s) => fin(&s.p.nzval) && fin(&s.q) && fin(&s.e.nzval) && fin(&s.e_rhs) && fin(&s.g.nzval),
        QpRef::Dense(d) => fin(&d.p) && fin(&d.q) && fin(&d.g),
    }
}

impl QpSolver for ClarabelSolver {
    fn name(&self) -> &'static str {
        "clarabel"
    }

    fn supports(&self, _qp: QpRef<'_>) -> bool {
        true
    }

    fn solve(&mut self, qp: QpRef<'_>, _warm: Option<&[f64]>) -> QpSolution {
        let t0 = Instant::now();
        let n = qp.n();
        if let Err(why) = qp.check_dimensions() {
            return Self::failed(n, format!("QP dimensions do not agree: {why}"), t0);
        }
        if !all_finite(qp) {
            return Self::failed(n, "the QP data contain NaN or infinite values".into(), t0);
        }
        let conic = build_conic(qp);
        let reuse = self.kept.as_ref().is_some_and(|k| {
            k.sources == conic.sources
                && k.p_pattern.0 == conic.p.colptr
                && k.p_pattern.1 == conic.p.rowval
                && k.a_pattern.0 == conic.a.colptr
                && k.a_pattern.1 == conic.a.rowval
        });
        let mut updated = false;
        if reuse {
            if let Some(k) = self.kept.as_mut() {
                updated = k.solver.update_P(&conic.p.nzval).is_ok()
                    && k.solver.update_q(&conic.q).is_ok()
                    && k.solver.update_A(&conic.a.nzval).is_ok()
                    && k.solver.update_b(&conic.b).is_ok();
            }
        }
        if !updated {
            let mut cones = Vec::new();
            if conic.n_zero > 0 {
                cones.push(SupportedConeT::ZeroConeT(conic.n_zero));
            }
            if conic.sources.len() > conic.n_zero {
                cones.push(SupportedConeT::NonnegativeConeT(conic.sources.len() - conic.n_zero));
            }
            match DefaultSolver::new(&conic.p, &conic.q, &conic.a, &conic.b, &cones, self.settings.clone()) {
                Ok(solver) => {
                    self.kept = Some(Kept {
                        solver,
                        p_pattern: (conic.p.colptr.clone(), conic.p.rowval.clone()),
                        a_pattern: (conic.a.colptr.clone(), conic.a.rowval.clone()),
                        sources: conic.sources.clone(),
                    })
                }
                Err(e) => {
                    self.kept = None;
                    return Self::failed(n, format!("Clarabel rejected the problem: {e}"), t0);
                }
            }
        }
        let Some(kept) = self.kept.as_mut() else {
            return Self::failed(n, "no solver".into(), t0);
        };
        kept.solver.solve();
        let sol = &kept.solver.solution;
        let (n_eq, n_g) = (qp.n_eq(), qp.n_general());
        let mut y = vec![0.0; n + n_eq + n_g];
        for (r, src) in kept.sources.iter().enumerate() {
            let zr = sol.z[r];
            match *src {
                Source::Bound(i, s) => y[i] += if s < 0 { -zr } else { zr },
                Source::Equality(i) => y[n + i] += zr,
                Source::General(i, s) => y[n + n_eq + i] += if s < 0 { -zr } else { zr },
            }
        }
        let status = match sol.status {
            SolverStatus::Solved => QpStatus::Solved,
            SolverStatus::AlmostSolved => QpStatus::AlmostSolved,
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                QpStatus::Infeasible(certificate_rows(qp, &kept.sources, &sol.z))
            }
            SolverStatus::DualInfeasible | SolverStatus::AlmostDualInfeasible => QpStatus::Unbounded,
            SolverStatus::MaxIterations | SolverStatus::MaxTime => QpStatus::MaxIterations,
            other => QpStatus::Failed(format!("Clarabel stopped: {other:?}")),
        };
        let z = sol.x.clone();
        let iterations = sol.iterations as usize;
        let objective = if status.is_solved() { qp.objective(&z) } else { f64::NAN };
        QpSolution { status, z, y, objective, iterations, solve_time_s: t0.elapsed().as_secs_f64() }
    }
}

/// The constraints that carry the weight of Clarabel's infeasibility certificate (dual ray y with
/// Aᵀy = 0, bᵀy < 0): every row whose weight is within 1e-3 of the largest, largest first, at most 8.
fn certificate_rows(qp: QpRef<'_>, sources: &[Source], ray: &[f64]) -> Vec<RowLabel> {
    let (bound_labels, e_labels, g_labels) = match qp {
        QpRef::Sparse(s) => (&s.bound_labels, &s.e_labels[..], &s.g_labels),
        QpRef::Dense(d) => (&d.bound_labels, &[][..], &d.g_labels),
    };
    let label = |src: Source| match src {
        Source::Bound(i, _) => bound_labels.get(i).cloned().unwrap_or(RowLabel::Variable(i)),
        Source::Equality(i) => e_labels.get(i).cloned().unwrap_or(RowLabel::Variable(i)),
        Source::General(i, _) => g_labels.get(i).cloned().unwrap_or(RowLabel::Variable(i)),
    };
    let biggest = ray.iter().fold(0.0f64, |a, b| a.max(b.abs()));
    let mut rows: Vec<(f64, Source)> = ray
        .iter()
        .zip(sources)
        .filter(|(w, src)| w.abs() > 1e-3 * biggest && !matches!(src, Source::Equality(_)))
        .map(|(w, s)| (w.abs(), *s))
        .collect();
    rows.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut out: Vec<RowLabel> = Vec::new();
    for (_, s) in rows {
        let l = label(s);
        if !out.contains(&l) {
            out.push(l);
        }
        if out.len() == 8 {
            break;
        }
    }
    out
}
