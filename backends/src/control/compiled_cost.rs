//! A problem's cost compiled to Rust: `ocp_codegen` emits, for every problem of a compiled model,
//! a module `cost_<problem>` whose `Cost` implements [`CompiledCost`] with the functions of the
//! cost Tapes (`ocp_dsl::cost::cost_tapes`). Attached to a [`super::NonlinearProblem`]
//! (`compiled_cost`), it replaces the interpreted Tapes in every rollout: bit for bit in `f64`
//! (generated code rounds as the interpreter), and on SIMD lanes in the batched CPU path.

use ocp_runtime::lanes::Lanes;

/// The stage cost ℓ(x, u, u⁻, p, r) and terminal cost ℓ_T(x, p, r) of one problem, compiled.
/// Inputs are the Tapes' input vectors, `[x, u, u⁻, p, r]` and `[x, p, r]`; a slice of the wrong
/// length gives NaN (which every rollout counts as +∞).
pub trait CompiledCost: Send + Sync + std::fmt::Debug {
    /// The problem's name.
    fn problem(&self) -> &'static str;
    /// Lengths of the stage and terminal input vectors.
    fn input_lengths(&self) -> (usize, usize);
    /// ℓ at `z = [x, u, u⁻, p, r]`.
    fn stage(&self, z: &[f64]) -> f64;
    /// ℓ_T at `z = [x, p, r]`.
    fn terminal(&self, z: &[f64]) -> f64;
    /// ℓ of [`ocp_runtime::lanes::LANES`] points at once.
    fn stage_lanes(&self, z: &[Lanes]) -> Lanes;
    /// ℓ_T of [`ocp_runtime::lanes::LANES`] points at once.
    fn terminal_lanes(&self, z: &[Lanes]) -> Lanes;
}
