//! The large sparse formulation (eqs. 5.10–5.14, parameterized: eq. 5.23) and partial
//! condensing, in one construction: the horizon is cut into blocks of `N_c` stages; the state at
//! the end of each block is a decision variable tied to its block's start by an equality, and the
//! states inside a block are eliminated as in the condensed formulation. `N_c = 1` is the sparse
//! formulation (every state a variable); `N_c = T` leaves only x_T. The decision vector is
//! `[U (p·nu, knot-major); x_{N_c}; x_{2N_c}; …; x_T]`.
//!
//! The sparsity pattern depends only on the structure (sizes, Φ's pattern, N_c, which bounds are
//! finite), so it is recorded on the first build: every later build emits the same entries in the
//! same order and only scatters values into the kept CSC arrays — the solver sees the same
//! pattern and can update values in place.

use super::problem::MpcProblem;
use crate::control::MpcError;
use crate::qp::{Csc, RowLabel, SparseQp};

/// Triplets emitted in a fixed order, turned into CSC once and replayed afterwards.
#[derive(Default)]
struct Sink {
    rows: Vec<usize>,
    cols: Vec<usize>,
    vals: Vec<f64>,
    /// Emission index → position in `csc.nzval` (after the first build).
    map: Vec<usize>,
    csc: Csc,
    replay: bool,
    cursor: usize,
    overflow: bool,
}

impl Sink {
    fn start(&mut self) {
        self.cursor = 0;
        self.overflow = false;
        if self.replay {
            self.csc.nzval.iter_mut().for_each(|v| *v = 0.0);
        } else {
            self.rows.clear();
            self.cols.clear();
            self.vals.clear();
        }
    }

    #[inline]
    fn add(&mut self, r: usize, c: usize, v: f64) {
        if self.replay {
            match self.map.get(self.cursor) {
                Some(&pos) => self.csc.nzval[pos] += v,
                None => self.overflow = true,
            }
        } else {
            self.rows.push(r);
            self.cols.push(c);
            self.vals.push(v);
        }
        self.cursor += 1;
    }

    /// Finishes a build; on the first, builds the pattern. Returns false if a replay emitted a
    /// different number of entries (the structure changed).
    fn finish(&mut self, m: usize, n: usize) -> bool {
        if self.replay {
            return !self.overflow && self.cursor == self.map.len() && self.csc.m == m;
        }
        // bucket the entries by column (counting sort), then sort each column's few rows
        let mut start = vec![0usize; n + 1];
        for &c in &self.cols {
            start[c + 1] += 1;
        }
        for c in 0..n {
            start[c + 1] += start[c];
        }
        let mut fill = start.clone();
        let mut order: Vec<(u64, u32)> = vec![(0, 0); self.rows.len()];
        for e in 0..self.rows.len() {
            let c = self.cols[e];
            order[fill[c]] = (((c as u64) << 32) | self.rows[e] as u64, e as u32);
            fill[c] += 1;
        }
        for c in 0..n {
            order[start[c]..start[c + 1]].sort_unstable();
        }
        let mut csc = Csc::building(m, n);
        self.map = vec![0; self.rows.len()];
        let mut col = 0;
        let mut last: Option<(usize, usize)> = None;
        for &(key, e) in &order {
            let e = e as usize;
            let (r, c) = ((key & 0xFFFF_FFFF) as usize, (key >> 32) as usize);
            while col < c {
                csc.colptr.push(csc.rowval.len());
                col += 1;
            }
            if last != Some((r, c)) {
                csc.rowval.push(r);
                csc.nzval.push(0.0);
                last = Some((r, c));
            }
            let pos = csc.rowval.len() - 1;
            csc.nzval[pos] += self.vals[e];
            self.map[e] = pos;
        }
        while col < n {
            csc.colptr.push(csc.rowval.len());
            col += 1;
        }
        self.csc = csc;
        self.replay = true;
        true
    }
}

/// Sparse / partially condensed formulation with its recorded patterns.
pub struct Blocks {
    /// Stages per block (1 = fully sparse).
    pub block: usize,
    shape: Vec<usize>,
    p_sink: Sink,
    e_sink: Sink,
    g_sink: Sink,
}

/// Row-major small matrix helpers.
fn mat_mul(a: &[f64], b: &[f64], n: usize, k: usize, m: usize, out: &mut [f64]) {
    // out (n × m) = a (n × k) · b (k × m)
    out.iter_mut().for_each(|o| *o = 0.0);
    for i in 0..n {
        for l in 0..k {
            let ail = a[i * k + l];
            if ail != 0.0 {
                let brow = &b[l * m..(l + 1) * m];
                let orow = &mut out[i * m..(i + 1) * m];
                for (o, bv) in orow.iter_mut().zip(brow) {
                    *o += ail * bv;
                }
            }
        }
    }
}

fn mat_vec(a: &[f64], x: &[f64], n: usize, out: &mut [f64]) {
    let k = x.len();
    for i in 0..n {
        out[i] = (0..k).map(|j| a[i * k + j] * x[j]).sum();
    }
}

impl Blocks {
    /// Blocks of `block` stages (clamped to at least 1).
    pub fn new(block: usize) -> Self {
        Blocks {
            block: block.max(1),
            shape: Vec::new(),
            p_sink: Sink::default(),
            e_sink: Sink::default(),
            g_sink: Sink::default(),
        }
    }

    /// Number of decision variables for a problem of this shape.
    pub fn variables(nx: usize, nu: usize, p: usize, horizon: usize, block: usize) -> usize {
        p * nu + horizon.div_ceil(block.max(1)) * nx
    }

    /// Builds the sparse QP of `pr` (Φ = `phi`, `T × p`).
    pub fn build(&mut self, pr: &MpcProblem, phi: &[f64], p: usize) -> Result<SparseQp, MpcError> {
        let (nx, nu, t) = (pr.dynamics.nx, pr.dynamics.nu, pr.horizon);
        let nz = p * nu;
        let nc = self.block.min(t);
        let nb = t.div_ceil(nc);
        let n = nz + nb * nx;
        // structure fingerprint: sizes, Φ's pattern, which bounds are finite
        let mut shape = vec![nx, nu, t, p, nc];
        shape.extend(phi.iter().map(|v| (*v != 0.0) as usize));
        shape.extend(pr.state_bounds.iter().map(|b| (b.0.is_finite() as usize) * 2 + b.1.is_finite() as usize));
        shape.extend(pr.input_bounds.iter().map(|b| (b.0.is_finite() as usize) * 2 + b.1.is_finite() as usize));
        if shape != self.shape {
            self.p_sink = Sink::default();
            self.e_sink = Sink::default();
            self.g_sink = Sink::default();
            self.shape = shape;
        }
        let d = &pr.dynamics;
        let cost = &pr.cost;
        let sv = |j: usize| nz + (j - 1) * nx; // column of s_j (j = 1..nb)
        let mut q = vec![0.0; n];
        let mut c = cost.c;
        let mut lo = vec![f64::NEG_INFINITY; n];
        let mut hi = vec![f64::INFINITY; n];
        let mut bound_labels: Vec<RowLabel> = (0..p)
            .flat_map(|j| (0..nu).map(move |i| RowLabel::InputBound { stage: j, index: i, knot: true }))
            .collect();
        let mut e_rhs = Vec::with_capacity(nb * nx);
        let mut e_labels = Vec::with_capacity(nb * nx);
        let mut glo = Vec::new();
        let mut ghi = Vec::new();
        let mut g_labels = Vec::new();
        self.p_sink.start();
        self.e_sink.start();
        self.g_sink.start();

        // x_0's stage cost is a constant
        let mut hv = vec![0.0; nx];
        mat_vec(&cost.hxx, &pr.x0, nx, &mut hv);
        for i in 0..nx {
            c += 0.5 * pr.x0[i] * hv[i] + cost.gx[i] * pr.x0[i];
        }
        // input part of the cost: the linear terms, then the Hessian per step on the knots of Φ_k
        // and Φ_{k−1}
        c += cost.knot_linear_terms(phi, p, &pr.u_prev, &mut q);
        // the knots with a nonzero weight at step k or k − 1 (few: two per step for linear knots)
        let mut knots: Vec<usize> = Vec::with_capacity(8);
        for k in 0..t {
            let row = &phi[k * p..(k + 1) * p];
            let prev = if k > 0 { Some(&phi[(k - 1) * p..k * p]) } else { None };
            knots.clear();
            for (a, &v) in row.iter().enumerate() {
                if v != 0.0 || prev.is_some_and(|pv| pv[a] != 0.0) {
                    knots.push(a);
                }
            }
            for (ia, &a) in knots.iter().enumerate() {
                for &b in &knots[ia..] {
                    let c1 = row[a] * row[b];
                    let (c2, c3, c3t) = match prev {
                        Some(pv) => (pv[a] * pv[b], row[a] * pv[b], row[b] * pv[a]),
                        None => (0.0, 0.0, 0.0),
                    };
                    let nz = |v: f64| v != 0.0;
                    let any = nz(row[a]) && nz(row[b])
                        || prev.is_some_and(|pv| {
                            (nz(pv[a]) && nz(pv[b])) || (nz(row[a]) && nz(pv[b])) || (nz(row[b]) && nz(pv[a]))
                        });
                    if !any {
                        continue;
                    }
                    for i in 0..nu {
                        for jj in 0..nu {
                            if a == b && i > jj {
                                continue;
                            }
                            // entry (a nu + i, b nu + jj) of P, upper triangle
                            let v = c1 * cost.huu[i * nu + jj]
                                + c2 * cost.hdd[i * nu + jj]
                                + c3 * cost.hud[i * nu + jj]
                                + c3t * cost.hud[jj * nu + i];
                            self.p_sink.add(a * nu + i, b * nu + jj, v);
                        }
                    }
                }
            }
        }

        // E_i = A^i and g_i = Σ A^{i−1−l} w for i = 0..nc (the same for every block)
        let mut e_pow = vec![vec![0.0; nx * nx]; nc + 1];
        let mut g_acc = vec![vec![0.0; nx]; nc + 1];
        for i in 0..nx {
            e_pow[0][i * nx + i] = 1.0;
        }
        for i in 1..=nc {
            let (done, rest) = e_pow.split_at_mut(i);
            mat_mul(&d.a, &done[i - 1], nx, nx, nx, &mut rest[0]);
            let mut gi = vec![0.0; nx];
            mat_vec(&d.a, &g_acc[i - 1], nx, &mut gi);
            for r in 0..nx {
                gi[r] += d.w[r];
            }
            g_acc[i] = gi;
        }

        let mut f = vec![0.0; nx * nz]; // F_i (row-major nx × nz), restricted to the block's knots
        let mut f_next = vec![0.0; nx * nz];
        let mut hf = vec![0.0; nx * nz];
        let mut he = vec![0.0; nx * nx];
        let mut off = vec![0.0; nx];
        for j in 0..nb {
            let k0 = j * nc;
            let len = nc.min(t - k0);
            // knots touching this block's stages
            let (mut ka, mut kb) = (p, 0);
            for k in k0..k0 + len {
                for a in 0..p {
                    if phi[k * p + a] != 0.0 {
                        ka = ka.min(a);
                        kb = kb.max(a + 1);
                    }
                }
            }
            if ka >= kb {
                ka = 0;
                kb = 0;
            }
            let (c0, c1) = (ka * nu, kb * nu);
            // only the block's knot columns are read below
            for r in 0..nx {
                f[r * nz + c0..r * nz + c1].iter_mut().for_each(|v| *v = 0.0);
            }
            for i in 0..=len {
                if i > 0 {
                    // F_i = A F_{i−1} + B Φ_{k0+i−1}
                    let k = k0 + i - 1;
                    for r in 0..nx {
                        let out = &mut f_next[r * nz + c0..r * nz + c1];
                        out.iter_mut().for_each(|v| *v = 0.0);
                        if i == 1 {
                            continue; // F_0 = 0
                        }
                        for l in 0..nx {
                            let arl = d.a[r * nx + l];
                            if arl != 0.0 {
                                for (o, fv) in out.iter_mut().zip(&f[l * nz + c0..l * nz + c1]) {
                                    *o += arl * fv;
                                }
                            }
                        }
                    }
                    for a in ka..kb {
                        let ca = phi[k * p + a];
                        if ca != 0.0 {
                            for r in 0..nx {
                                for ii in 0..nu {
                                    f_next[r * nz + a * nu + ii] += ca * d.b[r * nu + ii];
                                }
                            }
                        }
                    }
                    std::mem::swap(&mut f, &mut f_next);
                }
                let e = &e_pow[i];
                let g = &g_acc[i];
                let stage = k0 + i;
                if i == len {
                    break;
                }
                if i == 0 {
                    // s_j itself (j ≥ 1): its stage cost and bounds are on the variable
                    if j >= 1 {
                        let col = sv(j);
                        for r in 0..nx {
                            for cc in r..nx {
                                self.p_sink.add(col + r, col + cc, cost.hxx[r * nx + cc]);
                            }
                            q[col + r] += cost.gx[stage * nx + r];
                            lo[col + r] = pr.state_bounds[r].0;
                            hi[col + r] = pr.state_bounds[r].1;
                        }
                    }
                    continue;
                }
                // internal state x = E s_j + F U + g  (j = 0: s_0 = x0 is data, offset E x0 + g)
                let h = &cost.hxx;
                let gxk = &cost.gx[stage * nx..(stage + 1) * nx];
                if j == 0 {
                    mat_vec(e, &pr.x0, nx, &mut off);
                    for r in 0..nx {
                        off[r] += g[r];
                    }
                } else {
                    off.copy_from_slice(g);
                }
                // H F, H E, and the linear term H off + gx
                for r in 0..nx {
                    for col in c0..c1 {
                        hf[r * nz + col] = (0..nx).map(|l| h[r * nx + l] * f[l * nz + col]).sum();
                    }
                }
                let mut lin = vec![0.0; nx];
                mat_vec(h, &off, nx, &mut lin);
                for r in 0..nx {
                    c += 0.5 * off[r] * lin[r] + gxk[r] * off[r];
                    lin[r] += gxk[r];
                }
                // U–U: Fᵀ H F (upper)
                for a in c0..c1 {
                    for b in a..c1 {
                        let v: f64 = (0..nx).map(|r| f[r * nz + a] * hf[r * nz + b]).sum();
                        self.p_sink.add(a, b, v);
                    }
                    q[a] += (0..nx).map(|r| f[r * nz + a] * lin[r]).sum::<f64>();
                }
                if j >= 1 {
                    let col = sv(j);
                    mat_mul(h, e, nx, nx, nx, &mut he);
                    // U–s_j: Fᵀ H E ; s_j–s_j: Eᵀ H E
                    for a in c0..c1 {
                        for cc in 0..nx {
                            let v: f64 = (0..nx).map(|r| f[r * nz + a] * he[r * nx + cc]).sum();
                            self.p_sink.add(a, col + cc, v);
                        }
                    }
                    for r2 in 0..nx {
                        for cc in r2..nx {
                            let v: f64 = (0..nx).map(|r| e[r * nx + r2] * he[r * nx + cc]).sum();
                            self.p_sink.add(col + r2, col + cc, v);
                        }
                        q[col + r2] += (0..nx).map(|r| e[r * nx + r2] * lin[r]).sum::<f64>();
                    }
                }
                // bounds of the internal state: rows [E | F] in [lo − off, hi − off]
                for (ii, &(blo, bhi)) in pr.state_bounds.iter().enumerate() {
                    if !(blo.is_finite() || bhi.is_finite()) {
                        continue;
                    }
                    let row = glo.len();
                    for col in c0..c1 {
                        self.g_sink.add(row, col, f[ii * nz + col]);
                    }
                    if j >= 1 {
                        for cc in 0..nx {
                            self.g_sink.add(row, sv(j) + cc, e[ii * nx + cc]);
                        }
                    }
                    glo.push(blo - off[ii]);
                    ghi.push(bhi - off[ii]);
                    g_labels.push(RowLabel::StateBound { stage, index: ii });
                }
            }
            // equality: s_{j+1} − E_len s_j − F_len U = g_len (+ E_len x0 for j = 0)
            let e = &e_pow[len];
            let g = &g_acc[len];
            let next = sv(j + 1);
            let mut rhs = g.clone();
            if j == 0 {
                let mut ex = vec![0.0; nx];
                mat_vec(e, &pr.x0, nx, &mut ex);
                for r in 0..nx {
                    rhs[r] += ex[r];
                }
            }
            for r in 0..nx {
                let row = j * nx + r;
                for col in c0..c1 {
                    self.e_sink.add(row, col, -f[r * nz + col]);
                }
                if j >= 1 {
                    for cc in 0..nx {
                        self.e_sink.add(row, sv(j) + cc, -e[r * nx + cc]);
                    }
                }
                self.e_sink.add(row, next + r, 1.0);
                e_rhs.push(rhs[r]);
                e_labels.push(RowLabel::Dynamics { stage: k0 + len - 1, index: r });
            }
        }
        // x_T = s_nb: terminal cost and bounds
        let col = sv(nb);
        for r in 0..nx {
            for cc in r..nx {
                self.p_sink.add(col + r, col + cc, cost.ht[r * nx + cc]);
            }
            q[col + r] += cost.gx[t * nx + r];
            lo[col + r] = pr.state_bounds[r].0;
            hi[col + r] = pr.state_bounds[r].1;
        }
        for j in 1..=nb {
            let stage = (j * nc).min(t);
            for r in 0..nx {
                bound_labels.push(RowLabel::StateBound { stage, index: r });
            }
        }
        // input bounds: on the knots, or rows Φ_k U per step for cubic knots
        if pr.knot_bounds_are_input_bounds() {
            for a in 0..p {
                for i in 0..nu {
                    lo[a * nu + i] = pr.input_bounds[i].0;
                    hi[a * nu + i] = pr.input_bounds[i].1;
                }
            }
        } else {
            for k in 0..t {
                for (i, &(blo, bhi)) in pr.input_bounds.iter().enumerate() {
                    if !(blo.is_finite() || bhi.is_finite()) {
                        continue;
                    }
                    let row = glo.len();
                    for a in 0..p {
                        if phi[k * p + a] != 0.0 {
                            self.g_sink.add(row, a * nu + i, phi[k * p + a]);
                        }
                    }
                    glo.push(blo);
                    ghi.push(bhi);
                    g_labels.push(RowLabel::InputBound { stage: k, index: i, knot: false });
                }
            }
        }
        let ok = self.p_sink.finish(n, n) & self.e_sink.finish(nb * nx, n) & self.g_sink.finish(glo.len(), n);
        if !ok {
            // the structure changed in a way the fingerprint missed: rebuild from scratch once
            self.shape.clear();
            return self.build(pr, phi, p);
        }
        Ok(SparseQp {
            p: self.p_sink.csc.clone(),
            q,
            c,
            lo,
            hi,
            bound_labels,
            e: self.e_sink.csc.clone(),
            e_rhs,
            e_labels,
            g: self.g_sink.csc.clone(),
            glo,
            ghi,
            g_labels,
        })
    }
}
