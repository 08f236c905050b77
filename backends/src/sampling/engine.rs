//! Rollout engines: evaluate the cost of every individual of a population of knot-parameterized
//! input trajectories, as defined once in [`crate::control::NonlinearProblem`] (inputs
//! `u_k = clamp(Σ_j Φ_kj U_j)`, then the discrete step, stage cost, state penalty, terminal cost).
//!
//! [`RolloutEngine`] is the one interface; [`CpuEngine`] runs on all cores (rayon): the model's
//! own nonlinear step per individual — [`LANES`] individuals per call on SIMD lanes when the model
//! has a lane ẋ (generated mechanical models; `super::batched`) — or, for affine dynamics (EMPC,
//! Algorithm 1), `X ← A X + B U + w` over chunks of individuals with register-blocked kernels and
//! the cost as quadratic forms when the problem's cost is quadratic (`super::affine`). The GPU
//! engine (`crate::sampling::gpu`) implements the same trait with a generated WGSL shader.

#![allow(clippy::needless_range_loop)] // index loops over states, inputs and steps read like the equations

use super::batched::{rollout_lanes, LaneScratch};
use crate::control::{CostEvaluator, MpcError, NonlinearProblem};
use crate::discretize::Integrator;
use ocp_runtime::lanes::LANES;
use crate::lmpc::AffineDynamics;
use ocp_runtime::model::Model;
use ocp_dsl::quadratic::QuadraticCostKernels;
use rayon::prelude::*;
use std::sync::Arc;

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

/// Evaluates the costs of populations of input trajectories.
pub trait RolloutEngine: Send {
    /// Where it runs, for messages (`cpu (2 threads)`, `gpu: llvmpipe (Vulkan)`).
    fn describe(&self) -> String;
    /// Writes the cost of each individual of `batch` into `costs` (one per individual; `+∞` for
    /// a rollout that is not finite).
    fn evaluate(&mut self, batch: &RolloutBatch<'_>, costs: &mut [f64]) -> Result<(), MpcError>;
    /// What changed in how the engine runs since the last call (a [`FallbackEngine`] that moved to
    /// its fallback), once; controllers report it in the step's status.
    fn take_notice(&mut self) -> Option<String> {
        None
    }
}

/// An engine with a fallback: when the primary engine fails (a lost GPU device, a shader that
/// stops compiling, a driver error), the fallback takes over for this and every later batch,
/// and [`RolloutEngine::take_notice`] says so once. Without it a controller whose GPU failed
/// mid-run could only apply safe inputs for the rest of the run.
pub struct FallbackEngine {
    primary: Box<dyn RolloutEngine>,
    fallback: Option<Box<dyn RolloutEngine>>,
    notice: Option<String>,
}

impl FallbackEngine {
    /// `primary`, replaced by `fallback` at its first failure.
    pub fn new(primary: Box<dyn RolloutEngine>, fallback: Box<dyn RolloutEngine>) -> FallbackEngine {
        FallbackEngine { primary, fallback: Some(fallback), notice: None }
    }

    /// Whether the fallback has taken over.
    pub fn fell_back(&self) -> bool {
        self.fallback.is_none()
    }
}

impl RolloutEngine for FallbackEngine {
    fn describe(&self) -> String {
        self.primary.describe()
    }

    fn evaluate(&mut self, batch: &RolloutBatch<'_>, costs: &mut [f64]) -> Result<(), MpcError> {
        match self.primary.evaluate(batch, costs) {
            Ok(()) => Ok(()),
            Err(e) => match self.fallback.take() {
                Some(fallback) => {
                    let failed = std::mem::replace(&mut self.primary, fallback);
                    self.notice = Some(format!(
                        "the rollout engine {} failed ({e}); rollouts run on {} from now on",
                        failed.describe(),
                        self.primary.describe()
                    ));
                    self.primary.evaluate(batch, costs)
                }
                None => Err(e),
            },
        }
    }

    fn take_notice(&mut self) -> Option<String> {
        self.notice.take()
    }
}

/// Per-thread scratch of the CPU engine.
struct Scratch<W> {
    ws: W,
    bands: Vec<(usize, usize)>,
    integrator: Integrator,
    eval: CostEvaluator,
    inputs: Vec<f64>,
    x: Vec<f64>,
    xn: Vec<f64>,
}

/// The CPU engine: all cores through rayon; see the module docs.
pub struct CpuEngine<M: Model> {
    model: Arc<M>,
    threads: usize,
    quadratic: Option<QuadraticCostKernels>,
    lanes: bool,
}

impl<M: Model> CpuEngine<M> {
    /// An engine for `model` on rayon's global pool.
    pub fn new(model: Arc<M>) -> CpuEngine<M> {
        CpuEngine { model, threads: rayon::current_num_threads(), quadratic: None, lanes: true }
    }

    /// Gives the problem's cost as an exact quadratic form (`ocp_dsl::quadratic`) so that affine
    /// batches evaluate it as matrix products; without it they interpret the cost Tape.
    pub fn with_quadratic_cost(mut self, q: Option<QuadraticCostKernels>) -> CpuEngine<M> {
        self.quadratic = q;
        self
    }

    /// The model.
    pub fn model(&self) -> &M {
        &self.model
    }

    /// Whether nonlinear batches run [`LANES`] individuals at a time on SIMD lanes (the model
    /// has a lane ẋ and the engine was not told otherwise).
    pub fn batched(&self) -> bool {
        self.lanes && self.model.has_lanes()
    }

    /// Turns the SIMD-lane path off (`false`) or back on: every individual then runs alone, in
    /// exactly the `f64` arithmetic of `NonlinearProblem::rollout`.
    pub fn with_lanes(mut self, on: bool) -> CpuEngine<M> {
        self.lanes = on;
        self
    }

    fn nonlinear(&self, b: &RolloutBatch<'_>, costs: &mut [f64]) {
        let model = &*self.model;
        let pb = b.problem;
        let (nx, nu, t) = (pb.nx(), pb.nu(), pb.horizon);
        let n = costs.len();
        let batched = self.batched();
        let mut chunk = n.div_ceil(4 * self.threads.max(1)).max(1);
        if batched {
            chunk = chunk.next_multiple_of(LANES);
        }
        let scalar = || Scratch {
            ws: model.workspace(),
            bands: phi_bands(b.phi, b.knots),
            integrator: Integrator::new(pb.scheme, nx),
            eval: CostEvaluator::new(pb.cost.clone()),
            inputs: vec![0.0; t * nu],
            x: vec![0.0; nx],
            xn: vec![0.0; nx],
        };
        costs.par_chunks_mut(chunk).enumerate().for_each_init(
            || (scalar(), batched.then(|| LaneScratch::new(b))),
            |(s, lanes), (c, out)| {
                let first = c * chunk;
                match lanes {
                    Some(ls) => {
                        for (g, group) in out.chunks_mut(LANES).enumerate() {
                            let at = first + g * LANES;
                            if !rollout_lanes(model, b, at, group, ls) {
                                for (o, cost) in group.iter_mut().enumerate() {
                                    *cost = rollout_one(model, b, at + o, s);
                                }
                            }
                        }
                    }
                    None => {
                        for (o, cost) in out.iter_mut().enumerate() {
                            *cost = rollout_one(model, b, first + o, s);
                        }
                    }
                }
            },
        );
    }
}

fn rollout_one<M: Model>(model: &M, b: &RolloutBatch<'_>, i: usize, s: &mut Scratch<M::Workspace>) -> f64 {
    let pb = b.problem;
    let (nu, t) = (pb.nu(), pb.horizon);
    b.inputs_in_bands(i, &s.bands, &mut s.inputs);
    s.x.copy_from_slice(b.x0);
    let mut j = 0.0;
    for k in 0..t {
        if let Some(fb) = &b.feedback {
            let u = &mut s.inputs[k * nu..(k + 1) * nu];
            fb.apply(k, &s.x, u);
            pb.clamp_input(u);
        }
        let u = &s.inputs[k * nu..(k + 1) * nu];
        let up = if k == 0 { b.u_prev } else { &s.inputs[(k - 1) * nu..k * nu] };
        j += s.eval.stage(&s.x, u, up, pb);
        if pb.step(model, &mut s.integrator, &s.x, u, &mut s.xn, &mut s.ws).is_err() {
            return f64::INFINITY;
        }
        j += pb.state_violation(&s.xn);
        std::mem::swap(&mut s.x, &mut s.xn);
        if !j.is_finite() {
            return f64::INFINITY;
        }
    }
    j += s.eval.terminal(&s.x, pb);
    if j.is_finite() {
        j
    } else {
        f64::INFINITY
    }
}

impl<M: Model> RolloutEngine for CpuEngine<M> {
    fn describe(&self) -> String {
        format!("cpu ({} thread{})", self.threads, if self.threads == 1 { "" } else { "s" })
    }

    fn evaluate(&mut self, batch: &RolloutBatch<'_>, costs: &mut [f64]) -> Result<(), MpcError> {
        batch.check()?;
        if costs.len() != batch.size() {
            return Err(MpcError::Dimension { what: "costs", expected: batch.size(), found: costs.len() });
        }
        match batch.dynamics {
            BatchDynamics::Model => {
                self.nonlinear(batch, costs);
                Ok(())
            }
            BatchDynamics::Affine(d) => {
                super::affine::affine_batch(batch, d, self.quadratic.as_ref(), self.threads, costs)
            }
        }
    }
}
