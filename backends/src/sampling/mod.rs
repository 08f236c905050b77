//! Sampling MPC (chapters 5 and 6, App. A): evolutionary MPC over knot-parameterized input
//! trajectories — EMPC (Algorithm 1, linearized dynamics) and NEMPC (Algorithm 2, the model's
//! nonlinear step) — and MPPI, all evaluating populations through one [`RolloutEngine`]
//! interface (CPU on all cores, or a GPU through wgpu).

mod affine;
mod affine_kernels;
mod batched;
pub mod engine;
pub mod evolution;
#[cfg(feature = "gpu")]
pub mod gpu;
pub mod mppi;
pub mod rng;

pub use engine::{BatchDynamics, CpuEngine, RolloutBatch, RolloutEngine, RolloutFeedback};
pub use evolution::{Crossover, Evolution, EvolutionDynamics, EvolutionSettings, Norm};
#[cfg(feature = "gpu")]
pub use gpu::{GpuAdapter, GpuEngine, GpuError, GpuOptions, GpuShader, LOOPS_CUT_BITS};
pub use mppi::{Mppi, MppiSettings};
