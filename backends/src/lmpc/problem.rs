//! One linear MPC problem (eq. 5.3 generalized): affine discrete dynamics, a quadratic cost with
//! references, an input-rate term and a terminal term, state and input bounds, and the input
//! parameterization.

use crate::control::MpcError;
use crate::parameterize::{interpolation_matrix, InputParameterization};

/// `x_{k+1} = A x_k + B u_k + w` (row-major `A` `nx × nx`, `B` `nx × nu`).
#[derive(Clone, Debug, PartialEq)]
pub struct AffineDynamics {
    /// States.
    pub nx: usize,
    /// Inputs.
    pub nu: usize,
    /// A_d.
    pub a: Vec<f64>,
    /// B_d.
    pub b: Vec<f64>,
    /// w_d.
    pub w: Vec<f64>,
}

impl AffineDynamics {
    /// `x⁺ = A x + B u + w`.
    pub fn step(&self, x: &[f64], u: &[f64], out: &mut [f64]) {
        for i in 0..self.nx {
            let mut s = self.w[i];
            for j in 0..self.nx {
                s += self.a[i * self.nx + j] * x[j];
            }
            for j in 0..self.nu {
                s += self.b[i * self.nu + j] * u[j];
            }
            out[i] = s;
        }
    }
}

/// The cost `J = Σ_{k=0}^{T−1} ℓ_k(x_k, u_k, u_{k−1}) + ℓ_T(x_T)` with
///
/// ```text
/// ℓ_k = ½ xᵀ Hxx x + gx_kᵀ x + ½ uᵀ Huu u + uᵀ Hud u⁻ + ½ u⁻ᵀ Hdd u⁻ + gu_kᵀ u + gd_kᵀ u⁻
/// ℓ_T = ½ xᵀ Ht x + gx_Tᵀ x
/// ```
///
/// (u⁻ is the previous step's input; `u_{−1}` is the input applied before the solve), plus the
/// constant `c`. Hessians are `n × n` row-major, symmetric. References enter only the linear
/// terms and `c`, so a new goal changes no matrix.
#[derive(Clone, Debug, PartialEq)]
pub struct QuadraticCost {
    /// ∂²ℓ/∂x².
    pub hxx: Vec<f64>,
    /// ∂²ℓ/∂u².
    pub huu: Vec<f64>,
    /// ∂²ℓ/∂u∂u⁻ (row u, column u⁻).
    pub hud: Vec<f64>,
    /// ∂²ℓ/∂u⁻².
    pub hdd: Vec<f64>,
    /// ∂²ℓ_T/∂x².
    pub ht: Vec<f64>,
    /// Linear state terms, `(T + 1) × nx` (row T is the terminal one).
    pub gx: Vec<f64>,
    /// Linear input terms, `T × nu`.
    pub gu: Vec<f64>,
    /// Linear previous-input terms, `T × nu`.
    pub gd: Vec<f64>,
    /// Constant.
    pub c: f64,
}

/// The weights of a tracking cost (eq. 5.3 with eq. 4.19's rate term and a terminal weight):
/// `Σ_{k<T} |x_k − r_k|²_Q + |u_k − u_ref|²_R + |u_k − u_{k−1}|²_{RΔ}  +  |x_T − r_T|²_{Qt}`.
#[derive(Clone, Debug, PartialEq)]
pub struct TrackingWeights {
    /// Q (`nx × nx`, row-major).
    pub q: Vec<f64>,
    /// R (`nu × nu`).
    pub r: Vec<f64>,
    /// RΔ (`nu × nu`), zeros for none.
    pub r_delta: Vec<f64>,
    /// Qt (`nx × nx`): eq. 5.3, which sums the state term to k = T, has Qt = Q.
    pub qt: Vec<f64>,
}

/// A diagonal matrix, row-major.
pub fn diagonal(d: &[f64]) -> Vec<f64> {
    let n = d.len();
    let mut m = vec![0.0; n * n];
    for i in 0..n {
        m[i * n + i] = d[i];
    }
    m
}

/// `aᵀ M b` for row-major `M` (`a.len() × b.len()`).
fn quad(m: &[f64], a: &[f64], b: &[f64]) -> f64 {
    let cols = b.len();
    a.iter().enumerate().map(|(i, ai)| ai * b.iter().enumerate().map(|(j, bj)| m[i * cols + j] * bj).sum::<f64>()).sum()
}

fn mat_vec(m: &[f64], v: &[f64], rows: usize) -> Vec<f64> {
    let cols = v.len();
    (0..rows).map(|i| (0..cols).map(|j| m[i * cols + j] * v[j]).sum()).collect()
}

impl QuadraticCost {
    /// The tracking cost of `w` towards state references `x_ref` (`(T + 1) × nx`, or one `nx`
    /// vector for all steps) and input reference `u_ref` (`nu`).
    pub fn tracking(w: &TrackingWeights, nx: usize, nu: usize, horizon: usize, x_ref: &[f64], u_ref: &[f64]) -> Self {
        let t = horizon;
        let r_at = |k: usize| -> &[f64] {
            if x_ref.len() == nx {
                x_ref
            } else {
                &x_ref[k * nx..(k + 1) * nx]
            }
        };
        let scale = |m: &[f64], s: f64| m.iter().map(|v| v * s).collect::<Vec<f64>>();
        let mut gx = vec![0.0; (t + 1) * nx];
        let mut c = 0.0;
        for k in 0..=t {
            let q = if k == t { &w.qt } else { &w.q };
            let r = r_at(k);
            let qr = mat_vec(q, r, nx);
            for i in 0..nx {
                gx[k * nx + i] = -2.0 * qr[i];
            }
            c += quad(q, r, r);
        }
        let ru = mat_vec(&w.r, u_ref, nu);
        let mut gu = vec![0.0; t * nu];
        for k in 0..t {
            for i in 0..nu {
                gu[k * nu + i] = -2.0 * ru[i];
            }
        }
        c += t as f64 * quad(&w.r, u_ref, u_ref);
        let huu: Vec<f64> = w.r.iter().zip(&w.r_delta).map(|(a, b)| 2.0 * (a + b)).collect();
        QuadraticCost {
            hxx: scale(&w.q, 2.0),
            huu,
            hud: scale(&w.r_delta, -2.0),
            hdd: scale(&w.r_delta, 2.0),
            ht: scale(&w.qt, 2.0),
            gx,
            gu,
            gd: vec![0.0; t * nu],
            c,
        }
    }

    /// The input part of the linear term over knot values `z` (`p·nu`, knot-major), added to
    /// `q`: `Σ_k Φ_kᵀ gu_k + Σ_{k≥1} Φ_{k−1}ᵀ gd_k + Φ_0ᵀ Hud u_{−1}` (u_{−1} is data), and the
    /// constant the fixed u_{−1} contributes at step 0, `½ u_{−1}ᵀ Hdd u_{−1} + gd_0ᵀ u_{−1}`.
    /// Shared by every formulation (the knots are their first variables).
    pub fn knot_linear_terms(&self, phi: &[f64], p: usize, u_prev: &[f64], q: &mut [f64]) -> f64 {
        let nu = u_prev.len();
        let t = phi.len() / p.max(1);
        let hud_up: Vec<f64> = (0..nu).map(|i| (0..nu).map(|j| self.hud[i * nu + j] * u_prev[j]).sum()).collect();
        for k in 0..t {
            for (a, &ca) in phi[k * p..(k + 1) * p].iter().enumerate() {
                if ca == 0.0 {
                    continue;
                }
                for i in 0..nu {
                    let mut g = self.gu[k * nu + i];
                    if k == 0 {
                        g += hud_up[i];
                    }
                    if k + 1 < t {
                        g += self.gd[(k + 1) * nu + i];
                    }
                    q[a * nu + i] += ca * g;
                }
            }
        }
        (0..nu)
            .map(|i| {
                let hd: f64 = (0..nu).map(|j| self.hdd[i * nu + j] * u_prev[j]).sum();
                0.5 * u_prev[i] * hd + self.gd[i] * u_prev[i]
            })
            .sum()
    }

    /// J of a trajectory: `xs` = x_0..x_T (`(T + 1) × nx`), `us` = u_0..u_{T−1}, `u_prev` = u_{−1}.
    pub fn evaluate(&self, xs: &[f64], us: &[f64], u_prev: &[f64], nx: usize, nu: usize) -> f64 {
        let t = us.len() / nu.max(1);
        let mut j = self.c;
        for k in 0..=t {
            let x = &xs[k * nx..(k + 1) * nx];
            let h = if k == t { &self.ht } else { &self.hxx };
            j += 0.5 * quad(h, x, x);
            j += x.iter().zip(&self.gx[k * nx..(k + 1) * nx]).map(|(a, b)| a * b).sum::<f64>();
        }
        for k in 0..t {
            let u = &us[k * nu..(k + 1) * nu];
            let d = if k == 0 { u_prev } else { &us[(k - 1) * nu..k * nu] };
            j += 0.5 * quad(&self.huu, u, u) + quad(&self.hud, u, d) + 0.5 * quad(&self.hdd, d, d);
            j += u.iter().zip(&self.gu[k * nu..(k + 1) * nu]).map(|(a, b)| a * b).sum::<f64>();
            j += d.iter().zip(&self.gd[k * nu..(k + 1) * nu]).map(|(a, b)| a * b).sum::<f64>();
        }
        j
    }
}

/// Everything one MPC solve needs.
#[derive(Clone, Debug, PartialEq)]
pub struct MpcProblem {
    /// Discrete dynamics over the horizon.
    pub dynamics: AffineDynamics,
    /// Cost.
    pub cost: QuadraticCost,
    /// Horizon T (inputs u_0..u_{T−1}, states x_0..x_T).
    pub horizon: usize,
    /// The current state x_0.
    pub x0: Vec<f64>,
    /// The input applied before this solve, u_{−1}.
    pub u_prev: Vec<f64>,
    /// Bounds on each state, enforced at steps 1..T (±∞ where none).
    pub state_bounds: Vec<(f64, f64)>,
    /// Bounds on each input at every step.
    pub input_bounds: Vec<(f64, f64)>,
    /// How the input trajectory is parameterized.
    pub parameterization: InputParameterization,
}

fn check(what: &'static str, v: &[f64], n: usize) -> Result<(), MpcError> {
    if v.len() != n {
        return Err(MpcError::Dimension { what, expected: n, found: v.len() });
    }
    if v.iter().any(|x| !x.is_finite()) {
        return Err(MpcError::NotFinite(what));
    }
    Ok(())
}

impl MpcProblem {
    /// Checks sizes, finiteness and bounds; returns `Φ` (`T × p`, row-major) and p.
    pub fn validate(&self) -> Result<(Vec<f64>, usize), MpcError> {
        let AffineDynamics { nx, nu, .. } = self.dynamics;
        let t = self.horizon;
        if t == 0 {
            return Err(MpcError::Setting("the horizon must have at least one step".into()));
        }
        check("A", &self.dynamics.a, nx * nx)?;
        check("B", &self.dynamics.b, nx * nu)?;
        check("w", &self.dynamics.w, nx)?;
        check("x0", &self.x0, nx)?;
        check("u_prev", &self.u_prev, nu)?;
        let c = &self.cost;
        check("Hxx", &c.hxx, nx * nx)?;
        check("Huu", &c.huu, nu * nu)?;
        check("Hud", &c.hud, nu * nu)?;
        check("Hdd", &c.hdd, nu * nu)?;
        check("Ht", &c.ht, nx * nx)?;
        check("gx", &c.gx, (t + 1) * nx)?;
        check("gu", &c.gu, t * nu)?;
        check("gd", &c.gd, t * nu)?;
        if !c.c.is_finite() {
            return Err(MpcError::NotFinite("the cost constant"));
        }
        if self.state_bounds.len() != nx {
            return Err(MpcError::Dimension { what: "state bounds", expected: nx, found: self.state_bounds.len() });
        }
        if self.input_bounds.len() != nu {
            return Err(MpcError::Dimension { what: "input bounds", expected: nu, found: self.input_bounds.len() });
        }
        for (what, bounds) in [("state", &self.state_bounds), ("input", &self.input_bounds)] {
            for (i, &(lo, hi)) in bounds.iter().enumerate() {
                if lo.is_nan() || hi.is_nan() || lo > hi {
                    return Err(MpcError::EmptyBound { what, index: i });
                }
            }
        }
        let phi =
            interpolation_matrix(self.parameterization, t).map_err(|e| MpcError::Parameterization(e.to_string()))?;
        let p = phi.len() / t;
        Ok((phi, p))
    }

    /// Whether bounds on the inputs are exactly bounds on the knots: true for full, linear knots
    /// and hold (every row of Φ is a convex combination), false for cubic knots.
    pub fn knot_bounds_are_input_bounds(&self) -> bool {
        !matches!(self.parameterization, InputParameterization::CubicKnots(_))
    }

    /// The state and input trajectories of knot values `z` (`p × nu`, knot-major): x_0..x_T and
    /// u_0..u_{T−1}.
    pub fn rollout(&self, phi: &[f64], z: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let AffineDynamics { nx, nu, .. } = self.dynamics;
        let t = self.horizon;
        let p = phi.len() / t;
        let mut us = vec![0.0; t * nu];
        for k in 0..t {
            for j in 0..p {
                let c = phi[k * p + j];
                if c != 0.0 {
                    for i in 0..nu {
                        us[k * nu + i] += c * z[j * nu + i];
                    }
                }
            }
        }
        let mut xs = vec![0.0; (t + 1) * nx];
        xs[..nx].copy_from_slice(&self.x0);
        for k in 0..t {
            let (done, rest) = xs.split_at_mut((k + 1) * nx);
            self.dynamics.step(&done[k * nx..], &us[k * nu..(k + 1) * nu], &mut rest[..nx]);
        }
        (xs, us)
    }
}
