//! CPU reference ops: plain loops, one function per op and pass. This is the specification the GPU
//! kernels are tested against.

pub mod geometry;
pub mod loss;
