//! Code generation from the kernels of a model (`ocp_dsl::kernels`): Rust (for build.rs, the
//! proc-macro and generated controller crates, with the problems' compiled costs and QP
//! assembly), WGSL (f32 functions and the GPU rollout shader), C (a header and a source file),
//! and symbolic exports (LaTeX, SymPy, JSON).
//!
//! Owns: turning Tapes into source text for other compilers, and caching that text by a hash of
//! the model. Must not: parse `.ocp` text itself beyond calling `ocp_dsl::check_source`, or run
//! controllers (generated Rust calls into `ocp-runtime`, and into `ocp-backends` for a problem's
//! cost and QP assembly, at run time; this crate never runs what it writes).

pub mod builder;
pub mod c;
pub mod controller_crate;
pub mod cost;
pub mod export;
pub mod generate;
pub mod qp_assembly;
pub mod rollout;
pub mod rust;
pub mod split;
mod template;
pub mod wgsl;

pub use builder::{Builder, Built};
pub use generate::{generate, generate_cached, GenerateError, GeneratedModel, Request};
pub use qp_assembly::QpOptions;
pub use rollout::{emit_rollout_shader, RolloutError, RolloutOptions, RolloutShaderSource};
pub use rust::{emit_model, emit_model_with_parts, EmittedModel, PartCrate, PartCrates, RustOptions};
/// The Tape interpreter of the WGSL modules (at home in [`wgsl`], reachable here as before).
pub use wgsl::interpreter as wgsl_interpreter;
