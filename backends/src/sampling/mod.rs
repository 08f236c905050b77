//! Sampling MPC (chapters 5 and 6, App. A): evolutionary MPC over knot-parameterized input
//! trajectories — EMPC (Algorithm 1, linearized dynamics) and NEMPC (Algorithm 2, the model's
//! nonlinear step) — and MPPI, all evaluating populations through one [`RolloutEngine`]
//! interface (CPU on all cores, or a GPU through wgpu).

mod affine;
mod affine_kernels;
pub mod batch;
mod batched;
pub mod engine;
pub mod evolution;
#[cfg(feature = "gpu")]
pub mod gpu;
pub mod mppi;
pub mod rng;
mod status;

pub use crate::control::GpuError;
pub use batch::{BatchDynamics, RolloutBatch, RolloutFeedback};
pub use engine::{CpuEngine, FallbackEngine, RolloutEngine};
pub use evolution::{Crossover, Evolution, EvolutionDynamics, EvolutionSettings, Norm};
#[cfg(feature = "gpu")]
pub use gpu::{GpuAdapter, GpuEngine, GpuOptions, GpuShader, LOOPS_CUT_BITS};
pub use mppi::{Mppi, MppiSettings};
