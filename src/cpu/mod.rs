//! The CPU reference: one plain function per op and pass (`<op>_forward` / `<op>_backward`),
//! composed into the whole network and the losses. It is the specification the GPU kernels are
//! tested against.

pub mod activation;
pub mod adam;
pub mod batchnorm;
pub mod geometry;
pub mod linear;
pub mod loss;
pub mod loss_step;
pub mod mlp;
pub mod par;
pub mod residual;
mod spare;

pub use mlp::CpuBackend;
