//! `shaders/adam.wgsl`, the twin of `cpu/adam.rs`: one Adam step over the flat parameter buffer,
//! one vec4 per invocation.

use bytemuck::{Pod, Zeroable};

use super::{bindings, Dispatch, KernelId, KernelSpec, Kernels};
use crate::backend::AdamHyper;
use crate::gpu::context::Context;
use crate::gpu::kernel::groups_1d;
use crate::gpu::shaders::Shader;

/// Invocations per workgroup (`override WG`), each updating four parameters.
pub const WG: u32 = 256;

/// WGSL `struct AdamUniform`.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub struct AdamUniform {
    pub n: u32,
    pub _pad: [u32; 3],
    pub lr: f32,
    pub beta1: f32,
    pub beta2: f32,
    pub eps: f32,
    pub weight_decay: f32,
    pub bc1: f32,
    pub bc2: f32,
    pub _pad1: f32,
}

impl AdamUniform {
    /// The uniform of Adam step `t` (1-based) over `n` parameters, a multiple of 4 (the kernel
    /// updates vec4s).
    pub fn new(hp: &AdamHyper, t: u32, n: usize) -> Self {
        assert!(n.is_multiple_of(4), "Adam runs over vec4s: {n} parameters is not a multiple of 4");
        let (bc1, bc2) = hp.bias_corrections(t);
        AdamUniform {
            n: n as u32,
            _pad: [0; 3],
            lr: hp.lr,
            beta1: hp.beta1,
            beta2: hp.beta2,
            eps: hp.eps,
            weight_decay: hp.weight_decay,
            bc1,
            bc2,
            _pad1: 0.0,
        }
    }
}

bindings! {
    /// `adam_step`.  Shapes: params, grads, m, v (P), P a multiple of 4.
    AdamStep {
        hp: 0 Uniform,
        params: 1 ReadWrite,
        grads: 2 Read,
        m: 3 ReadWrite,
        v: 4 ReadWrite,
    }
}

pub const STEP: KernelSpec = KernelSpec {
    shader: Shader::Adam,
    entry: "adam_step",
    slots: AdamStep::SLOTS,
    overrides: &[("WG", WG)],
    product: false,
};

/// The step over `params` (P) floats: P / 4 invocations.
pub fn adam_step(k: &Kernels, ctx: &Context, b: AdamStep, params: usize) -> Dispatch {
    k.dispatch(ctx, KernelId::AdamStep, &b.resources(), groups_1d(params / 4, WG))
}
