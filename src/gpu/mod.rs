//! The GPU backend: a wgpu runtime and WGSL kernels for every op of the training step.

pub mod backend;
pub mod buffers;
pub mod context;
pub mod kernel;
pub mod kernels;
pub mod linear_path;
pub mod loss;
pub mod memory;
pub mod mlp;
mod packed;
mod plan;
pub mod shaders;

pub use backend::GpuBackend;
pub use context::Context;
pub use linear_path::LinearPath;
