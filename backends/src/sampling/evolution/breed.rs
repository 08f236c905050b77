//! One child of a generation ([`breed_child`]: uniform in the bounds, or crossover and mutation of
//! the parents), and the least-squares projection of an input sequence onto the knots
//! ([`project`] with [`pseudo_inverse`]).

#![allow(clippy::needless_range_loop)] // index loops over knots and inputs read like the equations

use super::settings::{Crossover, EvolutionSettings};
use crate::sampling::rng::Stream;

/// One child of a generation (cold: uniform in the bounds; warm: crossover of two parents, then
/// Gaussian mutation), from its own stream `rs`, into `child` (`p × nu`); `normals` is scratch
/// of `p × nu`.
#[allow(clippy::too_many_arguments)]
pub(super) fn breed_child(
    s: &EvolutionSettings,
    rs: &Stream,
    parents: &[f64],
    p: usize,
    nu: usize,
    bounds: &[(f64, f64)],
    sigma: &[f64],
    child: &mut [f64],
    normals: &mut [f64],
) {
    let per = p * nu;
    let np = parents.len() / per.max(1);
    if np == 0 {
        for j in 0..p {
            for l in 0..nu {
                let (lo, hi) = bounds[l];
                let slot = (j * nu + l) as u64;
                child[j * nu + l] = if lo.is_finite() && hi.is_finite() {
                    lo + (hi - lo) * rs.uniform(slot)
                } else {
                    (sigma[l] * rs.normal(slot)).clamp(lo, hi)
                };
            }
        }
        return;
    }
    // crossover
    let base = per as u64;
    match s.crossover {
        Crossover::Uniform => {
            let (a, b) = (rs.below(base, np), rs.below(base + 1, np));
            for l in 0..nu {
                let from = if rs.uniform(base + 2 + l as u64) < 0.5 { a } else { b };
                for j in 0..p {
                    child[j * nu + l] = parents[from * per + j * nu + l];
                }
            }
        }
        Crossover::PerDof => {
            let k = s.parents_per_child;
            let start = rs.below(base, np + 1 - k);
            for l in 0..nu {
                // parents are sorted by cost; the best of the window for every input
                // (total cost stands in for the per-DoF cost), with a coin flip to the
                // next one so children differ
                let pick = if k > 1 && rs.uniform(base + 2 + l as u64) < 0.5 {
                    start + rs.below(base + 2 + (nu + l) as u64, k)
                } else {
                    start
                };
                for j in 0..p {
                    child[j * nu + l] = parents[pick * per + j * nu + l];
                }
            }
        }
    }
    // mutation
    let mbase = base + 2 + 2 * nu as u64;
    let every = s.mutation_rate >= 1.0;
    if every {
        rs.normals(0, normals);
    }
    for j in 0..p {
        for l in 0..nu {
            let g = (j * nu + l) as u64;
            if every {
                child[j * nu + l] += sigma[l] * normals[g as usize];
            } else if rs.uniform(mbase + g) < s.mutation_rate {
                child[j * nu + l] += sigma[l] * rs.normal(g);
            }
            child[j * nu + l] = child[j * nu + l].clamp(bounds[l].0, bounds[l].1);
        }
    }
}

/// `out = Φ⁺ traj`: a `T × nu` input sequence projected onto `p` knots (`p × nu`) by least squares.
pub(super) fn project(pinv: &[f64], t: usize, p: usize, nu: usize, traj: &[f64], out: &mut [f64]) {
    for j in 0..p {
        for l in 0..nu {
            out[j * nu + l] = (0..t).map(|k| pinv[j * t + k] * traj[k * nu + l]).sum();
        }
    }
}

/// (ΦᵀΦ)⁻¹Φᵀ of a `t × p` Φ, or `None` when ΦᵀΦ is singular.
pub(super) fn pseudo_inverse(phi: &[f64], t: usize, p: usize) -> Option<Vec<f64>> {
    let mut m = vec![0.0; p * p];
    for a in 0..p {
        for b in 0..p {
            m[a * p + b] = (0..t).map(|k| phi[k * p + a] * phi[k * p + b]).sum();
        }
    }
    ocp_runtime::linalg::cholesky_in_place(&mut m, p).ok()?;
    let mut out = vec![0.0; p * t];
    let mut col = vec![0.0; p];
    for k in 0..t {
        col.copy_from_slice(&phi[k * p..(k + 1) * p]);
        ocp_runtime::linalg::cholesky_solve(&m, p, &mut col);
        for a in 0..p {
            out[a * t + k] = col[a];
        }
    }
    Some(out)
}
