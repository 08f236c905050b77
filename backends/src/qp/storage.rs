//! QP storage: the sparse ([`SparseQp`], CSC) and dense ([`DenseQp`]) forms of
//! `min ½ zᵀ P z + qᵀ z + c` with simple bounds, equalities and general rows, the view solvers
//! take ([`QpRef`]: sizes, objective, infeasibility, KKT residual) and the labels of the rows
//! ([`RowLabel`]).

use super::csc::Csc;
use std::fmt;

/// What a constraint row constrains, for messages.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum RowLabel {
    /// The dynamics `x_{k+1} = A x_k + B u_k + w` of stage `stage`, state component `index`.
    Dynamics {
        /// Stage k (the row defines x_{k+1}).
        stage: usize,
        /// State component.
        index: usize,
    },
    /// A bound on state `index` at step `stage`.
    StateBound {
        /// Step k.
        stage: usize,
        /// State component.
        index: usize,
    },
    /// A bound on input `index` at step `stage` (or on knot `stage` when knots are bounded).
    InputBound {
        /// Step k, or the knot number for knot bounds.
        stage: usize,
        /// Input channel.
        index: usize,
        /// Whether `stage` numbers a knot rather than a time step.
        knot: bool,
    },
    /// A variable bound of a QP with no further meaning.
    Variable(usize),
}

impl fmt::Display for RowLabel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RowLabel::Dynamics { stage, index } => write!(f, "dynamics of state {index} from step {stage}"),
            RowLabel::StateBound { stage, index } => write!(f, "bound on state {index} at step {stage}"),
            RowLabel::InputBound { stage, index, knot: true } => write!(f, "bound on input {index} at knot {stage}"),
            RowLabel::InputBound { stage, index, knot: false } => write!(f, "bound on input {index} at step {stage}"),
            RowLabel::Variable(i) => write!(f, "bound on variable {i}"),
        }
    }
}

/// A sparse QP. `P` holds the upper triangle (including the diagonal) in CSC.
#[derive(Clone, Debug, PartialEq)]
pub struct SparseQp {
    /// Upper triangle of P (`n × n`).
    pub p: Csc,
    /// Linear term (`n`).
    pub q: Vec<f64>,
    /// Constant term.
    pub c: f64,
    /// Simple bounds on z (±∞ where none).
    pub lo: Vec<f64>,
    /// Simple upper bounds on z.
    pub hi: Vec<f64>,
    /// Labels of the simple bounds.
    pub bound_labels: Vec<RowLabel>,
    /// Equality rows E (`n_eq × n`).
    pub e: Csc,
    /// Right-hand side of the equalities.
    pub e_rhs: Vec<f64>,
    /// Labels of the equality rows.
    pub e_labels: Vec<RowLabel>,
    /// General inequality rows G (`m × n`).
    pub g: Csc,
    /// Lower bounds of G z.
    pub glo: Vec<f64>,
    /// Upper bounds of G z.
    pub ghi: Vec<f64>,
    /// Labels of the G rows.
    pub g_labels: Vec<RowLabel>,
}

/// A dense QP (column-major matrices).
#[derive(Clone, Debug, PartialEq)]
pub struct DenseQp {
    /// Number of variables.
    pub n: usize,
    /// P, full symmetric `n × n`, column-major.
    pub p: Vec<f64>,
    /// Linear term.
    pub q: Vec<f64>,
    /// Constant term.
    pub c: f64,
    /// Simple lower bounds on z.
    pub lo: Vec<f64>,
    /// Simple upper bounds on z.
    pub hi: Vec<f64>,
    /// Labels of the simple bounds.
    pub bound_labels: Vec<RowLabel>,
    /// General rows G (`m × n`, column-major).
    pub g: Vec<f64>,
    /// Number of general rows.
    pub m: usize,
    /// Lower bounds of G z.
    pub glo: Vec<f64>,
    /// Upper bounds of G z.
    pub ghi: Vec<f64>,
    /// Labels of the G rows.
    pub g_labels: Vec<RowLabel>,
}

/// Either storage.
#[derive(Clone, Copy, Debug)]
pub enum QpRef<'a> {
    /// Sparse.
    Sparse(&'a SparseQp),
    /// Dense.
    Dense(&'a DenseQp),
}

impl QpRef<'_> {
    /// Number of variables.
    pub fn n(&self) -> usize {
        match self {
            QpRef::Sparse(s) => s.q.len(),
            QpRef::Dense(d) => d.n,
        }
    }

    /// Number of equality rows.
    pub fn n_eq(&self) -> usize {
        match self {
            QpRef::Sparse(s) => s.e_rhs.len(),
            QpRef::Dense(_) => 0,
        }
    }

    /// Number of general inequality rows.
    pub fn n_general(&self) -> usize {
        match self {
            QpRef::Sparse(s) => s.glo.len(),
            QpRef::Dense(d) => d.m,
        }
    }

    /// Checks that every vector and matrix has the size the others imply; the message names the
    /// first that does not.
    pub fn check_dimensions(&self) -> Result<(), String> {
        let expect = |what: &str, found: usize, expected: usize| {
            if found == expected {
                Ok(())
            } else {
                Err(format!("{what} has {found} entries, expected {expected}"))
            }
        };
        let csc_ok = |what: &str, m: &Csc, rows: usize, cols: usize| -> Result<(), String> {
            if m.m != rows || m.n != cols || m.colptr.len() != cols + 1 {
                return Err(format!("{what} is {}×{}, expected {rows}×{cols}", m.m, m.n));
            }
            let nnz = *m.colptr.last().unwrap_or(&0);
            if nnz != m.rowval.len() || nnz != m.nzval.len() || m.colptr.windows(2).any(|w| w[0] > w[1]) {
                return Err(format!("{what} has inconsistent column pointers"));
            }
            if m.rowval.iter().any(|&r| r >= rows) {
                return Err(format!("{what} has a row index out of range"));
            }
            Ok(())
        };
        match self {
            QpRef::Sparse(s) => {
                let n = s.q.len();
                csc_ok("P", &s.p, n, n)?;
                expect("lo", s.lo.len(), n)?;
                expect("hi", s.hi.len(), n)?;
                csc_ok("E", &s.e, s.e_rhs.len(), n)?;
                csc_ok("G", &s.g, s.glo.len(), n)?;
                expect("ghi", s.ghi.len(), s.glo.len())
            }
            QpRef::Dense(d) => {
                let n = d.n;
                expect("P", d.p.len(), n * n)?;
                expect("q", d.q.len(), n)?;
                expect("lo", d.lo.len(), n)?;
                expect("hi", d.hi.len(), n)?;
                expect("G", d.g.len(), d.m * n)?;
                expect("glo", d.glo.len(), d.m)?;
                expect("ghi", d.ghi.len(), d.m)
            }
        }
    }

    /// ½ zᵀ P z + qᵀ z + c.
    pub fn objective(&self, z: &[f64]) -> f64 {
        let mut pz = vec![0.0; z.len()];
        self.p_times(z, &mut pz);
        let (q, c) = match self {
            QpRef::Sparse(s) => (&s.q, s.c),
            QpRef::Dense(d) => (&d.q, d.c),
        };
        z.iter().zip(&pz).map(|(zi, pi)| 0.5 * zi * pi).sum::<f64>()
            + q.iter().zip(z).map(|(a, b)| a * b).sum::<f64>()
            + c
    }

    /// `out = P z` (P symmetric; the sparse form stores the upper triangle).
    pub fn p_times(&self, z: &[f64], out: &mut [f64]) {
        out.iter_mut().for_each(|o| *o = 0.0);
        match self {
            QpRef::Sparse(s) => s.p.symmetric_upper_times(z, out),
            QpRef::Dense(d) => {
                for j in 0..d.n {
                    let col = &d.p[j * d.n..(j + 1) * d.n];
                    for (o, a) in out.iter_mut().zip(col) {
                        *o += a * z[j];
                    }
                }
            }
        }
    }

    /// The worst violation of the constraints by `z` (0 when feasible), scaled by 1 + |bound|.
    pub fn infeasibility(&self, z: &[f64]) -> f64 {
        let viol = |v: f64, lo: f64, hi: f64| {
            let below = if lo.is_finite() { (lo - v) / (1.0 + lo.abs()) } else { 0.0 };
            let above = if hi.is_finite() { (v - hi) / (1.0 + hi.abs()) } else { 0.0 };
            below.max(above).max(0.0)
        };
        let mut worst: f64 = 0.0;
        match self {
            QpRef::Sparse(s) => {
                for i in 0..z.len() {
                    worst = worst.max(viol(z[i], s.lo[i], s.hi[i]));
                }
                let mut r = vec![0.0; s.e_rhs.len()];
                s.e.times(z, &mut r);
                for (ri, ei) in r.iter().zip(&s.e_rhs) {
                    worst = worst.max(viol(*ri, *ei, *ei));
                }
                let mut r = vec![0.0; s.glo.len()];
                s.g.times(z, &mut r);
                for i in 0..r.len() {
                    worst = worst.max(viol(r[i], s.glo[i], s.ghi[i]));
                }
            }
            QpRef::Dense(d) => {
                for i in 0..z.len() {
                    worst = worst.max(viol(z[i], d.lo[i], d.hi[i]));
                }
                let mut r = vec![0.0; d.m];
                for j in 0..d.n {
                    for i in 0..d.m {
                        r[i] += d.g[j * d.m + i] * z[j];
                    }
                }
                for i in 0..d.m {
                    worst = worst.max(viol(r[i], d.glo[i], d.ghi[i]));
                }
            }
        }
        worst
    }

    /// The KKT residual of a primal-dual pair: `‖P z + q + Σ yᵢ aᵢ‖∞` relative to
    /// `1 + ‖q‖∞`, the constraint violation, and the complementarity and dual-sign errors.
    /// Multipliers `y` are ordered as bounds (n), equalities, general rows; a positive value acts on
    /// the upper bound, a negative one on the lower bound.
    pub fn kkt_residual(&self, z: &[f64], y: &[f64]) -> f64 {
        let n = z.len();
        let mut grad = vec![0.0; n];
        self.p_times(z, &mut grad);
        let q = match self {
            QpRef::Sparse(s) => &s.q,
            QpRef::Dense(d) => &d.q,
        };
        for (g, qi) in grad.iter_mut().zip(q) {
            *g += qi;
        }
        // bounds, then rows: (value, lo, hi, multiplier)
        let mut rows: Vec<(f64, f64, f64, f64)> = Vec::new();
        match self {
            QpRef::Sparse(s) => {
                for i in 0..n {
                    grad[i] += y[i];
                    rows.push((z[i], s.lo[i], s.hi[i], y[i]));
                }
                let ne = s.e_rhs.len();
                let mut r = vec![0.0; ne];
                s.e.times(z, &mut r);
                s.e.transpose_times_add(&y[n..n + ne], &mut grad);
                for i in 0..ne {
                    rows.push((r[i], s.e_rhs[i], s.e_rhs[i], y[n + i]));
                }
                let m = s.glo.len();
                let mut r = vec![0.0; m];
                s.g.times(z, &mut r);
                s.g.transpose_times_add(&y[n + ne..n + ne + m], &mut grad);
                for i in 0..m {
                    rows.push((r[i], s.glo[i], s.ghi[i], y[n + ne + i]));
                }
            }
            QpRef::Dense(d) => {
                for i in 0..n {
                    grad[i] += y[i];
                    rows.push((z[i], d.lo[i], d.hi[i], y[i]));
                }
                let mut r = vec![0.0; d.m];
                for j in 0..n {
                    for i in 0..d.m {
                        r[i] += d.g[j * d.m + i] * z[j];
                        grad[j] += d.g[j * d.m + i] * y[n + i];
                    }
                }
                for i in 0..d.m {
                    rows.push((r[i], d.glo[i], d.ghi[i], y[n + i]));
                }
            }
        }
        let scale = 1.0 + q.iter().fold(0.0f64, |a, b| a.max(b.abs()));
        let mut worst = grad.iter().fold(0.0f64, |a, b| a.max(b.abs())) / scale;
        for (v, lo, hi, mult) in rows {
            let gap_hi = if hi.is_finite() { hi - v } else { f64::INFINITY };
            let gap_lo = if lo.is_finite() { v - lo } else { f64::INFINITY };
            worst = worst.max((-gap_hi).max(-gap_lo).max(0.0) / (1.0 + v.abs()));
            // complementarity: a multiplier acts only on an active side
            if mult > 0.0 {
                worst = worst.max(if gap_hi.is_finite() { mult * gap_hi / scale } else { mult / scale });
            } else if mult < 0.0 {
                worst = worst.max(if gap_lo.is_finite() { -mult * gap_lo / scale } else { -mult / scale });
            }
        }
        worst
    }
}
