//! The losses that replace 3D ground truth, CPU reference: Huber, the multi-view consistency loss
//! `L_M`, the re-projection loss `L_R`, the strong baseline `L_S`, and their composition into one
//! forward + backward ([`loss_forward_backward`]). One function per op and pass; a backward
//! accumulates (`+=`) into its input gradients. Each loss is a mean over its weighted terms:
//!
//! ```text
//! L_M = sum_f sum_i m_i sum_j sum_c H(s (Wbar_jc - W_ijc))      / N_M,  N_M = 3 J sum_f n_f
//! L_R = sum_f sum_i m_i sum_j v_ij sum_c H(xbar_ijc - x_ijc)    / N_R,  N_R = 2 sum m_i v_ij
//! L_S = sum_f sum_i m_i sum_j v3_ij sum_c H(s (X_ijc - Xgt_ijc)) / N_S,  N_S = 3 sum m_i v3_ij
//! L   = lambda L_M + (1 - lambda) L_R
//! ```
//! The 3D residuals are in mm; `s` (`LengthUnit::per_mm`, [`ScaledHuber`]) expresses them in the
//! config's `length_unit`, so `L_M`, `L_S` and their `delta` are in that unit. `L_R` is in px.
//! A zero denominator (nothing visible) gives a loss of 0 and a zero gradient, not NaN. A term
//! whose weight is 0 is skipped, not multiplied by 0, so a NaN in padding cannot leak.

use super::geometry::{self, Cameras, Dims, Real};
use crate::data::batching::batch::Batch;
use crate::error::Result;
pub use crate::loss_config::{check_loss_inputs, LossConfig, LossTerms, Projection, Supervision};
use crate::loss_counts;
pub use crate::loss_counts::{inv_count, total_backward};

/// Huber loss `H(r) = r^2 / 2` for `|r| <= delta`, else `delta (|r| - delta / 2)`.
pub fn huber<T: Real>(r: T, delta: T) -> T {
    let a = r.abs();
    if a <= delta {
        T::from_f32(0.5) * r * r
    } else {
        delta * (a - T::from_f32(0.5) * delta)
    }
}

/// `H'(r) = r` for `|r| <= delta`, else `delta sign(r)`: the residual clipped to `[-delta, delta]`.
pub fn huber_derivative<T: Real>(r: T, delta: T) -> T {
    r.max(-delta).min(delta)
}

/// Huber's loss of a residual re-expressed in another unit: `H_delta(scale r)`. The 3D terms use
/// `scale = LengthUnit::per_mm` on residuals in mm (so `delta` is in the length unit); `L_R` uses
/// [`ScaledHuber::unscaled`] on px.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScaledHuber<T> {
    pub delta: T,
    pub scale: T,
}

impl<T: Real> ScaledHuber<T> {
    /// `H_delta(r)`: the residual is already in the loss's unit.
    pub fn unscaled(delta: T) -> Self {
        ScaledHuber { delta, scale: T::one() }
    }

    /// `H_delta(scale r)`.
    pub fn value(self, r: T) -> T {
        huber(self.scale * r, self.delta)
    }

    /// `d/dr H_delta(scale r) = scale H'_delta(scale r)`.
    pub fn derivative(self, r: T) -> T {
        self.scale * huber_derivative(self.scale * r, self.delta)
    }
}

/// `y = H(r)` elementwise.  Shapes: `r`, `y`: (N).
pub fn huber_forward<T: Real>(r: &[T], delta: T, y: &mut [T]) {
    for k in 0..r.len() {
        y[k] = huber(r[k], delta);
    }
}

/// `dr += dy H'(r)` elementwise.  Shapes: `r`, `dy`, `dr`: (N).
pub fn huber_backward<T: Real>(r: &[T], dy: &[T], delta: T, dr: &mut [T]) {
    for k in 0..r.len() {
        dr[k] = dr[k] + dy[k] * huber_derivative(r[k], delta);
    }
}

/// `N_M = 3 J sum_f n_f` (see `loss_counts`).  Shapes: `view_mask`: (F, V).
pub fn consistency_count<T: Real>(view_mask: &[T], dims: Dims) -> T {
    loss_counts::consistency_count(view_mask, dims.joints)
}

/// `L_M`, the mean Huber distance of every real view's world-frame pose to the frame's mean pose,
/// in `h`'s unit (`w`, `wbar` are in mm).
///
/// # Shapes
/// - `w`: (F, V, J, 3);  `wbar`: (F, J, 3);  `view_mask`: (F, V)
pub fn consistency_forward<T: Real>(w: &[T], wbar: &[T], view_mask: &[T], dims: Dims, h: ScaledHuber<T>) -> T {
    let Dims { frames, views, joints } = dims;
    let mut sum = T::zero();
    for f in 0..frames {
        for i in 0..views {
            let m = view_mask[f * views + i];
            if m == T::zero() {
                continue;
            }
            for j in 0..joints {
                for c in 0..3 {
                    let res = wbar[(f * joints + j) * 3 + c] - w[((f * views + i) * joints + j) * 3 + c];
                    sum = sum + m * h.value(res);
                }
            }
        }
    }
    sum * inv_count(consistency_count(view_mask, dims))
}

/// Backward of `L_M` given `dl_m = dL/dL_M`, with `g = d/dr h(r)` at `r = Wbar - W`:
/// `dW_ij += -s m_i g_ij` and, unless `detach_mean`, `dWbar_j += s sum_i m_i g_ij`, `s = dl_m / N_M`.
/// The mean's own backward ([`geometry::mean_pose_backward`]) then carries `dWbar` to every view,
/// which gives docs/maths.md's ("Gradients") `m_i (-g_ij + (1/n) sum_k m_k g_kj)`.
///
/// # Shapes
/// - `w`, `dw`: (F, V, J, 3);  `wbar`, `dwbar`: (F, J, 3);  `view_mask`: (F, V)
#[allow(clippy::too_many_arguments)]
pub fn consistency_backward<T: Real>(
    dl_m: T,
    w: &[T],
    wbar: &[T],
    view_mask: &[T],
    dims: Dims,
    h: ScaledHuber<T>,
    detach_mean: bool,
    dw: &mut [T],
    dwbar: &mut [T],
) {
    let Dims { frames, views, joints } = dims;
    let s = dl_m * inv_count(consistency_count(view_mask, dims));
    for f in 0..frames {
        for i in 0..views {
            let m = view_mask[f * views + i];
            if m == T::zero() {
                continue;
            }
            for j in 0..joints {
                for c in 0..3 {
                    let eb = (f * joints + j) * 3 + c;
                    let e = ((f * views + i) * joints + j) * 3 + c;
                    let g = h.derivative(wbar[eb] - w[e]);
                    dw[e] = dw[e] - s * m * g;
                    if !detach_mean {
                        dwbar[eb] = dwbar[eb] + s * m * g;
                    }
                }
            }
        }
    }
}

/// `N_R = 2 sum m_i v_ij` (see `loss_counts`).  Shapes: `view_mask`: (F, V);  `vis`: (F, V, J).
pub fn reprojection_count<T: Real>(view_mask: &[T], vis: &[T], dims: Dims) -> T {
    loss_counts::reprojection_count(view_mask, vis, dims.joints)
}

/// `L_R`, the mean visibility-weighted Huber distance, in pixels, of the re-projected mean pose to
/// the input 2D detections.
///
/// # Shapes
/// - `xbar`, `x2d`: (F, V, J, 2) px;  `view_mask`: (F, V);  `vis`: (F, V, J)
pub fn reprojection_loss_forward<T: Real>(
    xbar: &[T],
    x2d: &[T],
    view_mask: &[T],
    vis: &[T],
    dims: Dims,
    delta: T,
) -> T {
    weighted_huber_sum(xbar, x2d, view_mask, vis, dims, 2, ScaledHuber::unscaled(delta)) * inv_count(reprojection_count(view_mask, vis, dims))
}

/// `dxbar += (dl_r / N_R) m_i v_ij H'(xbar - x)`.
///
/// # Shapes
/// - `xbar`, `x2d`, `dxbar`: (F, V, J, 2);  `view_mask`: (F, V);  `vis`: (F, V, J)
#[allow(clippy::too_many_arguments)]
pub fn reprojection_loss_backward<T: Real>(
    dl_r: T,
    xbar: &[T],
    x2d: &[T],
    view_mask: &[T],
    vis: &[T],
    dims: Dims,
    delta: T,
    dxbar: &mut [T],
) {
    let scale = dl_r * inv_count(reprojection_count(view_mask, vis, dims));
    weighted_huber_backward(scale, xbar, x2d, view_mask, vis, dims, 2, ScaledHuber::unscaled(delta), dxbar);
}

/// `N_S = 3 sum m_i v3_ij` (see `loss_counts`).  Shapes: `view_mask`: (F, V);  `target_w`: (F, V, J).
pub fn strong_count<T: Real>(view_mask: &[T], target_w: &[T], dims: Dims) -> T {
    loss_counts::strong_count(view_mask, target_w, dims.joints)
}

/// `L_S`, the mean weighted Huber distance of the camera-frame prediction to its 3D target, in
/// `h`'s unit.
///
/// # Shapes
/// - `x`, `target3d`: (F, V, J, 3) mm;  `view_mask`: (F, V);  `target_w`: (F, V, J)
pub fn strong_loss_forward<T: Real>(
    x: &[T],
    target3d: &[T],
    view_mask: &[T],
    target_w: &[T],
    dims: Dims,
    h: ScaledHuber<T>,
) -> T {
    weighted_huber_sum(x, target3d, view_mask, target_w, dims, 3, h) * inv_count(strong_count(view_mask, target_w, dims))
}

/// `dX += (dl_s / N_S) m_i v3_ij d/dr h(r)` at `r = X - Xgt`.
///
/// # Shapes
/// - `x`, `target3d`, `dx`: (F, V, J, 3);  `view_mask`: (F, V);  `target_w`: (F, V, J)
#[allow(clippy::too_many_arguments)]
pub fn strong_loss_backward<T: Real>(
    dl_s: T,
    x: &[T],
    target3d: &[T],
    view_mask: &[T],
    target_w: &[T],
    dims: Dims,
    h: ScaledHuber<T>,
    dx: &mut [T],
) {
    let scale = dl_s * inv_count(strong_count(view_mask, target_w, dims));
    weighted_huber_backward(scale, x, target3d, view_mask, target_w, dims, 3, h, dx);
}

/// `sum_i m_i sum_j w_ij sum_c h(pred_ijc - target_ijc)` over `coords` coordinates per joint:
/// the weighted sum behind both `L_R` (2D, weights = visibility) and `L_S` (3D, target weights).
///
/// # Shapes
/// - `pred`, `target`: (F, V, J, coords);  `view_mask`: (F, V);  `w`: (F, V, J)
fn weighted_huber_sum<T: Real>(pred: &[T], target: &[T], view_mask: &[T], w: &[T], dims: Dims, coords: usize, h: ScaledHuber<T>) -> T {
    let mut sum = T::zero();
    for s in 0..dims.samples() {
        for j in 0..dims.joints {
            let wt = view_mask[s] * w[s * dims.joints + j];
            if wt == T::zero() {
                continue;
            }
            for c in 0..coords {
                let e = (s * dims.joints + j) * coords + c;
                sum = sum + wt * h.value(pred[e] - target[e]);
            }
        }
    }
    sum
}

/// `dpred += scale m_i w_ij h'(pred - target)`, the backward of [`weighted_huber_sum`] times `scale`.
#[allow(clippy::too_many_arguments)]
fn weighted_huber_backward<T: Real>(
    scale: T,
    pred: &[T],
    target: &[T],
    view_mask: &[T],
    w: &[T],
    dims: Dims,
    coords: usize,
    h: ScaledHuber<T>,
    dpred: &mut [T],
) {
    for s in 0..dims.samples() {
        for j in 0..dims.joints {
            let wt = view_mask[s] * w[s * dims.joints + j];
            if wt == T::zero() {
                continue;
            }
            for c in 0..coords {
                let e = (s * dims.joints + j) * coords + c;
                dpred[e] = dpred[e] + scale * wt * h.derivative(pred[e] - target[e]);
            }
        }
    }
}

/// `L = lambda L_M + (1 - lambda) L_R`.
pub fn total_forward<T: Real>(lambda: T, l_m: T, l_r: T) -> T {
    lambda * l_m + (T::one() - lambda) * l_r
}

/// The batch arrays the losses read, borrowed and in the scalar type of the computation.
/// Shapes as on [`Batch`]; `target3d` and `target_w` are empty when the batch has no 3D targets.
#[derive(Debug, Clone, Copy)]
pub struct LossBatch<'a, T> {
    pub dims: Dims,
    pub view_mask: &'a [T], // (F, V)
    pub x2d: &'a [T],       // (F, V, J, 2) px
    pub vis: &'a [T],       // (F, V, J)
    pub cams: Cameras<'a, T>,
    pub root: &'a [T],     // (F, 3) world, mm
    pub target3d: &'a [T], // (F, V, J, 3) camera frame, mm
    pub target_w: &'a [T], // (F, V, J)
}

impl<'a> LossBatch<'a, f32> {
    pub fn from_batch(b: &'a Batch) -> Self {
        LossBatch {
            dims: Dims { frames: b.frames, views: b.views, joints: b.joints },
            view_mask: &b.view_mask,
            x2d: &b.x2d,
            vis: &b.vis,
            cams: Cameras { rot: &b.rot, trans: &b.trans, intr: &b.intr },
            root: &b.root,
            target3d: &b.target3d,
            target_w: &b.target_w,
        }
    }
}

/// Every intermediate of one loss evaluation, kept so a test can compare them one by one.
///
/// # Shapes
/// `x`, `w`: (F, V, J, 3);  `wbar`: (F, J, 3);  `xbar`: (F, V, J, 2)
#[derive(Debug, Clone)]
pub struct LossForward<T> {
    pub x: Vec<T>,
    pub w: Vec<T>,
    pub wbar: Vec<T>,
    pub xbar: Vec<T>,
    pub terms: LossTerms<T>,
}

/// The loss settings in the scalar type of the computation (the config holds f32; the f64 golden
/// check needs `lambda = 0.8` exactly, which f32 cannot hold).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings<T> {
    pub supervision: Supervision,
    pub projection: Projection,
    pub lambda: T,
    pub delta: T,
    /// `s` of the 3D terms: the length unit's length of one mm (`LengthUnit::per_mm`).
    pub length_scale: T,
    pub detach_mean: bool,
    pub min_depth: T,
}

impl<T: Real> Settings<T> {
    pub fn from_config(cfg: &LossConfig) -> Self {
        Settings {
            supervision: cfg.supervision,
            projection: cfg.projection,
            lambda: T::from_f32(cfg.lambda),
            delta: T::from_f32(cfg.delta),
            length_scale: T::from_f64(cfg.length_unit.per_mm()),
            detach_mean: cfg.detach_mean,
            min_depth: T::from_f32(cfg.min_depth_mm),
        }
    }

    /// The Huber of the 3D terms `L_M`, `L_S`: `delta` in the length unit, residuals in mm.
    pub fn huber_3d(&self) -> ScaledHuber<T> {
        ScaledHuber { delta: self.delta, scale: self.length_scale }
    }
}

/// The forward pass: un-normalise, rotate to the world frame, mean, `L_M`, re-project, `L_R`,
/// `L_S`, `L`. All four terms are computed whichever supervision is chosen (for monitoring); `l`
/// is the optimised one.  Shapes: `x_n`: (F*V, 3J);  `mu`, `sigma`: (3J).
pub fn losses_forward<T: Real>(
    cfg: &Settings<T>,
    b: &LossBatch<T>,
    x_n: &[T],
    mu: &[T],
    sigma: &[T],
) -> LossForward<T> {
    let dims = b.dims;
    let n3 = dims.samples() * dims.joints * 3;
    let delta = cfg.delta;
    let mut x = vec![T::zero(); n3]; // (F, V, J, 3)
    let mut w = vec![T::zero(); n3]; // (F, V, J, 3)
    let mut wbar = vec![T::zero(); dims.frames * dims.joints * 3]; // (F, J, 3)
    let mut xbar = vec![T::zero(); dims.samples() * dims.joints * 2]; // (F, V, J, 2)
    geometry::unnormalize_forward(x_n, mu, sigma, &mut x);
    geometry::rotate_to_world_forward(b.cams.rot, &x, dims.joints, &mut w);
    geometry::mean_pose_forward(&w, b.view_mask, dims, &mut wbar);
    let l_m = consistency_forward(&w, &wbar, b.view_mask, dims, cfg.huber_3d());
    let min_depth = cfg.min_depth;
    geometry::reproject_forward(&wbar, b.root, &b.cams, b.view_mask, dims, cfg.projection, min_depth, &mut xbar);
    let l_r = reprojection_loss_forward(&xbar, b.x2d, b.view_mask, b.vis, dims, delta);
    let l_s = if b.target3d.is_empty() {
        T::zero()
    } else {
        strong_loss_forward(&x, b.target3d, b.view_mask, b.target_w, dims, cfg.huber_3d())
    };
    let l = match cfg.supervision {
        Supervision::Weak => total_forward(cfg.lambda, l_m, l_r),
        Supervision::Strong => l_s,
    };
    LossForward { x, w, wbar, xbar, terms: LossTerms { l_m, l_r, l, l_s } }
}

/// The backward pass from `dL/dL = 1` to `dL/dX_N`, shape (F*V, 3J), for the chosen supervision.
pub fn losses_backward<T: Real>(cfg: &Settings<T>, b: &LossBatch<T>, fwd: &LossForward<T>, sigma: &[T]) -> Vec<T> {
    let dims = b.dims;
    let n3 = dims.samples() * dims.joints * 3;
    let delta = cfg.delta;
    let mut dx = vec![T::zero(); n3]; // (F, V, J, 3)
    match cfg.supervision {
        Supervision::Weak => {
            let (dl_m, dl_r) = total_backward(cfg.lambda, T::one());
            let mut dxbar = vec![T::zero(); dims.samples() * dims.joints * 2]; // (F, V, J, 2)
            let mut dwbar = vec![T::zero(); dims.frames * dims.joints * 3]; // (F, J, 3)
            let mut dw = vec![T::zero(); n3]; // (F, V, J, 3)
            reprojection_loss_backward(dl_r, &fwd.xbar, b.x2d, b.view_mask, b.vis, dims, delta, &mut dxbar);
            let min_depth = cfg.min_depth;
            geometry::reproject_backward(
                &dxbar,
                &fwd.wbar,
                b.root,
                &b.cams,
                b.view_mask,
                dims,
                cfg.projection,
                min_depth,
                &mut dwbar,
            );
            consistency_backward(
                dl_m,
                &fwd.w,
                &fwd.wbar,
                b.view_mask,
                dims,
                cfg.huber_3d(),
                cfg.detach_mean,
                &mut dw,
                &mut dwbar,
            );
            geometry::mean_pose_backward(&dwbar, b.view_mask, dims, &mut dw);
            geometry::rotate_to_world_backward(b.cams.rot, &dw, dims.joints, &mut dx);
        }
        Supervision::Strong => {
            strong_loss_backward(T::one(), &fwd.x, b.target3d, b.view_mask, b.target_w, dims, cfg.huber_3d(), &mut dx);
        }
    }
    let mut dx_n = vec![T::zero(); n3]; // (F*V, 3J)
    geometry::unnormalize_backward(&dx, sigma, &mut dx_n);
    dx_n
}

/// Loss terms and `dL/dX_N` (F*V, 3J) for a batch, in f32. Checks every size first.
pub fn loss_forward_backward(
    cfg: &LossConfig,
    batch: &Batch,
    x_n: &[f32],
    mu: &[f32],
    sigma: &[f32],
) -> Result<(LossTerms, Vec<f32>)> {
    check_loss_inputs(cfg, batch, x_n.len(), mu, sigma)?;
    let b = LossBatch::from_batch(batch);
    let settings = Settings::from_config(cfg);
    let fwd = losses_forward(&settings, &b, x_n, mu, sigma);
    let dx_n = losses_backward(&settings, &b, &fwd, sigma);
    Ok((fwd.terms, dx_n))
}
