//! The controllers' error ([`MpcError`]: why a controller or a problem cannot be built, or a step
//! cannot run) and the GPU rollout engine's ([`GpuError`], which `MpcError::Gpu` carries; defined
//! here, without the `gpu` feature too, so that the controller interface depends on no engine).

use ocp_cas::TapeError;
use ocp_runtime::ModelError;
use std::fmt;

/// Why a problem cannot be formulated.
#[derive(Clone, Debug, PartialEq)]
pub enum MpcError {
    /// A vector or matrix has the wrong size.
    Dimension {
        /// Which.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Found length.
        found: usize,
    },
    /// NaN or infinite data.
    NotFinite(&'static str),
    /// A bound with lo > hi.
    EmptyBound {
        /// State or input.
        what: &'static str,
        /// Component.
        index: usize,
    },
    /// The parameterization does not fit the horizon.
    Parameterization(String),
    /// The cost is not convex (a negative curvature direction).
    NotConvex(String),
    /// A setting is out of range.
    Setting(String),
    /// The model failed to evaluate.
    Model(ModelError),
    /// A cost Tape failed to evaluate.
    Tape(TapeError),
    /// The GPU rollout engine failed.
    Gpu(GpuError),
    /// Every candidate the search tried diverged (what: every MPPI rollout, every DP grid node).
    Diverged(&'static str),
    /// A worker thread panicked while it stepped the model.
    WorkerPanicked,
}

impl From<ModelError> for MpcError {
    fn from(e: ModelError) -> MpcError {
        MpcError::Model(e)
    }
}

impl From<TapeError> for MpcError {
    fn from(e: TapeError) -> MpcError {
        MpcError::Tape(e)
    }
}

impl From<GpuError> for MpcError {
    fn from(e: GpuError) -> MpcError {
        MpcError::Gpu(e)
    }
}

impl fmt::Display for MpcError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MpcError::Dimension { what, expected, found } => {
                write!(f, "{what} has {found} entries, expected {expected}")
            }
            MpcError::NotFinite(what) => write!(f, "{what} contains NaN or infinite values"),
            MpcError::EmptyBound { what, index } => {
                write!(f, "the bounds of {what} {index} are empty or NaN (need lo ≤ hi)")
            }
            MpcError::Parameterization(s) => write!(f, "input parameterization: {s}"),
            MpcError::NotConvex(s) => write!(f, "the cost is not convex: {s}"),
            MpcError::Setting(s) => f.write_str(s),
            MpcError::Model(e) => write!(f, "model: {e}"),
            MpcError::Tape(e) => write!(f, "cost: {e}"),
            MpcError::Gpu(e) => write!(f, "{e}"),
            MpcError::Diverged(what) => write!(f, "{what} diverged"),
            MpcError::WorkerPanicked => f.write_str("a worker thread panicked while stepping the model"),
        }
    }
}

impl std::error::Error for MpcError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            MpcError::Model(e) => Some(e),
            MpcError::Tape(e) => Some(e),
            MpcError::Gpu(e) => Some(e),
            _ => None,
        }
    }
}

/// Why the GPU rollout engine could not be created, or failed while it ran.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum GpuError {
    /// No GPU adapter (not even a software one such as lavapipe) is available.
    NoAdapter(String),
    /// The adapter did not give a device.
    Device(String),
    /// The shader or a pipeline was rejected (validation or driver compilation).
    Shader(String),
    /// The rollout shader description is inconsistent (sizes, entry points, workgroup size).
    Invalid(String),
    /// The device failed while it ran (lost, timed out, a read-back failed, the driver cut the
    /// rollout loops short): wgpu's or the engine's account of it. The engine stays failed.
    Lost(String),
}

impl fmt::Display for GpuError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            GpuError::NoAdapter(s) => write!(
                f,
                "no GPU adapter found ({s}); install a Vulkan driver (e.g. Mesa's lavapipe: \
                 apt-get install mesa-vulkan-drivers libvulkan1) or use the CPU engine"
            ),
            GpuError::Device(s) => write!(f, "the GPU adapter gave no device: {s}"),
            GpuError::Shader(s) => write!(f, "the rollout shader was rejected: {s}"),
            GpuError::Invalid(s) => write!(f, "invalid rollout shader: {s}"),
            GpuError::Lost(s) => write!(f, "gpu: {s}"),
        }
    }
}

impl std::error::Error for GpuError {}
