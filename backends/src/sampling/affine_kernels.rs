//! The register-blocked kernels of the affine rollout path (see `super::affine`).
//!
//! A thread's population is cut into chunks of `W` individuals (the lanes). One chunk lives in a
//! small buffer of rows of `W` lanes — `[x_a (nx); x_b (nx); u_a (nu); u_b (nu); knots (p nu)]` —
//! and is rolled out through all `T` steps before the next chunk starts, so that its data stays
//! in L1: at step k (parity π = k mod 2) the inputs `u_k` are built into `u_π` (the previous ones
//! are in `u_{1−π}`), the stage cost is summed over `(x_π, u_π, u_{1−π})`, and `x_{1−π} =
//! A x_π + B u_π + w` is computed row block by row block with every block's accumulators in
//! registers (`[[f64; W]; R]` arrays, which LLVM keeps in vector registers once the const loops
//! are unrolled).
//!
//! The kernels are plain generic Rust; the instruction set comes from the function they are
//! inlined into: on x86_64 with AVX2 and FMA, pulp's `V3::vectorize` (re-exported by faer) runs
//! them inside a `#[target_feature(enable = "avx2,fma,…")]` function, where `f64::mul_add` is one
//! `vfmadd` and `[f64; 8]` is two ymm registers. Everywhere else (and as the reference in the unit
//! tests) the portable build uses `a * b + c` (there `mul_add` would be a libm call).
//!
//! There is no AVX-512 path: entering a `#[target_feature]` function takes `unsafe`, which the
//! workspace forbids (`unsafe_code = "forbid"`), and pulp's safe AVX-512 type needs its `x86-v4`
//! feature, which the dependency graph does not enable.

#![allow(clippy::needless_range_loop)] // the lane and row loops are const-bounded and fully unrolled

use super::batch::RolloutBatch;
use crate::control::CostEvaluator;

/// How the kernels are compiled.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Isa {
    /// No target features; `a * b + c`; chunks of 4.
    Portable,
    /// AVX2 + FMA (pulp's x86-64-v3); fused multiply-adds; chunks of 8 (two ymm per row).
    #[cfg(target_arch = "x86_64")]
    Avx2Fma,
}

impl Isa {
    /// The best instruction set of this CPU.
    pub(super) fn detect() -> Isa {
        #[cfg(target_arch = "x86_64")]
        if faer::traits::pulp::x86::V3::is_available() {
            return Isa::Avx2Fma;
        }
        Isa::Portable
    }

    /// Individuals per chunk.
    pub(super) fn width(self) -> usize {
        match self {
            Isa::Portable => PORTABLE_W,
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2Fma => AVX2_W,
        }
    }

    /// Most state rows per register block of the dynamics kernel: 2 R accumulator registers
    /// (ymm for AVX2, xmm pairs for SSE2), plus the loaded state row and a broadcast, of 16.
    pub(super) fn max_rows(self) -> usize {
        match self {
            Isa::Portable => 6,
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2Fma => 6,
        }
    }
}

const PORTABLE_W: usize = 4;
#[cfg(target_arch = "x86_64")]
const AVX2_W: usize = 8;

/// A quadratic form `c + Σ_r w_r (g_r + Σ_{c ≥ r} v_rc w_c)` (= `c + gᵀw + ½ wᵀHw` with
/// `v_rr = ½ H_rr`, `v_rc = ½ (H_rc + H_cr)`) with its indices already mapped to chunk-buffer rows.
#[derive(Default)]
pub(super) struct Quad {
    /// The constant.
    pub c: f64,
    /// Rows with at most a diagonal term: `(row, g, v_rr)`.
    pub diag: Vec<(usize, f64, f64)>,
    /// Other rows: `(row, g, range in ent)`.
    pub rows: Vec<(usize, f64, usize, usize)>,
    /// `(column row, v)` of the other rows.
    pub ent: Vec<(usize, f64)>,
}

/// A block of state rows of the dynamics kernel.
#[derive(Clone, Copy)]
pub(super) struct Block {
    /// First state row.
    pub r0: usize,
    /// Rows (1 ≤ rows ≤ 6).
    pub rows: usize,
    /// Offset in [`Plan::mt`] of the block's `(nx + nu) × rows` coefficients, column by column
    /// (`[A B]ᵀ` restricted to the block).
    pub off: usize,
}

/// Everything a rollout needs that does not depend on the individual, laid out for the kernels;
/// rebuilt per batch into reused vectors.
#[derive(Default)]
pub(super) struct Plan {
    pub nx: usize,
    pub nu: usize,
    pub t: usize,
    pub p: usize,
    /// The row blocks of the dynamics.
    pub blocks: Vec<Block>,
    /// The blocks' coefficients (see [`Block::off`]).
    pub mt: Vec<f64>,
    /// w.
    pub w: Vec<f64>,
    /// Non-zeros of Φ per step: step k's are `phi[phi_at[k]..phi_at[k + 1]]`, `(knot, Φ_kj)`.
    pub phi_at: Vec<usize>,
    pub phi: Vec<(usize, f64)>,
    /// Input bounds and the value that replaces a NaN input (before clamping).
    pub u_lo: Vec<f64>,
    pub u_hi: Vec<f64>,
    pub u_nan: Vec<f64>,
    /// State bounds (when any is finite) and ρ.
    pub bounded: bool,
    pub x_lo: Vec<f64>,
    pub x_hi: Vec<f64>,
    pub rho: f64,
    /// The stage cost for parities 0 and 1 and the terminal cost (with `quadratic`).
    pub quadratic: bool,
    pub stage: [Quad; 2],
    pub terminal: Quad,
}

impl Plan {
    /// First chunk-buffer row of `x_π`.
    pub(super) fn x_row(&self, parity: usize) -> usize {
        parity * self.nx
    }

    /// First chunk-buffer row of `u_π`.
    pub(super) fn u_row(&self, parity: usize) -> usize {
        2 * self.nx + parity * self.nu
    }

    /// First chunk-buffer row of the knots (knot j, input l in row `j nu + l`).
    pub(super) fn knot_row(&self) -> usize {
        2 * self.nx + 2 * self.nu
    }

    /// Rows of the chunk buffer.
    pub(super) fn buffer_rows(&self) -> usize {
        self.knot_row() + self.p * self.nu
    }
}

/// Multiply-add, fused or not.
trait Arith {
    fn fma(a: f64, b: f64, c: f64) -> f64;
}

/// `a * b + c` rounded once (`vfmadd` where FMA is enabled).
#[cfg(target_arch = "x86_64")]
struct Fused;

#[cfg(target_arch = "x86_64")]
impl Arith for Fused {
    #[inline(always)]
    fn fma(a: f64, b: f64, c: f64) -> f64 {
        a.mul_add(b, c)
    }
}

/// `a * b + c`, two roundings.
struct Plain;

impl Arith for Plain {
    #[inline(always)]
    fn fma(a: f64, b: f64, c: f64) -> f64 {
        a * b + c
    }
}

/// Rolls out individuals `first..first + costs.len()` of `b` with the kernels compiled for `isa`
/// (`costs.len()` need not be a multiple of the width). `scratch` is resized as needed; `eval`
/// is the interpreted cost, used when the plan has no quadratic form.
pub(super) fn rollout_block(
    isa: Isa,
    plan: &Plan,
    b: &RolloutBatch<'_>,
    first: usize,
    costs: &mut [f64],
    scratch: &mut Vec<f64>,
    eval: Option<&mut CostEvaluator>,
) {
    match isa {
        Isa::Portable => block::<Plain, PORTABLE_W>(plan, b, first, costs, scratch, eval),
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2Fma => match faer::traits::pulp::x86::V3::try_new() {
            Some(simd) => simd.vectorize(Avx2Job { plan, b, first, costs, scratch, eval }),
            None => block::<Plain, PORTABLE_W>(plan, b, first, costs, scratch, eval),
        },
    }
}

/// [`block`] for AVX2 + FMA, as an operation for pulp's `V3::vectorize` (which runs it in a
/// function with those target features enabled, after checking the CPU has them).
#[cfg(target_arch = "x86_64")]
struct Avx2Job<'a, 'b> {
    plan: &'a Plan,
    b: &'a RolloutBatch<'b>,
    first: usize,
    costs: &'a mut [f64],
    scratch: &'a mut Vec<f64>,
    eval: Option<&'a mut CostEvaluator>,
}

#[cfg(target_arch = "x86_64")]
impl faer::traits::pulp::NullaryFnOnce for Avx2Job<'_, '_> {
    type Output = ();

    #[inline(always)]
    fn call(self) {
        block::<Fused, AVX2_W>(self.plan, self.b, self.first, self.costs, self.scratch, self.eval)
    }
}

/// The rollouts of one thread, chunk by chunk.
#[inline(always)]
fn block<F: Arith, const W: usize>(
    plan: &Plan,
    b: &RolloutBatch<'_>,
    first: usize,
    costs: &mut [f64],
    scratch: &mut Vec<f64>,
    mut eval: Option<&mut CostEvaluator>,
) {
    let rows = plan.buffer_rows();
    scratch.resize(rows * W, 0.0);
    let (buf, _) = scratch.as_chunks_mut::<W>();
    let mut cols = Columns::default();
    if eval.is_some() {
        cols.resize(plan.nx, plan.nu);
    }
    for (c, out) in costs.chunks_mut(W).enumerate() {
        let acc = rollout_chunk::<F, W>(plan, b, first + c * W, out.len(), buf, eval.as_deref_mut(), &mut cols);
        for (o, &v) in out.iter_mut().zip(&acc) {
            *o = if v.is_finite() { v } else { f64::INFINITY };
        }
    }
}

/// One individual's state and inputs for the interpreted cost.
#[derive(Default)]
struct Columns {
    x: Vec<f64>,
    u: Vec<f64>,
    up: Vec<f64>,
}

impl Columns {
    fn resize(&mut self, nx: usize, nu: usize) {
        self.x.resize(nx, 0.0);
        self.u.resize(nu, 0.0);
        self.up.resize(nu, 0.0);
    }

    /// Lane `l` of rows `x0..x0 + nx`, `u0..`, `up0..` of `buf`.
    fn gather<const W: usize>(&mut self, buf: &[[f64; W]], l: usize, x0: usize, u0: usize, up0: usize) {
        for (r, v) in self.x.iter_mut().enumerate() {
            *v = buf[x0 + r][l];
        }
        for (r, v) in self.u.iter_mut().enumerate() {
            *v = buf[u0 + r][l];
        }
        for (r, v) in self.up.iter_mut().enumerate() {
            *v = buf[up0 + r][l];
        }
    }
}

/// Rolls out the `valid` individuals `first..first + valid` (`valid ≤ W`; the other lanes run
/// on zero knots and are dropped) and returns their costs, lane by lane.
#[inline(always)]
fn rollout_chunk<F: Arith, const W: usize>(
    plan: &Plan,
    b: &RolloutBatch<'_>,
    first: usize,
    valid: usize,
    buf: &mut [[f64; W]],
    mut eval: Option<&mut CostEvaluator>,
    cols: &mut Columns,
) -> [f64; W] {
    let (nx, nu, p) = (plan.nx, plan.nu, plan.p);
    let pu = p * nu;
    // the knots, transposed to rows of lanes
    let kr = plan.knot_row();
    for (l, ind) in b.population[first * pu..(first + valid) * pu].chunks_exact(pu).enumerate() {
        for (jl, &v) in ind.iter().enumerate() {
            buf[kr + jl][l] = v;
        }
    }
    for row in &mut buf[kr..kr + pu] {
        row[valid..].fill(0.0);
    }
    for r in 0..nx {
        buf[plan.x_row(0) + r] = [b.x0[r]; W];
    }
    for l in 0..nu {
        buf[plan.u_row(1) + l] = [b.u_prev[l]; W];
    }
    let mut acc = [0.0; W];
    for k in 0..plan.t {
        let (pi, po) = (k & 1, (k + 1) & 1);
        inputs::<W>(plan, k, buf);
        // stage cost at (x_k, u_k, u_{k−1})
        if plan.quadratic {
            quad::<F, W>(&plan.stage[pi], buf, &mut acc);
        } else if let Some(e) = eval.as_deref_mut() {
            let pb = b.problem;
            for l in 0..valid {
                cols.gather(buf, l, plan.x_row(pi), plan.u_row(pi), plan.u_row(po));
                acc[l] += e.stage(&cols.x, &cols.u, &cols.up, pb);
            }
        }
        // x_{k+1} = A x_k + B u_k + w, block of rows by block of rows
        let (xi, ui, xo) = (plan.x_row(pi), plan.u_row(pi), plan.x_row(po));
        for blk in &plan.blocks {
            dynamics_block::<F, W>(plan, blk, buf, xi, ui, xo);
        }
        if plan.bounded {
            violation::<W>(plan, &buf[xo..xo + nx], &mut acc);
        }
    }
    let xt = plan.x_row(plan.t & 1);
    if plan.quadratic {
        quad::<F, W>(&plan.terminal, buf, &mut acc);
    } else if let Some(e) = eval {
        let pb = b.problem;
        for l in 0..valid {
            cols.gather(buf, l, xt, 0, 0);
            acc[l] += e.terminal(&cols.x, pb);
        }
    }
    acc
}

/// `u_k = clamp(Σ_j Φ_kj U_j)` into the rows of `u_{k mod 2}` (a NaN becomes the input's
/// substitute before clamping, as `NonlinearProblem::clamp_input_one` does). Not fused, so that the
/// inputs equal `RolloutBatch::inputs_of` bit for bit.
#[inline(always)]
fn inputs<const W: usize>(plan: &Plan, k: usize, buf: &mut [[f64; W]]) {
    let nu = plan.nu;
    let (head, knots) = buf.split_at_mut(plan.knot_row());
    let u = &mut head[plan.u_row(k & 1)..][..nu];
    let phi = &plan.phi[plan.phi_at[k]..plan.phi_at[k + 1]];
    // 0 + Σ_j (Φ_kj U_j), in the order of `interpolate`
    u.fill([0.0; W]);
    for &(j, c) in phi {
        for (o, kn) in u.iter_mut().zip(&knots[j * nu..(j + 1) * nu]) {
            for i in 0..W {
                o[i] += c * kn[i];
            }
        }
    }
    for (((o, &lo), &hi), &sub) in u.iter_mut().zip(&plan.u_lo).zip(&plan.u_hi).zip(&plan.u_nan) {
        for v in o.iter_mut() {
            let x = if v.is_nan() { sub } else { *v };
            let x = if x < lo { lo } else { x };
            *v = if x > hi { hi } else { x };
        }
    }
}

/// One row block of `x_out = A x_in + B u + w`: all the block's accumulators in registers.
#[inline(always)]
fn dynamics_block<F: Arith, const W: usize>(
    plan: &Plan,
    blk: &Block,
    buf: &mut [[f64; W]],
    xi: usize,
    ui: usize,
    xo: usize,
) {
    macro_rules! rows {
        ($($r:literal)*) => {
            match blk.rows {
                $($r => {
                    let mt = &plan.mt[blk.off..blk.off + (plan.nx + plan.nu) * $r];
                    let w = &plan.w[blk.r0..blk.r0 + $r];
                    let out = affine_rows::<F, W, $r>(mt, w, &buf[xi..xi + plan.nx], &buf[ui..ui + plan.nu]);
                    buf[xo + blk.r0..xo + blk.r0 + $r].copy_from_slice(&out);
                })*
                _ => unreachable!("row blocks have 1 to 6 rows"),
            }
        };
    }
    rows!(1 2 3 4 5 6);
}

/// `out_r = w_r + Σ_k m_kr x_k + Σ_l m_(nx+l)r u_l` for the `R` rows of a block, with `m` the
/// block's coefficients column by column.
#[inline(always)]
fn affine_rows<F: Arith, const W: usize, const R: usize>(
    m: &[f64],
    w: &[f64],
    x: &[[f64; W]],
    u: &[[f64; W]],
) -> [[f64; W]; R] {
    let (m, _) = m.as_chunks::<R>();
    let (mx, mu) = m.split_at(x.len());
    let mut acc = [[0.0; W]; R];
    for r in 0..R {
        acc[r] = [w[r]; W];
    }
    columns::<F, W, R>(&mut acc, mx, x);
    columns::<F, W, R>(&mut acc, mu, u);
    acc
}

/// `acc_r += Σ_k m_kr z_k`.
#[inline(always)]
fn columns<F: Arith, const W: usize, const R: usize>(acc: &mut [[f64; W]; R], m: &[[f64; R]], z: &[[f64; W]]) {
    for (mk, zk) in m.iter().zip(z) {
        for r in 0..R {
            for l in 0..W {
                acc[r][l] = F::fma(mk[r], zk[l], acc[r][l]);
            }
        }
    }
}

/// `acc += c + Σ_r w_r (g_r + Σ_c v_rc w_c)` lane by lane (see [`Quad`]).
#[inline(always)]
fn quad<F: Arith, const W: usize>(q: &Quad, buf: &[[f64; W]], acc: &mut [f64; W]) {
    // two partial sums, so that consecutive rows do not wait on each other
    let (mut s0, mut s1) = ([0.0; W], [0.0; W]);
    let (pairs, rest) = q.diag.as_chunks::<2>();
    for [(r0, g0, d0), (r1, g1, d1)] in pairs {
        let (w0, w1) = (&buf[*r0], &buf[*r1]);
        for l in 0..W {
            s0[l] = F::fma(w0[l], F::fma(*d0, w0[l], *g0), s0[l]);
            s1[l] = F::fma(w1[l], F::fma(*d1, w1[l], *g1), s1[l]);
        }
    }
    for &(r, g, d) in rest {
        let wr = &buf[r];
        for l in 0..W {
            s0[l] = F::fma(wr[l], F::fma(d, wr[l], g), s0[l]);
        }
    }
    for &(r, g, a, e) in &q.rows {
        let mut t = [g; W];
        for &(c, v) in &q.ent[a..e] {
            let wc = &buf[c];
            for l in 0..W {
                t[l] = F::fma(v, wc[l], t[l]);
            }
        }
        let wr = &buf[r];
        for l in 0..W {
            s1[l] = F::fma(wr[l], t[l], s1[l]);
        }
    }
    for l in 0..W {
        acc[l] += q.c + (s0[l] + s1[l]);
    }
}

/// `acc += ρ Σ_r d_r²` with `d_r` the distance of `x_r` outside its bounds
/// (`NonlinearProblem::state_violation`, lane by lane).
#[inline(always)]
fn violation<const W: usize>(plan: &Plan, x: &[[f64; W]], acc: &mut [f64; W]) {
    let mut s = [0.0; W];
    for ((xr, &lo), &hi) in x.iter().zip(&plan.x_lo).zip(&plan.x_hi) {
        for l in 0..W {
            let v = xr[l];
            let d = if v < lo {
                lo - v
            } else if v > hi {
                v - hi
            } else {
                0.0
            };
            s[l] += d * d;
        }
    }
    for l in 0..W {
        acc[l] += plan.rho * s[l];
    }
}
