//! Why a simulation could not run, or stopped ([`SimError`]): shared by the plant and the
//! simulation loop.

use std::fmt;

/// Why a simulation could not run (or stopped).
#[derive(Clone, Debug, PartialEq)]
pub enum SimError {
    /// A setting or a size is wrong.
    Setup(String),
    /// The plant's integration failed at time `t`.
    Plant {
        /// Simulated time in seconds.
        t: f64,
        /// What went wrong.
        why: String,
    },
}

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SimError::Setup(m) => write!(f, "{m}"),
            SimError::Plant { t, why } => write!(f, "the plant failed at t = {t:.4} s: {why}"),
        }
    }
}

impl std::error::Error for SimError {}
