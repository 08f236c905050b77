//! One batch of rollouts ([`RolloutBatch`]): the problem, Φ, the dynamics ([`BatchDynamics`]), the
//! start, the population and the optional feedback ([`RolloutFeedback`]), with the input
//! interpolation every engine shares (`u_k = clamp(Σ_j Φ_kj U_j)`, [`interpolate`]). What the
//! engines (`super::engine`, `super::gpu`) and their CPU paths (`super::batched`,
//! `super::affine`) evaluate, defined apart from them so that none depends on another.

#![allow(clippy::needless_range_loop)] // index loops over states, inputs and steps read like the equations

use crate::control::{MpcError, NonlinearProblem};
use crate::lmpc::AffineDynamics;

/// How the states advance in a batch.
#[derive(Clone, Copy, Debug)]
pub enum BatchDynamics<'a> {
    /// The model's own discrete step (`NonlinearProblem::step`: RK4/Euler with substeps).
    Model,
    /// `x⁺ = A x + B u + w` (a linearization, EMPC).
    Affine(&'a AffineDynamics),
}

/// One batch of rollouts to evaluate.
#[derive(Clone, Copy, Debug)]
pub struct RolloutBatch<'a> {
    /// The problem (horizon, dt, parameters, references, bounds, cost).
    pub problem: &'a NonlinearProblem,
    /// Φ, row-major `T × knots`: `u_k = Σ_j Φ_kj U_j`.
    pub phi: &'a [f64],
    /// Knots per trajectory.
    pub knots: usize,
    /// Dynamics.
    pub dynamics: BatchDynamics<'a>,
    /// Start state x_0.
    pub x0: &'a [f64],
    /// u_{−1}, the input applied last.
    pub u_prev: &'a [f64],
    /// The population, individual-major: individual i, knot j, input l at `(i knots + j) nu + l`.
    pub population: &'a [f64],
    /// Feedback in the rollouts (`None`: the inputs are the knots' open-loop inputs).
    pub feedback: Option<RolloutFeedback<'a>>,
}

/// Time-varying linear feedback around a nominal trajectory, applied in every rollout of a
/// batch: `u_k = clamp(ū_k + K_k (x_k − x̄_k))`, where `ū_k` is the individual's clamped knot
/// input. The rollout of the nominal inputs themselves reproduces x̄ and so is unchanged.
#[derive(Clone, Copy, Debug)]
pub struct RolloutFeedback<'a> {
    /// x̄_0..x̄_{T−1}, row-major `T × nx`.
    pub states: &'a [f64],
    /// K_0..K_{T−1}, each `nu × nx` row-major, `T × nu × nx` in all.
    pub gains: &'a [f64],
}

impl RolloutFeedback<'_> {
    /// Adds `K_k (x − x̄_k)` to `u` (the caller clamps).
    #[inline]
    pub fn apply(&self, k: usize, x: &[f64], u: &mut [f64]) {
        let (nx, nu) = (x.len(), u.len());
        let gains = &self.gains[k * nu * nx..(k + 1) * nu * nx];
        let nominal = &self.states[k * nx..(k + 1) * nx];
        for (a, v) in u.iter_mut().enumerate() {
            let row = &gains[a * nx..(a + 1) * nx];
            for j in 0..nx {
                *v += row[j] * (x[j] - nominal[j]);
            }
        }
    }
}

impl RolloutBatch<'_> {
    /// Number of individuals.
    pub fn size(&self) -> usize {
        self.population.len().checked_div(self.knots * self.problem.nu()).unwrap_or(0)
    }

    /// Checks every length.
    pub fn check(&self) -> Result<(), MpcError> {
        let pb = self.problem;
        let (nx, nu, t) = (pb.nx(), pb.nu(), pb.horizon);
        let dims = [
            ("Φ", t * self.knots, self.phi.len()),
            ("x0", nx, self.x0.len()),
            ("previous input", nu, self.u_prev.len()),
            ("population", self.size() * self.knots * nu, self.population.len()),
        ];
        for (what, expected, found) in dims {
            if expected != found {
                return Err(MpcError::Dimension { what, expected, found });
            }
        }
        if let Some(fb) = &self.feedback {
            if matches!(self.dynamics, BatchDynamics::Affine(_)) {
                return Err(MpcError::Setting(
                    "feedback rollouts need the model's own dynamics, not affine ones".into(),
                ));
            }
            for (what, expected, found) in
                [("feedback states", t * nx, fb.states.len()), ("feedback gains", t * nu * nx, fb.gains.len())]
            {
                if expected != found {
                    return Err(MpcError::Dimension { what, expected, found });
                }
            }
            if fb.states.iter().chain(fb.gains).any(|v| !v.is_finite()) {
                return Err(MpcError::NotFinite("the feedback states or gains"));
            }
        }
        if let BatchDynamics::Affine(d) = self.dynamics {
            if d.nx != nx || d.nu != nu || d.a.len() != nx * nx || d.b.len() != nx * nu || d.w.len() != nx {
                return Err(MpcError::Dimension { what: "affine dynamics", expected: nx, found: d.nx });
            }
        }
        if self.x0.iter().chain(self.u_prev).any(|v| !v.is_finite()) {
            return Err(MpcError::NotFinite("x0 or the previous input"));
        }
        Ok(())
    }

    /// The clamped input sequence (`T × nu`) of individual `i`.
    pub fn inputs_of(&self, i: usize, out: &mut [f64]) {
        self.inputs_with(i, |_| (0, self.knots), out);
    }

    /// [`Self::inputs_of`] with Φ's row bands ([`phi_bands`]) computed once per batch.
    pub(crate) fn inputs_in_bands(&self, i: usize, bands: &[(usize, usize)], out: &mut [f64]) {
        self.inputs_with(i, |k| bands[k], out);
    }

    fn inputs_with(&self, i: usize, band: impl Fn(usize) -> (usize, usize), out: &mut [f64]) {
        let pb = self.problem;
        let (nu, p) = (pb.nu(), self.knots);
        let knots = &self.population[i * p * nu..(i + 1) * p * nu];
        interpolate_rows(self.phi, p, nu, knots, out, band);
        for k in 0..pb.horizon {
            pb.clamp_input(&mut out[k * nu..(k + 1) * nu]);
        }
    }
}

/// `out[k] = Σ_j Φ_kj knots[j]` for every step k (rows of `nu`).
pub fn interpolate(phi: &[f64], p: usize, nu: usize, knots: &[f64], out: &mut [f64]) {
    interpolate_rows(phi, p, nu, knots, out, |_| (0, p));
}

/// For each row k of Φ (`T × p`), the columns `lo..hi` outside which it is zero (`(0, 0)` for a
/// zero row): linear and cubic knots touch two to four columns of each row.
pub(crate) fn phi_bands(phi: &[f64], p: usize) -> Vec<(usize, usize)> {
    phi.chunks(p.max(1))
        .map(|row| match row.iter().position(|&c| c != 0.0) {
            Some(lo) => (lo, row.iter().rposition(|&c| c != 0.0).map_or(lo, |h| h) + 1),
            None => (0, 0),
        })
        .collect()
}

/// [`interpolate`] over columns `band(k)` of each row k only (all of Φ's nonzeros must lie in
/// it); zeros are skipped either way, so every band gives the same sums in the same order.
#[inline]
fn interpolate_rows(
    phi: &[f64],
    p: usize,
    nu: usize,
    knots: &[f64],
    out: &mut [f64],
    band: impl Fn(usize) -> (usize, usize),
) {
    let t = phi.len() / p.max(1);
    for k in 0..t {
        let (lo, hi) = band(k);
        let o = &mut out[k * nu..(k + 1) * nu];
        o.fill(0.0);
        for j in lo..hi {
            let c = phi[k * p + j];
            if c != 0.0 {
                for l in 0..nu {
                    o[l] += c * knots[j * nu + l];
                }
            }
        }
    }
}
