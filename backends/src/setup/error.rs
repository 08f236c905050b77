//! Why a problem's controller or its closed-loop run could not be built ([`SetupError`]).

use crate::control::MpcError;
use crate::sim::SimError;
use ocp_dsl::cost::CostError;
use ocp_dsl::kernels::KernelError;
use ocp_dsl::quadratic::QuadraticError;
use std::fmt;

/// Why a problem's controller could not be built.
#[derive(Clone, Debug)]
pub enum SetupError {
    /// A setting or override is out of range (`what`: the setting, as its command-line flag
    /// without dashes).
    Invalid {
        /// The setting.
        what: &'static str,
        /// Why.
        message: String,
    },
    /// The model's kernels could not be compiled.
    Model {
        /// The model.
        model: String,
        /// Why.
        source: KernelError,
    },
    /// The problem's cost could not be compiled.
    Cost {
        /// The problem.
        problem: String,
        /// Why.
        source: CostError,
    },
    /// The problem's quadratic cost (QP MPC) could not be built.
    QuadraticCost {
        /// The problem.
        problem: String,
        /// Why.
        source: QuadraticError,
    },
    /// A scenario's disturbance could not be compiled.
    Disturbance {
        /// The scenario.
        scenario: String,
        /// Why.
        source: ocp_cas::TapeError,
    },
    /// The plant refused its settings.
    Plant(SimError),
    /// The simulation could not run.
    Simulation(SimError),
    /// The `.ocp` text has errors.
    Source {
        /// Every diagnostic, rendered against the text.
        rendered: String,
        /// The diagnostics.
        diagnostics: Vec<ocp_dsl::Diagnostic>,
    },
    /// No problem of that name.
    NoProblem {
        /// The name asked for.
        wanted: String,
        /// The problems there are.
        available: Vec<String>,
    },
    /// The controller refused the problem or its settings.
    Problem {
        /// The problem.
        problem: String,
        /// Why.
        source: MpcError,
    },
}

impl SetupError {
    /// A setting out of range.
    pub fn invalid(what: &'static str, message: impl Into<String>) -> SetupError {
        SetupError::Invalid { what, message: message.into() }
    }
}

impl fmt::Display for SetupError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SetupError::Invalid { what, message } => write!(f, "--{what}: {message}"),
            SetupError::Model { model, source } => write!(f, "model {model}: {source}"),
            SetupError::Cost { problem, source } => write!(f, "problem {problem}: {source}"),
            SetupError::QuadraticCost { problem, source } => write!(f, "problem {problem}: {source}"),
            SetupError::Problem { problem, source } => write!(f, "problem {problem}: {source}"),
            SetupError::Source { rendered, .. } => f.write_str(rendered),
            SetupError::NoProblem { wanted, available } => {
                write!(f, "no problem `{wanted}` (problems: {})", available.join(", "))
            }
            SetupError::Disturbance { scenario, source } => write!(f, "scenario {scenario}: the disturbance: {source}"),
            SetupError::Plant(e) => write!(f, "the plant: {e}"),
            SetupError::Simulation(e) => write!(f, "the simulation: {e}"),
        }
    }
}

impl std::error::Error for SetupError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            SetupError::Invalid { .. } | SetupError::Source { .. } | SetupError::NoProblem { .. } => None,
            SetupError::Model { source, .. } => Some(source),
            SetupError::Cost { source, .. } => Some(source),
            SetupError::QuadraticCost { source, .. } => Some(source),
            SetupError::Problem { source, .. } => Some(source),
            SetupError::Disturbance { source, .. } => Some(source),
            SetupError::Plant(e) | SetupError::Simulation(e) => Some(e),
        }
    }
}
