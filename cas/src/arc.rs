//! Smooth arc primitives: the Stumpff functions `c_n(s) = Σ_{k≥0} (−s)^k / (2k+n)!` of
//! constant-curvature kinematics. Their numerics live in the runtime (`ocp_runtime::stumpff`,
//! where generated code calls them); the CAS evaluates and folds with the same functions.

pub use ocp_runtime::stumpff::*;
