//! The GPU rollouts' interface, one definition for the shader generator (`ocp_codegen::rollout`)
//! and the engine (`ocp_backends::sampling::GpuEngine`): the shader with its sizes and entry
//! points ([`RolloutShader`]), the layout of its data buffer ([`data_layout`]), and the cost bits
//! of a rollout the driver cut short ([`LOOPS_CUT_BITS`]).

use alloc::string::String;
use alloc::vec::Vec;

/// The emitted rollout shader and what a host needs to bind it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RolloutShader {
    /// The WGSL module.
    pub source: String,
    /// States.
    pub nx: usize,
    /// Inputs.
    pub nu: usize,
    /// Model parameters.
    pub np: usize,
    /// References of the cost.
    pub nr: usize,
    /// Joint coordinates of a mechanical model (used by semi-implicit Euler), 0 for free-form.
    pub dof: usize,
    /// Entry point of the model's nonlinear step.
    pub model_entry: String,
    /// Whether [`RolloutShader::model_entry`] is the multi-pass entry point (one `xdot`
    /// evaluation per dispatch, see `ocp_codegen::rollout`) rather than the looped one.
    pub model_passes: bool,
    /// Entry point of the affine step `x⁺ = A x + B u + w`.
    pub affine_entry: String,
    /// Invocations per workgroup.
    pub workgroup_size: u32,
    /// The Tape interpreter's program for binding 7 (empty when nothing is interpreted).
    pub program: Vec<u32>,
    /// The interpreter's registers per individual: binding 8 holds `registers × n` floats
    /// (0 when nothing is interpreted).
    pub registers: usize,
}

/// The bits of the cost an invocation writes when the driver stopped one of its loops early
/// (llvmpipe's 65 535-iteration cap per invocation): a NaN no arithmetic produces, so the host
/// can tell it from a diverging rollout and report an error.
pub const LOOPS_CUT_BITS: u32 = 0x7fc0_1c07;

/// Offsets into the data buffer (binding 3), in `f32` elements.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DataLayout {
    /// x_0.
    pub x0: usize,
    /// u_{−1}.
    pub u_prev: usize,
    /// Parameters.
    pub params: usize,
    /// References.
    pub references: usize,
    /// Lower input bounds.
    pub u_lo: usize,
    /// Upper input bounds.
    pub u_hi: usize,
    /// Lower state bounds.
    pub x_lo: usize,
    /// Upper state bounds.
    pub x_hi: usize,
    /// A (row-major `nx × nx`).
    pub a: usize,
    /// B (row-major `nx × nu`).
    pub b: usize,
    /// w.
    pub w: usize,
    /// Total length of the fixed part (feedback rollouts append x̄ and K from here).
    pub len: usize,
}

/// The data buffer's layout for the given sizes (the table of bindings is in `ocp_codegen::rollout`).
pub fn data_layout(nx: usize, nu: usize, np: usize, nr: usize) -> DataLayout {
    let x0 = 0;
    let u_prev = x0 + nx;
    let params = u_prev + nu;
    let references = params + np;
    let u_lo = references + nr;
    let u_hi = u_lo + nu;
    let x_lo = u_hi + nu;
    let x_hi = x_lo + nx;
    let a = x_hi + nx;
    let b = a + nx * nx;
    let w = b + nx * nu;
    DataLayout { x0, u_prev, params, references, u_lo, u_hi, x_lo, x_hi, a, b, w, len: w + nx }
}
