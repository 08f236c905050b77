//! The layout of the rollout shader's data buffer (binding 3, see the [module docs](super)), defined
//! in the runtime, where the engine reads it too.

pub use ocp_runtime::gpu::{data_layout, DataLayout};
