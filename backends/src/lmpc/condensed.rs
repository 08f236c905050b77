//! The small dense (condensed) formulation, eqs. 5.15–5.18, parameterized by knots (eq. 5.24):
//! the states are eliminated, `x_k = S_k z + v_k`, and only the knot values `z` (`p·nu`,
//! knot-major) remain.
//!
//! `S` is built row block by row block as the text under eq. 5.24 says (`S_{k+1} = A S_k + B Φ_k`,
//! each block the previous one premultiplied by A plus B in the knots' proportions), restricted to
//! the knots already reached by step k (later columns are zero). `P = Σ_k S_kᵀ H_k S_k` is then
//! one matrix product per knot column block over the stages where that knot is active. `S`, `P`
//! and the input part of the cost depend only on A, B and the Hessians, so they are kept and
//! reused when only x_0, u_{−1}, the references or w change — then an update costs two
//! matrix-vector products (`v` and `Sᵀ c`).

use super::problem::MpcProblem;
use crate::control::MpcError;
use crate::qp::{DenseQp, RowLabel};
use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef, Par};

/// The condensed formulation with its cached matrices.
#[derive(Default)]
pub struct Condensed {
    /// Fingerprint of the data S and P were built from (A, B, Hessians, Φ).
    key: Vec<f64>,
    nx: usize,
    nu: usize,
    t: usize,
    p: usize,
    /// S̃ᵀ (`nz × T nx`, column-major, i.e. S̃ row-major): columns (k−1) nx.. k nx are S_kᵀ,
    /// k = 1..T, so each S_k is one contiguous block.
    s: Vec<f64>,
    /// (H_k S_k)ᵀ stored like `s`.
    hs: Vec<f64>,
    /// Number of active knots of each S_k (k = 1..T).
    active: Vec<usize>,
    /// P without the data that change every step (column-major `nz × nz`).
    p_mat: Vec<f64>,
    /// Scratch: v_k stacked (`(T+1) nx`) and c̃.
    v: Vec<f64>,
    c: Vec<f64>,
    /// Whether the last build reused S and P.
    pub reused: bool,
}

fn key_of(pr: &MpcProblem, phi: &[f64]) -> Vec<f64> {
    let c = &pr.cost;
    let mut k = Vec::with_capacity(
        pr.dynamics.a.len() + pr.dynamics.b.len() + phi.len() + 4 * c.huu.len() + 2 * c.hxx.len() + 3,
    );
    k.push(pr.dynamics.nx as f64);
    k.push(pr.dynamics.nu as f64);
    k.push(pr.horizon as f64);
    for v in [&pr.dynamics.a, &pr.dynamics.b, phi, &c.hxx, &c.ht, &c.huu, &c.hud, &c.hdd] {
        k.extend_from_slice(v);
    }
    k
}

/// Whether a row-major square matrix is diagonal.
fn is_diagonal(m: &[f64], n: usize) -> bool {
    (0..n).all(|i| (0..n).all(|j| i == j || m[i * n + j] == 0.0))
}

impl Condensed {
    /// An empty cache.
    pub fn new() -> Self {
        Self::default()
    }

    /// Builds the dense QP of `pr` (with `phi` = Φ, `T × p`). Reuses S and P when A, B, Φ and
    /// the Hessians equal the last call's.
    pub fn build(&mut self, pr: &MpcProblem, phi: &[f64], p: usize) -> Result<DenseQp, MpcError> {
        let (nx, nu, t) = (pr.dynamics.nx, pr.dynamics.nu, pr.horizon);
        let nz = p * nu;
        let key = key_of(pr, phi);
        self.reused = key == self.key;
        if !self.reused {
            self.nx = nx;
            self.nu = nu;
            self.t = t;
            self.p = p;
            self.build_s(pr, phi);
            self.build_p(pr, phi);
            self.key = key;
        }
        let mut qp = DenseQp {
            n: nz,
            p: self.p_mat.clone(),
            q: vec![0.0; nz],
            c: 0.0,
            lo: vec![f64::NEG_INFINITY; nz],
            hi: vec![f64::INFINITY; nz],
            bound_labels: (0..p)
                .flat_map(|j| (0..nu).map(move |i| RowLabel::InputBound { stage: j, index: i, knot: true }))
                .collect(),
            g: Vec::new(),
            m: 0,
            glo: Vec::new(),
            ghi: Vec::new(),
            g_labels: Vec::new(),
        };
        self.linear_terms(pr, phi, &mut qp);
        self.bounds(pr, phi, &mut qp);
        Ok(qp)
    }

    /// S̃ by the row recursion under eq. 5.24, as `S_{k+1}ᵀ = S_kᵀ Aᵀ + (B Φ_k)ᵀ`.
    fn build_s(&mut self, pr: &MpcProblem, phi: &[f64]) {
        let (nx, nu, t, p) = (self.nx, self.nu, self.t, self.p);
        let nz = p * nu;
        let ld = t * nx;
        // rows beyond the reached knots are never written, so they stay zero from the last
        // build of the same shape; only a new shape clears the buffers
        if self.s.len() != nz * ld || self.hs.len() != nz * ld {
            self.s.clear();
            self.s.resize(nz * ld, 0.0);
            self.hs.clear();
            self.hs.resize(nz * ld, 0.0);
        }
        // knots reached by step k: 1 + the last nonzero column of rows 0..k of Φ
        self.active.clear();
        let mut reach = 0;
        for k in 0..t {
            for j in (0..p).rev() {
                if phi[k * p + j] != 0.0 {
                    reach = reach.max(j + 1);
                    break;
                }
            }
            self.active.push(reach);
        }
        // Aᵀ: the row-major A read column-major
        let at = MatRef::from_column_major_slice(&pr.dynamics.a, nx, nx);
        for k in 0..t {
            if k > 0 {
                let prev_rows = self.active[k - 1] * nu;
                let (done, rest) = self.s.split_at_mut(k * nx * nz);
                let src =
                    MatRef::from_column_major_slice(&done[(k - 1) * nx * nz..], nz, nx).submatrix(0, 0, prev_rows, nx);
                let dst = MatMut::from_column_major_slice_mut(&mut rest[..nx * nz], nz, nx)
                    .submatrix_mut(0, 0, prev_rows, nx);
                matmul(dst, Accum::Replace, src, at, 1.0, Par::Seq);
            }
            let block = &mut self.s[k * nx * nz..(k + 1) * nx * nz];
            // rows newly reached at this step start from zero
            let from = if k > 0 { self.active[k - 1] * nu } else { 0 };
            for r in 0..nx {
                block[r * nz + from..r * nz + self.active[k] * nu].iter_mut().for_each(|v| *v = 0.0);
            }
            for j in 0..p {
                let c = phi[k * p + j];
                if c == 0.0 {
                    continue;
                }
                for r in 0..nx {
                    let col = &mut block[r * nz + j * nu..r * nz + (j + 1) * nu];
                    for (v, b) in col.iter_mut().zip(&pr.dynamics.b[r * nu..(r + 1) * nu]) {
                        *v += c * b;
                    }
                }
            }
        }
    }

    /// The Hessian: state part Σ S_kᵀ H_k S_k plus the input part (Kronecker sums over Φ).
    fn build_p(&mut self, pr: &MpcProblem, phi: &[f64]) {
        let (nx, nu, t, p) = (self.nx, self.nu, self.t, self.p);
        let nz = p * nu;
        let ld = t * nx;
        let cost = &pr.cost;
        // (H_k S_k)ᵀ = S_kᵀ H_k (rows beyond the reached knots stay zero, see build_s)
        let diag = is_diagonal(&cost.hxx, nx) && is_diagonal(&cost.ht, nx);
        for k in 0..t {
            let h = if k + 1 == t { &cost.ht } else { &cost.hxx };
            let rows = self.active[k] * nu;
            let off = k * nx * nz;
            if diag {
                for r in 0..nx {
                    let hr = h[r * nx + r];
                    let base = off + r * nz;
                    let src = &self.s[base..base + rows];
                    for (o, v) in self.hs[base..base + rows].iter_mut().zip(src) {
                        *o = hr * v;
                    }
                }
            } else {
                let hm = MatRef::from_row_major_slice(h, nx, nx);
                let src =
                    MatRef::from_column_major_slice(&self.s[off..off + nx * nz], nz, nx).submatrix(0, 0, rows, nx);
                let dst = MatMut::from_column_major_slice_mut(&mut self.hs[off..off + nx * nz], nz, nx)
                    .submatrix_mut(0, 0, rows, nx);
                matmul(dst, Accum::Replace, src, hm, 1.0, Par::Seq);
            }
        }
        self.p_mat.clear();
        self.p_mat.resize(nz * nz, 0.0);
        // column block b: the stages where knot b is active form a tail k ≥ first; there
        // P[0..(b+1)nu, b] = Σ_k S_kᵀ[0..(b+1)nu, :] (H S_k)[:, b] = S̃ᵀ[.., tail] (H S̃)ᵀ[b, tail]ᵀ
        for b in 0..p {
            let Some(first) = self.active.iter().position(|&c| c > b) else { continue };
            let cols = ld - first * nx;
            let upto = (b + 1) * nu;
            let lhs = MatRef::from_column_major_slice(&self.s, nz, ld).submatrix(0, first * nx, upto, cols);
            let rhs =
                MatRef::from_column_major_slice(&self.hs, nz, ld).submatrix(b * nu, first * nx, nu, cols).transpose();
            let dst = MatMut::from_column_major_slice_mut(&mut self.p_mat, nz, nz).submatrix_mut(0, b * nu, upto, nu);
            matmul(dst, Accum::Replace, lhs, rhs, 1.0, Par::Seq);
        }
        // mirror the upper block triangle
        for j in 0..nz {
            for i in (j + 1)..nz {
                self.p_mat[j * nz + i] = self.p_mat[i * nz + j];
            }
        }
        // input part: Σ_k Φ_kᵀ Huu Φ_k + Φ_{k−1}ᵀ Hdd Φ_{k−1} + Φ_kᵀ Hud Φ_{k−1} + (…)ᵀ
        let mut k1 = vec![0.0; p * p];
        let mut k2 = vec![0.0; p * p];
        let mut k3 = vec![0.0; p * p];
        for k in 0..t {
            let row = &phi[k * p..(k + 1) * p];
            for a in 0..p {
                if row[a] == 0.0 {
                    continue;
                }
                for b in 0..p {
                    k1[a * p + b] += row[a] * row[b];
                }
                if k + 1 < t {
                    for b in 0..p {
                        k2[a * p + b] += row[a] * row[b];
                    }
                }
            }
            if k >= 1 {
                let prev = &phi[(k - 1) * p..k * p];
                for a in 0..p {
                    if row[a] == 0.0 {
                        continue;
                    }
                    for b in 0..p {
                        k3[a * p + b] += row[a] * prev[b];
                    }
                }
            }
        }
        for a in 0..p {
            for b in 0..p {
                let (c1, c2, c3, c3t) = (k1[a * p + b], k2[a * p + b], k3[a * p + b], k3[b * p + a]);
                if c1 == 0.0 && c2 == 0.0 && c3 == 0.0 && c3t == 0.0 {
                    continue;
                }
                for i in 0..nu {
                    for j in 0..nu {
                        let v = c1 * cost.huu[i * nu + j]
                            + c2 * cost.hdd[i * nu + j]
                            + c3 * cost.hud[i * nu + j]
                            + c3t * cost.hud[j * nu + i];
                        self.p_mat[(b * nu + j) * nz + a * nu + i] += v;
                    }
                }
            }
        }
    }

    /// q and c: the parts that change with x_0, u_{−1}, w and the references.
    fn linear_terms(&mut self, pr: &MpcProblem, phi: &[f64], qp: &mut DenseQp) {
        let (nx, nu, t, p) = (self.nx, self.nu, self.t, self.p);
        let nz = p * nu;
        let ld = t * nx;
        let cost = &pr.cost;
        let d = &pr.dynamics;
        // v_0 = x0, v_{k+1} = A v_k + w, column by column of A (contiguous, vectorizes)
        let mut a_cols = vec![0.0; nx * nx];
        for i in 0..nx {
            for j in 0..nx {
                a_cols[j * nx + i] = d.a[i * nx + j];
            }
        }
        self.v.clear();
        self.v.resize((t + 1) * nx, 0.0);
        self.v[..nx].copy_from_slice(&pr.x0);
        for k in 0..t {
            let (done, rest) = self.v.split_at_mut((k + 1) * nx);
            let vk = &done[k * nx..];
            let next = &mut rest[..nx];
            next.copy_from_slice(&d.w);
            for (j, &vj) in vk.iter().enumerate() {
                for (o, a) in next.iter_mut().zip(&a_cols[j * nx..(j + 1) * nx]) {
                    *o += a * vj;
                }
            }
        }
        // c̃_k = H_k v_k + gx_k (k = 1..T), and the constant Σ ½ vᵀHv + gxᵀv (k = 0..T)
        self.c.clear();
        self.c.resize(ld, 0.0);
        let mut constant = cost.c;
        let diag = is_diagonal(&cost.hxx, nx) && is_diagonal(&cost.ht, nx);
        let mut hv = vec![0.0; nx];
        for k in 0..=t {
            let h = if k == t { &cost.ht } else { &cost.hxx };
            let vk = &self.v[k * nx..(k + 1) * nx];
            let gk = &cost.gx[k * nx..(k + 1) * nx];
            if diag {
                for (i, o) in hv.iter_mut().enumerate() {
                    *o = h[i * nx + i] * vk[i];
                }
            } else {
                for (i, o) in hv.iter_mut().enumerate() {
                    *o = h[i * nx..(i + 1) * nx].iter().zip(vk).map(|(a, b)| a * b).sum();
                }
            }
            constant += vk.iter().zip(&hv).zip(gk).map(|((v, h), g)| (0.5 * h + g) * v).sum::<f64>();
            if k >= 1 {
                for ((c, h), g) in self.c[(k - 1) * nx..k * nx].iter_mut().zip(&hv).zip(gk) {
                    *c = h + g;
                }
            }
        }
        // q = S̃ᵀ c̃
        let st = MatRef::from_column_major_slice(&self.s, nz, ld);
        let cv = MatRef::from_column_major_slice(&self.c, ld, 1);
        let qv = MatMut::from_column_major_slice_mut(&mut qp.q, nz, 1);
        matmul(qv, Accum::Replace, st, cv, 1.0, Par::Seq);
        // input linear terms and the u_{−1} constant
        constant += cost.knot_linear_terms(phi, p, &pr.u_prev, &mut qp.q);
        qp.c = constant;
    }

    /// Input bounds (on the knots when that is exact, else on every step) and state bounds.
    fn bounds(&self, pr: &MpcProblem, phi: &[f64], qp: &mut DenseQp) {
        let (nx, nu, t, p) = (self.nx, self.nu, self.t, self.p);
        let nz = p * nu;
        let mut rows: Vec<(Vec<f64>, f64, f64, RowLabel)> = Vec::new();
        if pr.knot_bounds_are_input_bounds() {
            for j in 0..p {
                for i in 0..nu {
                    qp.lo[j * nu + i] = pr.input_bounds[i].0;
                    qp.hi[j * nu + i] = pr.input_bounds[i].1;
                }
            }
        } else {
            for k in 0..t {
                for (i, &(lo, hi)) in pr.input_bounds.iter().enumerate() {
                    if lo.is_finite() || hi.is_finite() {
                        let mut r = vec![0.0; nz];
                        for j in 0..p {
                            r[j * nu + i] = phi[k * p + j];
                        }
                        rows.push((r, lo, hi, RowLabel::InputBound { stage: k, index: i, knot: false }));
                    }
                }
            }
        }
        for k in 1..=t {
            for (i, &(lo, hi)) in pr.state_bounds.iter().enumerate() {
                if !(lo.is_finite() || hi.is_finite()) {
                    continue;
                }
                let off = ((k - 1) * nx + i) * nz;
                let r: Vec<f64> = self.s[off..off + nz].to_vec();
                let v = self.v[k * nx + i];
                rows.push((r, lo - v, hi - v, RowLabel::StateBound { stage: k, index: i }));
            }
        }
        let m = rows.len();
        qp.m = m;
        qp.g = vec![0.0; m * nz];
        for (ri, (r, lo, hi, label)) in rows.into_iter().enumerate() {
            for col in 0..nz {
                qp.g[col * m + ri] = r[col];
            }
            qp.glo.push(lo);
            qp.ghi.push(hi);
            qp.g_labels.push(label);
        }
    }

    /// The predicted states v + S z of the last build (`(T+1) × nx`, x_0 first).
    pub fn predicted_states(&self, z: &[f64]) -> Vec<f64> {
        let (nx, t) = (self.nx, self.t);
        let ld = t * nx;
        let mut xs = self.v.clone();
        for r in 0..ld {
            xs[nx + r] +=
                self.s[r * self.p * self.nu..(r + 1) * self.p * self.nu].iter().zip(z).map(|(a, b)| a * b).sum::<f64>();
        }
        xs
    }
}
