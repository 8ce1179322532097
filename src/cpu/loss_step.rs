//! One training step's losses on the CPU, composed from the ops of [`super::loss`]: the batch
//! arrays they read ([`LossBatch`]), the forward of every term ([`losses_forward`]), the
//! backward to the network output ([`losses_backward`]) and both in one call
//! ([`loss_forward_backward`]), the specification of the GPU's fused loss kernel.

use super::geometry::{self, LossBatch, Real};
use super::loss::*;
use crate::data::batching::batch::Batch;
use crate::error::Result;

/// `L = lambda L_M + (1 - lambda) L_R`.
pub fn total_forward<T: Real>(lambda: T, l_m: T, l_r: T) -> T {
    lambda * l_m + (T::one() - lambda) * l_r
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
    let l_m = consistency_forward(&w, &wbar, b, cfg.huber_3d());
    geometry::reproject_forward(&wbar, b, cfg.projection, cfg.min_depth, &mut xbar);
    let l_r = reprojection_loss_forward(&xbar, b, delta);
    let l_s =
        if b.target3d.is_empty() { T::zero() } else { strong_loss_forward(&x, b, cfg.huber_3d()) };
    let l = match cfg.supervision {
        Supervision::Weak => total_forward(cfg.lambda, l_m, l_r),
        Supervision::Strong => l_s,
    };
    LossForward { x, w, wbar, xbar, terms: LossTerms { l_m, l_r, l, l_s } }
}

/// The backward pass from `dL/dL = 1` to `dL/dX_N`, shape (F*V, 3J), for the chosen supervision.
pub fn losses_backward<T: Real>(
    cfg: &Settings<T>,
    b: &LossBatch<T>,
    fwd: &LossForward<T>,
    sigma: &[T],
) -> Vec<T> {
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
            reprojection_loss_backward(dl_r, &fwd.xbar, b, delta, &mut dxbar);
            let (projection, min_depth) = (cfg.projection, cfg.min_depth);
            geometry::reproject_backward(&dxbar, &fwd.wbar, b, projection, min_depth, &mut dwbar);
            let (h, detach) = (cfg.huber_3d(), cfg.detach_mean);
            consistency_backward(dl_m, (&fwd.w, &fwd.wbar), b, h, detach, &mut dw, &mut dwbar);
            geometry::mean_pose_backward(&dwbar, b.view_mask, dims, &mut dw);
            geometry::rotate_to_world_backward(b.cams.rot, &dw, dims.joints, &mut dx);
        }
        Supervision::Strong => {
            strong_loss_backward(T::one(), &fwd.x, b, cfg.huber_3d(), &mut dx);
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
