//! The GPU backend: a wgpu runtime and WGSL kernels for every op of the training step.

pub mod backend;
pub mod buffers;
pub mod context;
pub mod kernel;
pub mod kernels;
pub mod loss;
pub mod mlp;
pub mod shaders;
pub mod tiles;
pub mod uploads;

pub use backend::GpuBackend;
pub use context::Context;
