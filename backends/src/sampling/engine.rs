//! Rollout engines: evaluate the cost of every individual of a population of knot-parameterized
//! input trajectories (a [`RolloutBatch`]), as defined once in
//! [`crate::control::NonlinearProblem`] (inputs `u_k = clamp(Σ_j Φ_kj U_j)`, then the discrete
//! step, stage cost, state penalty, terminal cost).
//!
//! [`RolloutEngine`] is the one interface; [`CpuEngine`] runs on all cores (rayon): the model's
//! own nonlinear step per individual — [`LANES`] individuals per call on SIMD lanes when the model
//! has a lane ẋ (generated mechanical models; `super::batched`) — or, for affine dynamics (EMPC,
//! Algorithm 1), `X ← A X + B U + w` over chunks of individuals with register-blocked kernels and
//! the cost as quadratic forms when the problem's cost is quadratic (`super::affine`). The GPU
//! engine (`crate::sampling::gpu`) implements the same trait with a generated WGSL shader.

#![allow(clippy::needless_range_loop)] // index loops over states, inputs and steps read like the equations

use super::batch::{phi_bands, BatchDynamics, RolloutBatch};
use super::batched::{rollout_lanes, LaneScratch};
use crate::control::{CostEvaluator, MpcError};
use crate::discretize::Integrator;
use ocp_dsl::quadratic::QuadraticCostKernels;
use ocp_runtime::lanes::LANES;
use ocp_runtime::model::Model;
use rayon::prelude::*;
use std::sync::Arc;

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
