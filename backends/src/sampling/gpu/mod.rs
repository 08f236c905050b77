//! The GPU rollout engine: [`GpuEngine`] implements [`RolloutEngine`](super::RolloutEngine) with
//! a WGSL rollout shader on wgpu (Vulkan, Metal or DX12; on a machine without a GPU, Mesa's
//! lavapipe — software Vulkan — serves, for correctness rather than speed).
//!
//! The shader comes in as a plain [`GpuShader`] (source text, sizes, entry points): ocp-backends
//! does not depend on the code generator. `ocp_codegen::rollout::emit_rollout_shader` writes it
//! (see that module for the shader's binding layout, summarized here):
//!
//! | binding | buffer | written by `evaluate` |
//! |---|---|---|
//! | 0 | uniform: `n, horizon, knots, substeps, scheme, h, penalty, state_bounds, feedback` (48 bytes with padding) | when it changes |
//! | 1 | population (`f32`, individual-major) | every call |
//! | 2 | Φ (`f32`, `T × knots`) | when Φ changes |
//! | 3 | data: `[x0, u_prev, p, r, u_lo, u_hi, x_lo, x_hi, A, B, w]` (`f32`), then x̄ and K for feedback rollouts ([`super::RolloutFeedback`]) | the changed range only |
//! | 4 | costs (`f32`, one per individual) | by the shader; copied to a staging buffer and read back |
//! | 5 | per-individual state between passes (`[x0, x, acc, k, u, u_prev, J]`) | by the shader (multi-pass only) |
//! | 6 | uniform at a dynamic offset: the pass `(k, substep, stage)` | when the horizon, substeps or scheme change |
//! | 7 | the Tape interpreter's program (`u32`, [`GpuShader::program`]) | once, in [`GpuEngine::new`] |
//! | 8 | the interpreter's registers (`registers × n` `f32`) | by the shader (interpreted Tapes only) |
//!
//! Tapes too large for shader compilers (the orange arm's 90k-instruction right-hand side)
//! come as a program for a small interpreter in the shader rather than as code (see
//! `ocp_codegen::wgsl_interpreter`); the engine only binds the two buffers.
//!
//! Large models (the emitter decides, see [`GpuShader::model_passes`]) run the model step as one
//! dispatch per evaluation of `xdot` — `T × substeps × stages` dispatches in one compute pass —
//! so that no loop of the shader surrounds the huge body (shader compilers inline every call
//! and then spend superlinear time in loop passes over it). On lavapipe this was not enough for
//! the orange arm as straight-line code (llvmpipe wraps every compute shader in its own
//! per-workgroup invocation loop, and LLVM's loop passes over the 100k-instruction body took
//! more than 14 minutes); its right-hand side now comes as a program for the shader's Tape
//! interpreter (bindings 7 and 8), and the shader compiles in about a second.
//!
//! Pipelines (one per entry point: the model's own step and the affine step) are created once
//! in [`GpuEngine::new`], where the driver compiles the shader (for large models on lavapipe
//! this takes a while; [`GpuEngine::setup_time`] reports it). Buffers are created once and grow
//! (to the next power of two) when the population, horizon or knot count grows.
//!
//! Everything on the GPU is `f32`; each invocation rolls out one individual and accumulates its
//! own cost, so only the `N` costs come back (`f32 → f64`; a non-finite one is `+∞`).
//! Selection of parents stays on the CPU: a partial sort of at most a few thousand costs takes
//! microseconds, far less than a transfer would save.
//!
//! llvmpipe stops all loops of one shader invocation once they have iterated 65 535 times in
//! all (Mesa's `LP_MAX_TGSI_LOOP_ITERATIONS`), without any error: the looped model step of a
//! long horizon would come back with wrong costs. The shader checks at the end of every
//! invocation that a last loop still ran to its end and otherwise writes [`LOOPS_CUT_BITS`];
//! `evaluate` then returns an error naming the cause.
//!
//! Errors: bad input (sizes, settings) is an [`MpcError`](crate::control::MpcError) before
//! anything is submitted; a timeout, a lost device or an error reported by wgpu is
//! `MpcError::Gpu(GpuError::Lost(…))`, and the engine then refuses further work (create a new
//! one). Nothing panics: wgpu's uncaptured-error handler (which panics by default) is replaced by
//! one that records the message.
//!
//! Without an adapter [`GpuEngine::new`] returns
//! [`GpuError::NoAdapter`](crate::control::GpuError::NoAdapter), so callers can fall back to
//! [`super::CpuEngine`] with a one-line notice.
//!
//! Files: `shader.rs` (what the engine is given and told: [`GpuShader`], [`GpuOptions`],
//! [`GpuAdapter`], [`LOOPS_CUT_BITS`]), `buffers.rs` (buffers, bind group, upload bookkeeping),
//! `engine.rs` ([`GpuEngine`]: adapter, device, pipelines, set-up), `evaluate.rs` (checks,
//! uploads, dispatch and read-back of one batch).

mod buffers;
mod engine;
mod evaluate;
mod shader;

pub use engine::GpuEngine;
pub use shader::{GpuAdapter, GpuOptions, GpuShader, LOOPS_CUT_BITS};
