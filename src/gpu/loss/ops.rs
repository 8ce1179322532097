//! What each loss kernel is: its shader, entry point, thread grid and bindings, the uniform they
//! all read, and the order `encode` runs them in. `LossKernels` builds from this table.

use bytemuck::{Pod, Zeroable};

use crate::gpu::kernel::Binding;
use crate::gpu::shaders::Shader;

/// Invocations per workgroup of every loss kernel except `reduce_terms` (one workgroup of its
/// own fixed size): the shaders' `override WG`.
pub const WG: u32 = 64;

/// The uniform of both loss shaders: WGSL `struct LossParams` (`loss_common.wgsl`), same fields in this order.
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
    /// Upstream gradients of the three losses used by their backward kernels.
    pub dl_m: f32,
    pub dl_r: f32,
    pub dl_s: f32,
    /// Element count of the elementwise Huber kernels.
    pub count: u32,
    /// `s` of the 3D terms `L_M`, `L_S`: `H(s r)` on residuals `r` in mm (`LengthUnit::per_mm`).
    pub length_scale: f32,
}

/// One kernel of the loss; `encode_ops` runs any sequence of them (tests run them one at a time).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LossOp {
    UnnormalizeForward,
    UnnormalizeBackward,
    RotateToWorldForward,
    RotateToWorldBackward,
    MeanPoseForward,
    MeanPoseBackward,
    ReprojectForward,
    ReprojectBackward,
    ConsistencyForward,
    ConsistencyBackward,
    ReprojectionLossForward,
    ReprojectionLossBackward,
    StrongLossForward,
    StrongLossBackward,
    ReduceTerms,
    /// Every op of the step's forward and backward for one (frame, joint), in one kernel
    /// (`geometry.wgsl`); writes the partial terms and dX_N. Needs 14 storage buffers per stage.
    FrameLoss,
}

/// Storage buffers `FrameLoss` binds in one stage (the portable default is 8).
pub const FRAME_LOSS_STORAGE_BUFFERS: u32 = 14;

/// The forward of either supervision: all four terms are computed, for monitoring.
pub(super) const FORWARD: &[LossOp] = &[
    LossOp::UnnormalizeForward,
    LossOp::RotateToWorldForward,
    LossOp::MeanPoseForward,
    LossOp::ConsistencyForward,
    LossOp::ReprojectForward,
    LossOp::ReprojectionLossForward,
    LossOp::StrongLossForward,
    LossOp::ReduceTerms,
];
pub(super) const WEAK_BACKWARD: &[LossOp] = &[
    LossOp::ReprojectionLossBackward,
    LossOp::ReprojectBackward,
    LossOp::ConsistencyBackward,
    LossOp::MeanPoseBackward,
    LossOp::RotateToWorldBackward,
    LossOp::UnnormalizeBackward,
];
pub(super) const STRONG_BACKWARD: &[LossOp] = &[LossOp::StrongLossBackward, LossOp::UnnormalizeBackward];

/// Which buffer a binding slot takes.
#[derive(Debug, Clone, Copy)]
pub(super) enum Res {
    Params,
    Mu,
    Sigma,
    ViewMask,
    X2d,
    Vis,
    Rot,
    Trans,
    Intr,
    Root,
    Target3d,
    TargetW,
    X,
    W,
    Wbar,
    Xbar,
    Partial,
    Terms,
    Dx,
    Dw,
    Dwbar,
    Dxbar,
    /// The caller's network output (S, 3J) and its gradient (S, 3J).
    XN,
    DxN,
}

/// Over how many elements an op's threads run.
#[derive(Debug, Clone, Copy)]
pub(super) enum Grid {
    /// (S, 3J) coordinates
    Coords,
    /// (S, J) sample-joint pairs
    Pairs,
    /// (F, J) frame-joint pairs: the ops that sum over views
    FrameJoints,
    /// one workgroup
    Single,
}

use Binding::{Read as R, ReadWrite as RW, Uniform as U};

/// Shader, entry point, thread grid and bindings (WGSL binding number, use, buffer) of each op.
pub(super) fn spec(op: LossOp) -> (Shader, &'static str, Grid, &'static [(u32, Binding, Res)]) {
    use Res::*;
    use Shader::{Geometry as G, Loss as L};
    match op {
        LossOp::UnnormalizeForward => (
            G,
            "unnormalize_forward",
            Grid::Coords,
            &[(0, U, Params), (1, R, XN), (2, R, Mu), (3, R, Sigma), (16, RW, X)],
        ),
        LossOp::UnnormalizeBackward => {
            (G, "unnormalize_backward", Grid::Coords, &[(0, U, Params), (3, R, Sigma), (12, R, Dx), (20, RW, DxN)])
        }
        LossOp::RotateToWorldForward => {
            (G, "rotate_to_world_forward", Grid::Pairs, &[(0, U, Params), (5, R, Rot), (9, R, X), (17, RW, W)])
        }
        LossOp::RotateToWorldBackward => {
            (G, "rotate_to_world_backward", Grid::Pairs, &[(0, U, Params), (5, R, Rot), (13, R, Dw), (21, RW, Dx)])
        }
        LossOp::MeanPoseForward => {
            (G, "mean_pose_forward", Grid::FrameJoints, &[(0, U, Params), (4, R, ViewMask), (10, R, W), (18, RW, Wbar)])
        }
        LossOp::MeanPoseBackward => {
            (G, "mean_pose_backward", Grid::Pairs, &[(0, U, Params), (4, R, ViewMask), (14, R, Dwbar), (22, RW, Dw)])
        }
        LossOp::ReprojectForward => (
            G,
            "reproject_forward",
            Grid::Pairs,
            &[
                (0, U, Params),
                (4, R, ViewMask),
                (5, R, Rot),
                (6, R, Trans),
                (7, R, Intr),
                (8, R, Root),
                (11, R, Wbar),
                (19, RW, Xbar),
            ],
        ),
        LossOp::ReprojectBackward => (
            G,
            "reproject_backward",
            Grid::FrameJoints,
            &[
                (0, U, Params),
                (4, R, ViewMask),
                (5, R, Rot),
                (6, R, Trans),
                (7, R, Intr),
                (8, R, Root),
                (11, R, Wbar),
                (15, R, Dxbar),
                (23, RW, Dwbar),
            ],
        ),
        LossOp::ConsistencyForward => (
            L,
            "consistency_forward",
            Grid::Pairs,
            &[(0, U, Params), (1, R, ViewMask), (4, R, W), (5, R, Wbar), (11, RW, Partial)],
        ),
        LossOp::ConsistencyBackward => (
            L,
            "consistency_backward",
            Grid::FrameJoints,
            &[(0, U, Params), (1, R, ViewMask), (4, R, W), (5, R, Wbar), (13, RW, Dw), (14, RW, Dwbar)],
        ),
        LossOp::ReprojectionLossForward => (
            L,
            "reprojection_loss_forward",
            Grid::Pairs,
            &[(0, U, Params), (1, R, ViewMask), (2, R, Vis), (6, R, Xbar), (7, R, X2d), (11, RW, Partial)],
        ),
        LossOp::ReprojectionLossBackward => (
            L,
            "reprojection_loss_backward",
            Grid::Pairs,
            &[(0, U, Params), (1, R, ViewMask), (2, R, Vis), (6, R, Xbar), (7, R, X2d), (15, RW, Dxbar)],
        ),
        LossOp::StrongLossForward => (
            L,
            "strong_loss_forward",
            Grid::Pairs,
            &[(0, U, Params), (1, R, ViewMask), (3, R, TargetW), (8, R, X), (9, R, Target3d), (11, RW, Partial)],
        ),
        LossOp::StrongLossBackward => (
            L,
            "strong_loss_backward",
            Grid::Pairs,
            &[(0, U, Params), (1, R, ViewMask), (3, R, TargetW), (8, R, X), (9, R, Target3d), (16, RW, Dx)],
        ),
        LossOp::ReduceTerms => (L, "reduce_terms", Grid::Single, &[(0, U, Params), (10, R, Partial), (12, RW, Terms)]),
        LossOp::FrameLoss => (
            G,
            "frame_loss",
            Grid::FrameJoints,
            &[
                (0, U, Params),
                (1, R, XN),
                (2, R, Mu),
                (3, R, Sigma),
                (4, R, ViewMask),
                (5, R, Rot),
                (6, R, Trans),
                (7, R, Intr),
                (8, R, Root),
                (20, RW, DxN),
                (24, R, X2d),
                (25, R, Vis),
                (26, R, Target3d),
                (27, R, TargetW),
                (28, RW, Partial),
            ],
        ),
    }
}

pub(super) const ALL_OPS: &[LossOp] = &[
    LossOp::UnnormalizeForward,
    LossOp::UnnormalizeBackward,
    LossOp::RotateToWorldForward,
    LossOp::RotateToWorldBackward,
    LossOp::MeanPoseForward,
    LossOp::MeanPoseBackward,
    LossOp::ReprojectForward,
    LossOp::ReprojectBackward,
    LossOp::ConsistencyForward,
    LossOp::ConsistencyBackward,
    LossOp::ReprojectionLossForward,
    LossOp::ReprojectionLossBackward,
    LossOp::StrongLossForward,
    LossOp::StrongLossBackward,
    LossOp::ReduceTerms,
    LossOp::FrameLoss,
];

