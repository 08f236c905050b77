//! What a model is: names, sizes, defaults and the kernels it provides ([`ModelInfo`], one
//! definition for generated code, the Tape interpreter and the symbolic kernels of `ocp_dsl`),
//! and which compiled functions there are ([`KernelKind`]).

use alloc::string::String;
use alloc::vec::Vec;

/// Which compiled function of a model (the kernels of `ocp_dsl::kernels`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum KernelKind {
    /// `xdot(x, u, p) → xdot` (free-form models).
    Xdot,
    /// `jacobians(x, u, p) → xdot, a, b` (free-form models).
    Jacobians,
    /// `mass_matrix(q, p) → m`.
    MassMatrix,
    /// `coriolis(q, qd, p) → cqd`, the vector C(q, q̇) q̇.
    Coriolis,
    /// `gravity(q, p) → g`.
    Gravity,
    /// `dynamics_terms(x, u, p) → m, b, rates`.
    DynamicsTerms,
    /// `jacobian_terms(x, u, qdd, p) → rx, ru, ratesx, ratesu`.
    JacobianTerms,
    /// `regressor(q, qd, qd_ref, qdd_ref, p) → y, known`.
    Regressor,
}

impl KernelKind {
    /// Every kind, in a fixed order.
    pub const ALL: [KernelKind; 8] = [
        KernelKind::Xdot,
        KernelKind::Jacobians,
        KernelKind::MassMatrix,
        KernelKind::Coriolis,
        KernelKind::Gravity,
        KernelKind::DynamicsTerms,
        KernelKind::JacobianTerms,
        KernelKind::Regressor,
    ];

    /// The function's name in generated code.
    pub fn name(self) -> &'static str {
        match self {
            KernelKind::Xdot => "xdot",
            KernelKind::Jacobians => "jacobians",
            KernelKind::MassMatrix => "mass_matrix",
            KernelKind::Coriolis => "coriolis",
            KernelKind::Gravity => "gravity",
            KernelKind::DynamicsTerms => "dynamics_terms",
            KernelKind::JacobianTerms => "jacobian_terms",
            KernelKind::Regressor => "regressor",
        }
    }
}

/// Names, sizes and defaults of a model.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelInfo {
    /// Model name.
    pub name: String,
    /// State names in order.
    pub states: Vec<String>,
    /// Input names in order.
    pub inputs: Vec<String>,
    /// Parameter names in order.
    pub params: Vec<String>,
    /// Default parameter values.
    pub param_defaults: Vec<f64>,
    /// Input bounds (±∞ where none).
    pub input_bounds: Vec<(f64, f64)>,
    /// Joint coordinates of a mechanical model (its states start with q, then q̇).
    pub dof: Option<usize>,
    /// Regressor column names (empty without a regressor).
    pub regressor_columns: Vec<String>,
    /// The kernels the model provides.
    pub kernels: Vec<KernelKind>,
}

impl ModelInfo {
    /// Number of states.
    pub fn nx(&self) -> usize {
        self.states.len()
    }
    /// Number of inputs.
    pub fn nu(&self) -> usize {
        self.inputs.len()
    }
    /// Number of parameters.
    pub fn np(&self) -> usize {
        self.params.len()
    }
    /// Whether kernel `k` is provided.
    pub fn has(&self, k: KernelKind) -> bool {
        self.kernels.contains(&k)
    }
}
