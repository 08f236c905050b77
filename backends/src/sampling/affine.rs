//! The affine (EMPC, Algorithm 1) path of the CPU rollout engine: the population of one thread
//! is the columns of `X`, every step is `X ← A X + B U + w 1ᵀ` as matrix products, and a quadratic
//! cost is summed as batched quadratic forms.

#![allow(clippy::needless_range_loop)] // index loops over states, inputs and steps read like the equations

use super::engine::RolloutBatch;
use crate::control::{CostEvaluator, MpcError};
use crate::lmpc::AffineDynamics;
use ocp_dsl::quadratic::QuadraticCostKernels;
use rayon::prelude::*;

/// Scratch of one column block of the affine (matrix-product) path.
#[derive(Default)]
struct AffineScratch {
    knots: Vec<f64>,
    x: Vec<f64>,
    xn: Vec<f64>,
    u: Vec<f64>,
    hw: Vec<f64>,
    wm: Vec<f64>,
}

/// The quadratic form `[c, g, H]` of the stage and terminal costs at this batch's parameters.
struct Forms {
    stage: Vec<f64>,
    terminal: Vec<f64>,
}

/// The affine path of [`CpuEngine`](super::CpuEngine): the population is split into one column
/// block per thread (`threads`); in each block the individuals are the columns of `X` and every
/// step is two matrix products.
pub(crate) fn affine_batch(
    b: &RolloutBatch<'_>,
    d: &AffineDynamics,
    quadratic: Option<&QuadraticCostKernels>,
    threads: usize,
    costs: &mut [f64],
) -> Result<(), MpcError> {
    let pb = b.problem;
    let (nx, nu) = (pb.nx(), pb.nu());
    let forms = match quadratic {
        Some(q) if q.nx == nx && q.nu == nu => {
            let pr: Vec<f64> = pb.params.iter().chain(&pb.references).copied().collect();
            let nw = nx + 2 * nu;
            let mut stage = vec![0.0; 1 + nw + nw * nw];
            let mut terminal = vec![0.0; 1 + nx + nx * nx];
            q.stage.eval(&pr, &mut stage, &mut q.stage.workspace()).map_err(|e| MpcError::Model(e.to_string()))?;
            q.terminal
                .eval(&pr, &mut terminal, &mut q.terminal.workspace())
                .map_err(|e| MpcError::Model(e.to_string()))?;
            Some(Forms { stage, terminal })
        }
        _ => None,
    };
    let n = costs.len();
    let block = n.div_ceil(threads.max(1)).max(1);
    let forms = forms.as_ref();
    costs.par_chunks_mut(block).enumerate().for_each_init(
        || (AffineScratch::default(), (forms.is_none()).then(|| CostEvaluator::new(pb.cost.clone()))),
        |(s, eval), (c, out)| affine_block(b, d, forms, eval.as_mut(), c * block, out, s),
    );
    Ok(())
}

/// Rolls out individuals `first..first + costs.len()` of an affine batch (see [`affine_batch`]).
fn affine_block(
    b: &RolloutBatch<'_>,
    d: &AffineDynamics,
    forms: Option<&Forms>,
    mut eval: Option<&mut CostEvaluator>,
    first: usize,
    costs: &mut [f64],
    s: &mut AffineScratch,
) {
    use faer::linalg::matmul::matmul;
    use faer::{Accum, MatMut, MatRef, Par};
    let pb = b.problem;
    let (nx, nu, t, n) = (pb.nx(), pb.nu(), pb.horizon, costs.len());
    let nw = nx + 2 * nu;
    s.x.resize(nx * n, 0.0);
    s.xn.resize(nx * n, 0.0);
    s.u.resize(nu * n * t, 0.0);
    // the knots as columns (knot j, input l in row j nu + l), then every step's inputs as a
    // combination of knot rows (at most two for linear knots), clamped row by row
    let p = b.knots;
    s.knots.resize(p * nu * n, 0.0);
    for i in 0..n {
        let src = &b.population[(first + i) * p * nu..(first + i + 1) * p * nu];
        for (jl, &v) in src.iter().enumerate() {
            s.knots[jl * n + i] = v;
        }
    }
    for k in 0..t {
        let uk = &mut s.u[k * nu * n..(k + 1) * nu * n];
        uk.fill(0.0);
        for j in 0..p {
            let c = b.phi[k * p + j];
            if c != 0.0 {
                for (o, &v) in uk.iter_mut().zip(&s.knots[j * nu * n..(j + 1) * nu * n]) {
                    *o += c * v;
                }
            }
        }
        for l in 0..nu {
            let (lo, hi) = pb.input_bounds[l];
            for v in uk[l * n..(l + 1) * n].iter_mut() {
                if v.is_nan() {
                    pb.clamp_input_one(l, v);
                }
                *v = v.clamp(lo, hi);
            }
        }
    }
    for r in 0..nx {
        s.x[r * n..(r + 1) * n].fill(b.x0[r]);
    }
    costs.fill(0.0);
    if forms.is_some() {
        s.wm.resize(nw * n, 0.0);
        s.hw.resize(nw * n, 0.0);
    }
    let bounded = pb.state_bounds.iter().any(|&(lo, hi)| lo.is_finite() || hi.is_finite());
    let (mut xc, mut uc, mut upc) = (vec![0.0; nx], vec![0.0; nu], vec![0.0; nu]);
    for k in 0..t {
        // stage cost at (x_k, u_k, u_{k−1})
        if let Some(f) = forms {
            s.wm[..nx * n].copy_from_slice(&s.x);
            s.wm[nx * n..(nx + nu) * n].copy_from_slice(&s.u[k * nu * n..(k + 1) * nu * n]);
            if k == 0 {
                for l in 0..nu {
                    s.wm[(nx + nu + l) * n..(nx + nu + l + 1) * n].fill(b.u_prev[l]);
                }
            } else {
                s.wm[(nx + nu) * n..].copy_from_slice(&s.u[(k - 1) * nu * n..k * nu * n]);
            }
            quadratic_costs(&f.stage, nw, n, &s.wm, &mut s.hw, costs);
        } else if let Some(e) = eval.as_deref_mut() {
            for i in 0..n {
                for r in 0..nx {
                    xc[r] = s.x[r * n + i];
                }
                for l in 0..nu {
                    uc[l] = s.u[k * nu * n + l * n + i];
                    upc[l] = if k == 0 { b.u_prev[l] } else { s.u[(k - 1) * nu * n + l * n + i] };
                }
                costs[i] += e.stage(&xc, &uc, &upc, pb);
            }
        }
        // X⁺ = A X + B U + w 1ᵀ
        for r in 0..nx {
            s.xn[r * n..(r + 1) * n].fill(d.w[r]);
        }
        {
            let a = MatRef::from_row_major_slice(&d.a, nx, nx);
            let bm = MatRef::from_row_major_slice(&d.b, nx, nu);
            let xm = MatRef::from_row_major_slice(&s.x, nx, n);
            let um = MatRef::from_row_major_slice(&s.u[k * nu * n..(k + 1) * nu * n], nu, n);
            let mut out = MatMut::from_row_major_slice_mut(&mut s.xn, nx, n);
            matmul(out.as_mut(), Accum::Add, a, xm, 1.0, Par::Seq);
            matmul(out.as_mut(), Accum::Add, bm, um, 1.0, Par::Seq);
        }
        std::mem::swap(&mut s.x, &mut s.xn);
        if bounded {
            for (i, c) in costs.iter_mut().enumerate() {
                for r in 0..nx {
                    xc[r] = s.x[r * n + i];
                }
                *c += pb.state_violation(&xc);
            }
        }
    }
    if let Some(f) = forms {
        quadratic_costs(&f.terminal, nx, n, &s.x, &mut s.hw[..nx * n], costs);
    } else if let Some(e) = eval {
        for (i, c) in costs.iter_mut().enumerate() {
            for r in 0..nx {
                xc[r] = s.x[r * n + i];
            }
            *c += e.terminal(&xc, pb);
        }
    }
    for c in costs.iter_mut() {
        if !c.is_finite() {
            *c = f64::INFINITY;
        }
    }
}

/// `costs[i] += c + gᵀ w_i + ½ w_iᵀ H w_i` for the columns `w_i` of the row-major `nw × n`
/// matrix `w`, with `form = [c, g, H]` (H row-major `nw × nw`). A sparse H (tracking costs are
/// mostly diagonal) is summed over its non-zeros, row sweeps over the population; a dense one is
/// one product `H W` followed by row sweeps.
fn quadratic_costs(form: &[f64], nw: usize, n: usize, w: &[f64], hw: &mut [f64], costs: &mut [f64]) {
    use faer::linalg::matmul::matmul;
    use faer::{Accum, MatMut, MatRef, Par};
    let (c, g, h) = (form[0], &form[1..1 + nw], &form[1 + nw..]);
    for cost in costs.iter_mut() {
        *cost += c;
    }
    for r in 0..nw {
        if g[r] != 0.0 {
            for (cost, &wi) in costs.iter_mut().zip(&w[r * n..(r + 1) * n]) {
                *cost += g[r] * wi;
            }
        }
    }
    let nnz = h.iter().filter(|v| **v != 0.0).count();
    if 4 * nnz <= nw * nw {
        for r in 0..nw {
            let wr = &w[r * n..(r + 1) * n];
            // ½ (H_rr w_r² + 2 Σ_{c>r} H_rc w_r w_c), H symmetric
            if h[r * nw + r] != 0.0 {
                let d = 0.5 * h[r * nw + r];
                for (cost, &wi) in costs.iter_mut().zip(wr) {
                    *cost += d * wi * wi;
                }
            }
            for cc in r + 1..nw {
                let v = 0.5 * (h[r * nw + cc] + h[cc * nw + r]);
                if v != 0.0 {
                    for ((cost, &wi), &wj) in costs.iter_mut().zip(wr).zip(&w[cc * n..(cc + 1) * n]) {
                        *cost += v * wi * wj;
                    }
                }
            }
        }
        return;
    }
    {
        let hm = MatRef::from_row_major_slice(h, nw, nw);
        let wm = MatRef::from_row_major_slice(w, nw, n);
        let out = MatMut::from_row_major_slice_mut(hw, nw, n);
        matmul(out, Accum::Replace, hm, wm, 1.0, Par::Seq);
    }
    for r in 0..nw {
        let (wr, hr) = (&w[r * n..(r + 1) * n], &hw[r * n..(r + 1) * n]);
        for ((cost, &wi), &hi) in costs.iter_mut().zip(wr).zip(hr) {
            *cost += 0.5 * wi * hi;
        }
    }
}
