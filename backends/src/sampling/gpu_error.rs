//! Why the GPU rollout engine failed ([`GpuError`]): defined without the `gpu` feature too, since
//! the controllers' error ([`crate::control::MpcError::Gpu`]) carries it.

use std::fmt;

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
