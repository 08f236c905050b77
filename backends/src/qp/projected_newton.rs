//! [`ProjectedNewton`]: the [`BoxQp`] solver of the control-limited DDP backward pass (see
//! [`BoxQp`] for when it is the right one), for the small QP
//!
//! ```text
//! min ½ δuᵀ H δu + gᵀ δu   subject to   lo ≤ δu ≤ hi
//! ```
//!
//! solved by a projected-Newton method: at each iteration the inputs at a bound whose gradient
//! pushes outwards are held (the clamped set), a Newton step is taken on the free ones with the
//! Cholesky factor of `H_ff`, and a projected Armijo line search keeps the iterate in the box.
//! It stops when the free gradient vanishes, when all inputs are clamped or when a step no longer
//! improves. `H` need only be positive definite on the free subspace.

use super::boxqp::{BoxQp, BoxQpError, BoxQpInfo};
use ocp_runtime::linalg::{cholesky_in_place, cholesky_solve};

/// Most projected-Newton iterations.
const MAX_ITERATIONS: usize = 100;
/// Most halvings of one projected line search.
const MAX_HALVINGS: usize = 40;
/// Armijo fraction of the projected line search.
const ARMIJO: f64 = 0.1;

/// The projected-Newton [`BoxQp`] solver: its scratch memory and the free set of the last solution.
#[derive(Clone, Debug, Default)]
pub struct ProjectedNewton {
    /// Whether each variable is free (not held at a bound) at the solution.
    pub free: Vec<bool>,
    /// Lower Cholesky factor of `H_ff` (reciprocal diagonal, as [`cholesky_in_place`]), `nf × nf`
    /// row-major with `nf` the number of free variables.
    pub factor: Vec<f64>,
    /// Indices of the free variables, in order (`factor` is over these).
    pub free_index: Vec<usize>,
    /// Projected-Newton iterations of the last solve.
    pub iterations: usize,
    grad: Vec<f64>,
    dir: Vec<f64>,
    trial: Vec<f64>,
    rhs: Vec<f64>,
}

fn value(h: &[f64], g: &[f64], x: &[f64]) -> f64 {
    let n = x.len();
    let mut v = 0.0;
    for i in 0..n {
        let mut hx = 0.0;
        for j in 0..n {
            hx += h[i * n + j] * x[j];
        }
        v += x[i] * (0.5 * hx + g[i]);
    }
    v
}

impl ProjectedNewton {
    /// Empty scratch.
    pub fn new() -> ProjectedNewton {
        ProjectedNewton::default()
    }

    /// Marks the free set from the gradient at `x` and factors `H_ff`.
    fn factor_free(&mut self, h: &[f64], x: &[f64], lo: &[f64], hi: &[f64]) -> Result<(), BoxQpError> {
        let n = x.len();
        self.free_index.clear();
        for i in 0..n {
            let g = self.grad[i];
            let clamped = lo[i] >= hi[i] || (x[i] <= lo[i] && g > 0.0) || (x[i] >= hi[i] && g < 0.0);
            self.free[i] = !clamped;
            if !clamped {
                self.free_index.push(i);
            }
        }
        let nf = self.free_index.len();
        self.factor.clear();
        self.factor.resize(nf * nf, 0.0);
        for (a, &i) in self.free_index.iter().enumerate() {
            for (b, &j) in self.free_index.iter().enumerate() {
                self.factor[a * nf + b] = h[i * n + j];
            }
        }
        cholesky_in_place(&mut self.factor, nf).map_err(|_| BoxQpError::NotPositiveDefinite)
    }

    fn gradient(&mut self, h: &[f64], g: &[f64], x: &[f64]) {
        let n = x.len();
        for i in 0..n {
            let mut s = g[i];
            for j in 0..n {
                s += h[i * n + j] * x[j];
            }
            self.grad[i] = s;
        }
    }
}

impl BoxQp for ProjectedNewton {
    /// [`BoxQp::solve_box`]; afterwards [`ProjectedNewton::free`], [`ProjectedNewton::free_index`]
    /// and [`ProjectedNewton::factor`] describe the free set at the solution (for the feedback
    /// gains). `lo ≥ hi` holds a variable at `hi`; nothing is checked for NaN.
    fn solve_box(
        &mut self,
        h: &[f64],
        g: &[f64],
        lo: &[f64],
        hi: &[f64],
        x: &mut [f64],
    ) -> Result<BoxQpInfo, BoxQpError> {
        let n = x.len();
        self.grad.resize(n, 0.0);
        self.dir.resize(n, 0.0);
        self.trial.resize(n, 0.0);
        self.rhs.resize(n, 0.0);
        self.free.resize(n, true);
        for i in 0..n {
            if !x[i].is_finite() {
                x[i] = 0.0;
            }
            x[i] = x[i].max(lo[i]).min(hi[i]);
        }
        self.iterations = 0;
        let mut f = value(h, g, x);
        // Whether the loop stopped at one of its tests rather than after MAX_ITERATIONS.
        let mut converged = false;
        for _ in 0..MAX_ITERATIONS {
            self.gradient(h, g, x);
            self.factor_free(h, x, lo, hi)?;
            let nf = self.free_index.len();
            if nf == 0 {
                converged = true;
                break;
            }
            let gnorm: f64 = self.free_index.iter().map(|&i| self.grad[i] * self.grad[i]).sum::<f64>().sqrt();
            let scale = g.iter().map(|v| v.abs()).fold(0.0, f64::max).max(1e-300);
            if gnorm <= 1e-13 * scale {
                converged = true;
                break;
            }
            self.iterations += 1;
            // Newton step on the free variables (the gradient already holds H_fc x_c).
            for (a, &i) in self.free_index.iter().enumerate() {
                self.rhs[a] = self.grad[i];
            }
            cholesky_solve(&self.factor, nf, &mut self.rhs[..nf]);
            self.dir.fill(0.0);
            for (a, &i) in self.free_index.iter().enumerate() {
                self.dir[i] = -self.rhs[a];
            }
            // Projected Armijo line search.
            let mut step = 1.0;
            let mut accepted = false;
            for _ in 0..MAX_HALVINGS {
                let mut slope = 0.0;
                for i in 0..n {
                    self.trial[i] = (x[i] + step * self.dir[i]).max(lo[i]).min(hi[i]);
                    slope += self.grad[i] * (self.trial[i] - x[i]);
                }
                let ft = value(h, g, &self.trial);
                if ft <= f + ARMIJO * slope {
                    accepted = ft < f;
                    break;
                }
                step *= 0.5;
            }
            if !accepted {
                converged = true;
                break;
            }
            let change = f - value(h, g, &self.trial);
            x.copy_from_slice(&self.trial);
            f -= change;
            if change <= 1e-14 * f.abs().max(1e-300) && step == 1.0 {
                // A full Newton step that no longer improves: converged.
                converged = true;
                break;
            }
        }
        // The free set and factor at the solution.
        self.gradient(h, g, x);
        self.factor_free(h, x, lo, hi)?;
        Ok(BoxQpInfo { iterations: self.iterations, converged })
    }

    fn free_indices(&self) -> &[usize] {
        &self.free_index
    }

    fn solve_free(&self, rhs: &mut [f64]) {
        cholesky_solve(&self.factor, self.free_index.len(), rhs);
    }
}
