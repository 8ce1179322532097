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

use super::geometry::{Dims, LossBatch, Real};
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
pub fn consistency_forward<T: Real>(w: &[T], wbar: &[T], b: &LossBatch<T>, h: ScaledHuber<T>) -> T {
    let (view_mask, dims) = (b.view_mask, b.dims);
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
                    let res =
                        wbar[(f * joints + j) * 3 + c] - w[((f * views + i) * joints + j) * 3 + c];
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
/// - `w`, `dw`: (F, V, J, 3);  `wbar`, `dwbar`: (F, J, 3)
pub fn consistency_backward<T: Real>(
    dl_m: T,
    (w, wbar): (&[T], &[T]),
    b: &LossBatch<T>,
    h: ScaledHuber<T>,
    detach_mean: bool,
    dw: &mut [T],
    dwbar: &mut [T],
) {
    let (view_mask, dims) = (b.view_mask, b.dims);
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
pub fn reprojection_loss_forward<T: Real>(xbar: &[T], b: &LossBatch<T>, delta: T) -> T {
    weighted_huber_sum(xbar, (b.x2d, b.vis), b, 2, ScaledHuber::unscaled(delta))
        * inv_count(reprojection_count(b.view_mask, b.vis, b.dims))
}

/// `dxbar += (dl_r / N_R) m_i v_ij H'(xbar - x)`.
///
/// # Shapes
/// - `xbar`, `x2d`, `dxbar`: (F, V, J, 2);  `view_mask`: (F, V);  `vis`: (F, V, J)
pub fn reprojection_loss_backward<T: Real>(
    dl_r: T,
    xbar: &[T],
    b: &LossBatch<T>,
    delta: T,
    dxbar: &mut [T],
) {
    let scale = dl_r * inv_count(reprojection_count(b.view_mask, b.vis, b.dims));
    weighted_huber_backward(scale, xbar, (b.x2d, b.vis), b, 2, ScaledHuber::unscaled(delta), dxbar);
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
pub fn strong_loss_forward<T: Real>(x: &[T], b: &LossBatch<T>, h: ScaledHuber<T>) -> T {
    weighted_huber_sum(x, (b.target3d, b.target_w), b, 3, h)
        * inv_count(strong_count(b.view_mask, b.target_w, b.dims))
}

/// `dX += (dl_s / N_S) m_i v3_ij d/dr h(r)` at `r = X - Xgt`.
///
/// # Shapes
/// - `x`, `target3d`, `dx`: (F, V, J, 3);  `view_mask`: (F, V);  `target_w`: (F, V, J)
pub fn strong_loss_backward<T: Real>(
    dl_s: T,
    x: &[T],
    b: &LossBatch<T>,
    h: ScaledHuber<T>,
    dx: &mut [T],
) {
    let scale = dl_s * inv_count(strong_count(b.view_mask, b.target_w, b.dims));
    weighted_huber_backward(scale, x, (b.target3d, b.target_w), b, 3, h, dx);
}

/// `sum_i m_i sum_j w_ij sum_c h(pred_ijc - target_ijc)` over `coords` coordinates per joint:
/// the weighted sum behind both `L_R` (2D, weights = visibility) and `L_S` (3D, target weights).
///
/// # Shapes
/// - `pred`, `target`: (F, V, J, coords);  `w`: (F, V, J); `b`'s view mask (F, V)
fn weighted_huber_sum<T: Real>(
    pred: &[T],
    (target, w): (&[T], &[T]),
    b: &LossBatch<T>,
    coords: usize,
    h: ScaledHuber<T>,
) -> T {
    let (view_mask, dims) = (b.view_mask, b.dims);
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
fn weighted_huber_backward<T: Real>(
    scale: T,
    pred: &[T],
    (target, w): (&[T], &[T]),
    b: &LossBatch<T>,
    coords: usize,
    h: ScaledHuber<T>,
    dpred: &mut [T],
) {
    let (view_mask, dims) = (b.view_mask, b.dims);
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
