//! The settings of the iLQR/DDP controller ([`DdpSettings`], checked by
//! [`DdpSettings::validate`]) and how it handles input bounds ([`DdpConstraint`]).

use crate::control::MpcError;

/// How input bounds enter the DDP iteration.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DdpConstraint {
    /// Box-constrained backward pass: per stage `min ½ δuᵀ Q_uu δu + Q_uᵀ δu` subject to
    /// `lo − u ≤ δu ≤ hi − u` by projected Newton; feedback gains only on the free inputs.
    BoxQp,
    /// The clamping method: unconstrained backward pass, inputs saturated in the forward rollout.
    Clamp,
}

/// Settings of [`DdpMpc`](super::DdpMpc). The defaults are listed with each field.
#[derive(Clone, Debug, PartialEq)]
pub struct DdpSettings {
    /// Most iterations (backward pass + line search) per warm-started control step. Default 10.
    pub iterations: usize,
    /// Most iterations of a cold-started solve (the first control step, after a reset). Default 100.
    pub cold_iterations: usize,
    /// Stop when an accepted step decreases J by less than this fraction of J, or when the
    /// predicted decrease of a full step is below it. Default 1e-6.
    pub tolerance: f64,
    /// Initial μ added to the diagonal of Q_uu at the start of every control step. Default 1e-6.
    pub regularization: f64,
    /// Smallest non-zero μ: an increase from below starts here, a decrease below it gives 0.
    /// Default 1e-6.
    pub regularization_min: f64,
    /// Largest μ: the iteration stops (keeping its best trajectory) when μ would exceed it.
    /// Default 1e10.
    pub regularization_max: f64,
    /// μ is multiplied by this on a Q_uu that is not positive definite or a failed line search,
    /// divided by it on an accepted step. Default 10.
    pub regularization_factor: f64,
    /// How the input bounds are handled. Default [`DdpConstraint::BoxQp`].
    pub constraint: DdpConstraint,
    /// Backtracking factor of the line search on α (α = 1, β, β², …). Default 0.5.
    pub line_search_factor: f64,
    /// Most trial step sizes per line search. Default 10.
    pub line_search_steps: usize,
    /// Accept a step when J decreases by at least this fraction of the predicted decrease
    /// `−(α ΣkᵀQ_u + α² ½ΣkᵀQ_uu k)`. Default 1e-4.
    pub armijo: f64,
}

impl Default for DdpSettings {
    fn default() -> Self {
        DdpSettings {
            iterations: 10,
            cold_iterations: 100,
            tolerance: 1e-6,
            regularization: 1e-6,
            regularization_min: 1e-6,
            regularization_max: 1e10,
            regularization_factor: 10.0,
            constraint: DdpConstraint::BoxQp,
            line_search_factor: 0.5,
            line_search_steps: 10,
            armijo: 1e-4,
        }
    }
}

impl DdpSettings {
    /// Checks the values: iterations ≥ 1, tolerance ≥ 0, 0 ≤ regularization, 0 < min ≤ max, all
    /// finite, factor > 1, line-search factor in (0, 1), at least one trial, armijo in [0, 1).
    pub fn validate(&self) -> Result<(), MpcError> {
        let bad = |s: String| Err(MpcError::Setting(s));
        if self.iterations == 0 || self.cold_iterations == 0 {
            return bad("DDP needs at least one iteration per control step".into());
        }
        if !(self.tolerance >= 0.0) || !self.tolerance.is_finite() {
            return bad(format!("the DDP tolerance must be finite and ≥ 0, not {}", self.tolerance));
        }
        if !(self.regularization >= 0.0) || !self.regularization.is_finite() {
            return bad(format!("the regularization must be finite and ≥ 0, not {}", self.regularization));
        }
        if !(self.regularization_min > 0.0)
            || !(self.regularization_max >= self.regularization_min)
            || !self.regularization_max.is_finite()
        {
            return bad(format!(
                "the regularization limits must satisfy 0 < min ≤ max < ∞, not min {} max {}",
                self.regularization_min, self.regularization_max
            ));
        }
        if !(self.regularization_factor > 1.0) || !self.regularization_factor.is_finite() {
            return bad(format!(
                "the regularization factor must be finite and > 1, not {}",
                self.regularization_factor
            ));
        }
        if !(self.line_search_factor > 0.0 && self.line_search_factor < 1.0) {
            return bad(format!("the line-search factor must be in (0, 1), not {}", self.line_search_factor));
        }
        if self.line_search_steps == 0 {
            return bad("the line search needs at least one trial".into());
        }
        if !(self.armijo >= 0.0 && self.armijo < 1.0) {
            return bad(format!("the Armijo fraction must be in [0, 1), not {}", self.armijo));
        }
        Ok(())
    }
}
