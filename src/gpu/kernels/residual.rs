//! `shaders/residual.wgsl`, the twin of `cpu/residual.rs`: the skip connection where the device
//! cannot run the batch-norm kernel that fuses it (`batchnorm_residual_forward_*`), and its
//! backward, dskip = dbranch + dh.

use bytemuck::{Pod, Zeroable};

use super::{bindings, Dispatch, KernelSpec, Kernels, MlpKernel, Tiling};
use crate::gpu::context::Context;
use crate::gpu::kernel::groups_1d;
use crate::gpu::shaders::Shader;

/// Invocations per workgroup (`override WG`), one per element.
pub const WG: u32 = 256;

/// WGSL `struct ResidualParams`.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub struct ResidualParams {
    /// Elements, B * H.
    pub n: u32,
    pub _pad: [u32; 3],
}

bindings! {
    /// `residual_forward` (out = branch + skip) and `residual_backward` (dskip = dbranch + dh):
    /// the same elementwise sum.  Shapes: a, b, out (B, H).
    Residual {
        params: 0 Uniform,
        a: 1 Read,
        b: 2 Read,
        out: 3 ReadWrite,
    }
}

pub const FORWARD: KernelSpec =
    KernelSpec { shader: Shader::Residual, entry: "residual_forward", slots: Residual::SLOTS, overrides: &[("WG", WG)], tiling: Tiling::None };
pub const BACKWARD: KernelSpec =
    KernelSpec { shader: Shader::Residual, entry: "residual_backward", slots: Residual::SLOTS, overrides: &[("WG", WG)], tiling: Tiling::None };

pub fn residual_forward(k: &Kernels, ctx: &Context, b: Residual, p: ResidualParams) -> Dispatch {
    k.dispatch(ctx, MlpKernel::ResidualForward, &b.resources(), groups_1d(p.n as usize, WG))
}

pub fn residual_backward(k: &Kernels, ctx: &Context, b: Residual, p: ResidualParams) -> Dispatch {
    k.dispatch(ctx, MlpKernel::ResidualBackward, &b.resources(), groups_1d(p.n as usize, WG))
}
