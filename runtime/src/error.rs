//! Why a model function could not be evaluated ([`ModelError`]).

use alloc::string::{String, ToString};
use core::fmt;

/// Why a model function could not be evaluated.
#[derive(Clone, Debug, PartialEq)]
pub enum ModelError {
    /// A slice has the wrong length.
    Dimension {
        /// Which argument.
        what: String,
        /// Expected length.
        expected: usize,
        /// Given length.
        got: usize,
    },
    /// The model does not provide this function (e.g. a mass matrix of a free-form model).
    Unsupported {
        /// The model.
        model: String,
        /// What was asked for.
        what: &'static str,
    },
    /// The mass matrix is not positive definite at this state (or holds NaN).
    MassMatrixNotPositiveDefinite {
        /// The failing Cholesky column.
        pivot: usize,
    },
    /// A result is NaN or ±∞ at this point: finite arguments can give it (a division by a
    /// parameter that is 0, a square root or a fractional power of a negative number, an
    /// overflow), and non-finite arguments do. [`CompiledModel`] returns this instead of the
    /// values, so an `Ok` result is always finite.
    NotFinite {
        /// Which result (`ẋ`, `Jacobian A = ∂f/∂x`, `mass matrix M`, …).
        what: &'static str,
    },
}

impl fmt::Display for ModelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ModelError::Dimension { what, expected, got } => {
                write!(f, "wrong length of `{what}`: expected {expected}, got {got}")
            }
            ModelError::Unsupported { model, what } => write!(f, "model {model} has no {what}"),
            ModelError::MassMatrixNotPositiveDefinite { pivot } => write!(
                f,
                "the mass matrix is not positive definite at this state (Cholesky pivot {pivot}); \
                 check the state for NaN and the model's inertias"
            ),
            ModelError::NotFinite { what } => write!(
                f,
                "the model's {what} is not finite (NaN or ±∞) at this point; check the state, the inputs and the \
                 parameters"
            ),
        }
    }
}

impl core::error::Error for ModelError {}

impl ModelError {
    /// A slice of the wrong length.
    pub fn dimension(what: &str, expected: usize, got: usize) -> ModelError {
        ModelError::Dimension { what: what.to_string(), expected, got }
    }
}
