//! `shaders/loss.wgsl`, the twin of `cpu::loss_step::loss_forward_backward`: the geometry and the losses
//! of a training step, forward and backward down to `dL/dX_N`, in one kernel over (frame, joint)
//! (`loss_forward_backward`), and the fixed-order sum of their terms (`reduce_terms`). The batch's
//! tensors are packed into a few bindings ([`Packing`]) so that the kernel binds 7 storage buffers.

use bytemuck::{Pod, Zeroable};

use super::{bindings, Dispatch, KernelId, KernelSpec, Kernels};
use crate::gpu::context::Context;
use crate::gpu::kernel::groups_1d;
use crate::gpu::shaders::Shader;

/// Invocations per workgroup of `loss_forward_backward` (`override WG`); `reduce_terms` is one
/// workgroup of its own fixed size.
pub const WG: u32 = 64;

/// WGSL `struct LossParams`, same fields in this order.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct LossParams {
    pub frames: u32,
    pub views: u32,
    pub joints: u32,
    /// 0 = scaled orthographic, 1 = perspective.
    pub projection: u32,
    /// Huber threshold: in px for `L_R`, in the length unit for `L_M`, `L_S`.
    pub delta: f32,
    pub min_depth: f32,
    pub detach_mean: u32,
    /// 0 = weak, 1 = strong.
    pub supervision: u32,
    pub lambda: f32,
    /// `1 / N_M`, `1 / N_R`, `1 / N_S`, each 0 when its count is 0.
    pub inv_n_m: f32,
    pub inv_n_r: f32,
    pub inv_n_s: f32,
    /// `dL/dL_M`, `dL/dL_R`, `dL/dL_S` of the step's supervision (`loss_counts::term_gradients`).
    pub dl_m: f32,
    pub dl_r: f32,
    pub dl_s: f32,
    /// `s` of the 3D terms `L_M`, `L_S`: `H(s r)` on residuals `r` in mm (`LengthUnit::per_mm`).
    pub length_scale: f32,
    /// Where the packed tensors start in their bindings, in floats ([`Packing`]).
    pub sigma_offset: u32,
    pub trans_offset: u32,
    pub intr_offset: u32,
    pub root_offset: u32,
    pub vis_offset: u32,
    pub target3d_offset: u32,
    pub target_w_offset: u32,
}

/// Where each tensor of a batch of `frames x views` samples and `joints` joints starts in the
/// binding it shares, in floats: the one place the layout of the packed bindings is written (the
/// shader reads the offsets from the uniform).
///
/// # Shapes (F frames, S samples, J joints, P = S J)
/// - `out_stats`: mu (3J) at 0, sigma (3J) at `sigma`
/// - `rig`: rot (S, 3, 3) at 0, trans (S, 3) at `trans`, intr (S, 3, 3) at `intr`, root (F, 3) at `root`;
///   `rig_len` floats in all
/// - `targets`: x2d (S, J, 2) at 0, vis (S, J) at `vis`, target3d (S, J, 3) at `target3d`,
///   target_w (S, J) at `target_w`; `targets_len` floats in all
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Packing {
    pub sigma: usize,
    pub trans: usize,
    pub intr: usize,
    pub root: usize,
    pub rig_len: usize,
    pub vis: usize,
    pub target3d: usize,
    pub target_w: usize,
    pub targets_len: usize,
}

impl Packing {
    pub fn new(frames: usize, views: usize, joints: usize) -> Packing {
        let (s, p) = (frames * views, frames * views * joints);
        Packing {
            sigma: 3 * joints,
            trans: 9 * s,
            intr: 12 * s,
            root: 21 * s,
            rig_len: 21 * s + 3 * frames,
            vis: 2 * p,
            target3d: 3 * p,
            target_w: 6 * p,
            targets_len: 7 * p,
        }
    }
}

bindings! {
    /// `loss_forward_backward`: the partial terms (3, P) and dX_N (S, 3J) from X_N (S, 3J), every
    /// element of dX_N written (no clearing needed).
    LossForwardBackward {
        params: 0 Uniform,
        /// X_N (S, 3J), the network's output
        x_n: 1 Read,
        /// mu, sigma
        out_stats: 2 Read,
        /// (F, V)
        view_mask: 3 Read,
        /// rot, trans, intr, root
        rig: 4 Read,
        /// x2d, vis, target3d, target_w
        targets: 5 Read,
        /// dL/dX_N (S, 3J)
        dx_n: 6 ReadWrite,
        /// (3, P)
        partial: 7 ReadWrite,
    }
}

bindings! {
    /// `reduce_terms`: terms (4) = (l_m, l_r, l, l_s) from the partial terms (3, P).
    ReduceTerms {
        params: 0 Uniform,
        partial_in: 8 Read,
        terms: 9 ReadWrite,
    }
}

pub const FORWARD_BACKWARD: KernelSpec = KernelSpec {
    shader: Shader::Loss,
    entry: "loss_forward_backward",
    slots: LossForwardBackward::SLOTS,
    overrides: &[("WG", WG)],
    product: false,
};
pub const REDUCE_TERMS: KernelSpec = KernelSpec {
    shader: Shader::Loss,
    entry: "reduce_terms",
    slots: ReduceTerms::SLOTS,
    overrides: &[],
    product: false,
};

/// One invocation per (frame, joint) of up to `frames x joints`: the capacity, so that the
/// dispatch is made once (invocations past the batch's pairs return at once).
pub fn loss_forward_backward(
    k: &Kernels,
    ctx: &Context,
    b: LossForwardBackward,
    frames: usize,
    joints: usize,
) -> Dispatch {
    k.dispatch(ctx, KernelId::LossForwardBackward, &b.resources(), groups_1d(frames * joints, WG))
}

/// One workgroup.
pub fn reduce_terms(k: &Kernels, ctx: &Context, b: ReduceTerms) -> Dispatch {
    k.dispatch(ctx, KernelId::ReduceTerms, &b.resources(), [1, 1, 1])
}
