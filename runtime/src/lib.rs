//! What generated model code and the controllers share, and nothing more: the scalar [`Real`]
//! (`f64`, `f32` and SIMD [`Lanes`]) with the functions whose semantics the CAS fixes
//! ([`real`], and [`rt`] for generated code), the Stumpff functions of continuum kinematics
//! ([`stumpff`]), the Cholesky factorization that solves `M q̈ = b` ([`linalg`]), the traits a
//! compiled model implements and controllers call ([`Kernels`], [`Model`], [`CompiledModel`]),
//! what a model is ([`ModelInfo`], [`KernelKind`]), why a model call fails ([`ModelError`]), and
//! the fixed-step integrators of plants and rollouts ([`integrate`]), and the interface of GPU
//! rollouts: the shader's description and its data layout ([`gpu`]).
//!
//! Must not: depend on any other crate of the workspace, allocate in a kernel call, or need
//! `std`. Without the default feature `std` it is `#![no_std]` with `alloc` (names, workspaces)
//! and takes its elementary functions from `libm`, so generated model kernels can run on a
//! microcontroller.
#![cfg_attr(not(feature = "std"), no_std)]

extern crate alloc;

mod error;
pub mod float;
pub mod gpu;
mod info;
pub mod integrate;
pub mod lanes;
pub mod linalg;
pub mod model;
pub mod real;
pub mod rt;
pub mod stumpff;

/// What generated code names from `alloc` (`Vec`, `vec!`, `String`, `ToString`), so that it
/// compiles in `no_std` crates as in `std` ones (`use ocp_runtime::prelude::*`).
pub mod prelude {
    pub use alloc::string::{String, ToString};
    pub use alloc::vec;
    pub use alloc::vec::Vec;
}

pub use error::ModelError;
pub use info::{KernelKind, ModelInfo};
pub use lanes::Lanes;
pub use model::{check_len, CompiledModel, Kernels, Model};
pub use real::Real;
