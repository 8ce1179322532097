//! `shaders/batchnorm.wgsl`, the twin of `cpu/batchnorm.rs` fused with `cpu/activation.rs`: batch
//! norm, ReLU and inverted dropout in one pass forward (z -> a) and one backward (da -> dz), one
//! invocation per feature; at the end of a residual block (`BatchnormDims::residual`) the same
//! forward also writes h_{k+1} (`cpu/residual.rs`'s `residual_forward`). gamma and beta share one binding, as do dgamma and
//! dbeta, and xhat is recomputed in the backward rather than stored, so that every entry point
//! binds at most 8 storage buffers.

use bytemuck::{Pod, Zeroable};

use super::{bindings, Dispatch, KernelId, KernelSpec, Kernels};
use crate::gpu::context::Context;
use crate::gpu::kernel::groups_1d;
use crate::gpu::shaders::Shader;

/// Invocations per workgroup of every entry point (`override WG`), one per feature.
pub const WG: u32 = 64;

/// WGSL `struct BatchnormDims`.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub struct BatchnormDims {
    /// B
    pub rows: u32,
    /// H
    pub features: u32,
    pub eps: f32,
    pub momentum: f32,
    /// Where beta starts in the `affine` binding and dbeta in `dparams`, in floats: beta's offset
    /// from gamma's in the parameter layout.
    pub beta_offset: u32,
    /// 1: training normalises with the running statistics and keeps them (`cpu::batchnorm`,
    /// "Frozen"); the backward then has only the direct path.
    pub frozen: u32,
    /// 1: the last layer of a residual block; the forward also writes h_{k+1} = a + h_k
    /// (`hsum`, from `skip`). The backward ignores it.
    pub residual: u32,
    pub _pad: u32,
}

/// WGSL `struct DropoutUniform`: one per dropout layer, read in training only.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub struct DropoutUniform {
    /// Which dropout layer, part of the hash counter.
    pub layer: u32,
    /// An element is dropped when its hash is below `p * 2^32`.
    pub threshold: u32,
    /// `1 / (1 - p)`.
    pub scale: f32,
    pub _pad: u32,
}

/// WGSL `struct StepUniform`: the dropout seed and step of a training step, shared by every layer.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub struct StepUniform {
    pub seed: u32,
    pub step: u32,
    pub _pad: [u32; 2],
}

bindings! {
    /// `batchnorm_forward_train`, the statistics over the real rows of `row_mask`; at the end of
    /// a residual block (`dims.residual = 1`) also hsum = a + skip. Binds 8 storage buffers.
    /// Shapes: z, a (B, H); row_mask (B); affine (gamma, beta) (H) each; stats, running (2, H);
    /// skip, hsum (B, H).
    BatchnormForwardTrain {
        dims: 0 Uniform,
        dropout: 1 Uniform,
        step: 2 Uniform,
        z: 3 Read,
        /// gamma at [0, H), beta at [beta_offset, beta_offset + H)
        affine: 4 Read,
        /// [mean; invstd] of this batch
        stats: 7 ReadWrite,
        /// [running mean; running variance], updated
        running: 8 ReadWrite,
        a: 9 ReadWrite,
        /// 1 = real row, 0 = padding view (B)
        row_mask: 20 Read,
        /// h_k (B, H); with `dims.residual = 0` a stand-in, never read
        skip: 18 Read,
        /// h_{k+1} (B, H); with `dims.residual = 0` a stand-in, never written
        hsum: 19 ReadWrite,
    }
}

bindings! {
    /// `batchnorm_forward_eval`: with the running statistics, no dropout; skip and hsum as in
    /// training.
    BatchnormForwardEval {
        dims: 0 Uniform,
        z: 3 Read,
        affine: 4 Read,
        a: 9 ReadWrite,
        running_in: 10 Read,
        skip: 18 Read,
        hsum: 19 ReadWrite,
    }
}

bindings! {
    /// `batchnorm_backward`: from da (B, H) to dz (B, H), dgamma and dbeta (H), the ReLU and
    /// dropout mask read from a, xhat recomputed from the forward's z (B, H) and stats, with the
    /// forward's row_mask (B).
    BatchnormBackward {
        dims: 0 Uniform,
        dropout: 1 Uniform,
        z: 3 Read,
        /// gamma is read (beta is not)
        affine: 4 Read,
        da: 11 Read,
        a_in: 12 Read,
        stats_in: 14 Read,
        dz: 15 ReadWrite,
        /// dgamma at [0, H), dbeta at [beta_offset, beta_offset + H)
        dparams: 16 ReadWrite,
        row_mask: 20 Read,
    }
}

const fn spec(
    entry: &'static str,
    slots: &'static [(u32, crate::gpu::kernel::Binding)],
) -> KernelSpec {
    KernelSpec { shader: Shader::BatchNorm, entry, slots, overrides: &[("WG", WG)], product: false }
}
pub const FORWARD_TRAIN: KernelSpec = spec("batchnorm_forward_train", BatchnormForwardTrain::SLOTS);
pub const FORWARD_EVAL: KernelSpec = spec("batchnorm_forward_eval", BatchnormForwardEval::SLOTS);
pub const BACKWARD: KernelSpec = spec("batchnorm_backward", BatchnormBackward::SLOTS);

fn groups(d: BatchnormDims) -> [u32; 3] {
    groups_1d(d.features as usize, WG)
}

pub fn batchnorm_forward_train(
    k: &Kernels,
    ctx: &Context,
    b: BatchnormForwardTrain,
    d: BatchnormDims,
) -> Dispatch {
    k.dispatch(ctx, KernelId::BatchnormForwardTrain, &b.resources(), groups(d))
}

pub fn batchnorm_forward_eval(
    k: &Kernels,
    ctx: &Context,
    b: BatchnormForwardEval,
    d: BatchnormDims,
) -> Dispatch {
    k.dispatch(ctx, KernelId::BatchnormForwardEval, &b.resources(), groups(d))
}

pub fn batchnorm_backward(
    k: &Kernels,
    ctx: &Context,
    b: BatchnormBackward,
    d: BatchnormDims,
) -> Dispatch {
    k.dispatch(ctx, KernelId::BatchnormBackward, &b.resources(), groups(d))
}
