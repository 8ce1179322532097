//! `shaders/residual.wgsl`, the twin of `cpu::residual::residual_backward`: the backward of a skip
//! connection, dskip = dbranch + dh. Its forward sum is fused into the batch-norm kernel of the
//! block's last layer (`batchnorm_forward_*` with `BatchnormDims::residual`).

use bytemuck::{Pod, Zeroable};

use super::{bindings, Dispatch, KernelId, KernelSpec, Kernels};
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
    /// `residual_backward`: out = a + b, dskip = dbranch + dh.  Shapes: a, b, out (B, H).
    ResidualBackward {
        params: 0 Uniform,
        a: 1 Read,
        b: 2 Read,
        out: 3 ReadWrite,
    }
}

pub const BACKWARD: KernelSpec = KernelSpec {
    shader: Shader::Residual,
    entry: "residual_backward",
    slots: ResidualBackward::SLOTS,
    overrides: &[("WG", WG)],
    product: false,
};

pub fn residual_backward(
    k: &Kernels,
    ctx: &Context,
    b: ResidualBackward,
    p: ResidualParams,
) -> Dispatch {
    k.dispatch(ctx, KernelId::ResidualBackward, &b.resources(), groups_1d(p.n as usize, WG))
}
