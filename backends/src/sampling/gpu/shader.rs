//! What the GPU engine is given and told: the rollout shader with its interface ([`GpuShader`]),
//! the engine's settings ([`GpuOptions`]), what a probe finds ([`GpuAdapter`]), and the cost bits
//! of a rollout the driver cut short ([`LOOPS_CUT_BITS`]).

use std::time::Duration;

/// A rollout shader and its interface, as `ocp_codegen::rollout::emit_rollout_shader` writes it
/// (one definition in the runtime, for the generator and the engine).
pub use ocp_runtime::gpu::RolloutShader as GpuShader;

/// What [`GpuEngine::probe`](super::GpuEngine::probe) found.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GpuAdapter {
    /// The adapter's name.
    pub name: String,
    /// Whether it is a software rasterizer (lavapipe, WARP, SwiftShader). On lavapipe, emit the
    /// rollout shader with the multi-pass model step (`passes_above_ops = 0`): its loop limit
    /// (see the [module docs](super)) then applies to one evaluation of the model, not to a
    /// whole rollout.
    pub software: bool,
}

/// Settings of a [`GpuEngine`](super::GpuEngine).
#[derive(Clone, Debug)]
pub struct GpuOptions {
    /// Prefer a high-performance (discrete) adapter over a low-power one.
    pub high_performance: bool,
    /// Longest wait for one batch before `evaluate` gives up with an error.
    pub timeout: Duration,
    /// Refuse software adapters (lavapipe, WARP, SwiftShader) with
    /// [`GpuError::NoAdapter`](crate::control::GpuError::NoAdapter)
    /// before compiling anything: for large models they are slower than the CPU engine and can
    /// take many minutes to compile the shader.
    pub hardware_only: bool,
}

impl Default for GpuOptions {
    fn default() -> Self {
        GpuOptions { high_performance: true, timeout: Duration::from_secs(120), hardware_only: false }
    }
}

pub use ocp_runtime::gpu::LOOPS_CUT_BITS;
