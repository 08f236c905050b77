//! What the GPU engine is given and told: the rollout shader with its interface ([`GpuShader`]),
//! the engine's settings ([`GpuOptions`]), what a probe finds ([`GpuAdapter`]), and the cost bits
//! of a rollout the driver cut short ([`LOOPS_CUT_BITS`]).

use std::time::Duration;

/// A rollout shader and its interface, as written by `ocp_codegen::rollout::emit_rollout_shader`
/// (its `RolloutShaderSource` has the same fields).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GpuShader {
    /// WGSL source.
    pub source: String,
    /// States.
    pub nx: usize,
    /// Inputs.
    pub nu: usize,
    /// Model parameters.
    pub np: usize,
    /// References of the cost.
    pub nr: usize,
    /// Entry point of the model's own step ([`BatchDynamics::Model`](crate::sampling::BatchDynamics::Model)).
    pub model_entry: String,
    /// Whether `model_entry` is the multi-pass entry point (one dispatch per `xdot` evaluation,
    /// state in binding 5, the pass in binding 6) rather than the horizon loop in one dispatch.
    pub model_passes: bool,
    /// Entry point of the affine step ([`BatchDynamics::Affine`](crate::sampling::BatchDynamics::Affine)).
    pub affine_entry: String,
    /// Invocations per workgroup, as declared by both entry points.
    pub workgroup_size: u32,
    /// The Tape interpreter's program (binding 7), for Tapes the emitter left to the
    /// interpreter; empty when there are none.
    pub program: Vec<u32>,
    /// The interpreter's registers per individual (binding 8 holds `registers × n` floats);
    /// 0 when nothing is interpreted.
    pub registers: usize,
}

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

/// The cost bits an invocation writes when the driver stopped its loops early (llvmpipe stops
/// every loop of an invocation after 65 535 iterations in all, silently); the same value as
/// `ocp_codegen::rollout::LOOPS_CUT_BITS` (checked by `models/tests/gpu_rollouts.rs`).
pub const LOOPS_CUT_BITS: u32 = 0x7fc0_1c07;
