//! Multi-view geometry of the weak losses, CPU reference: un-normalisation of the network output,
//! rotation of each view's prediction into the world frame, the mean pose over a frame's views and
//! the re-projection of that mean pose into every view. One function per op and pass; a backward
//! *accumulates* (`+=`) into the gradient of its input, as in llm.c, so the caller zeroes it once.
//!
//! Every op is generic over [`Real`] (`f32` for training, `f64` for golden values and gradient
//! checks). Batches are `F` frames x `V` views, frame-major (`sample = f * V + v`); a masked view
//! (`view_mask = 0`) is skipped, never read, so padding cannot leak into a loss or a gradient.

use crate::data::batching::batch::Batch;
use crate::loss_config::Projection;

/// The scalar type of the CPU ops: `f32` or `f64`.
pub trait Real:
    num_traits::Float + std::iter::Sum + std::fmt::Debug + Send + Sync + 'static
{
    /// Exact widening from the `f32` that batches are stored in.
    fn from_f32(x: f32) -> Self;
    /// Rounding to `f32` (identity for `f32`).
    fn to_f32(self) -> f32;
    /// Rounding from `f64` (identity for `f64`): golden values and test data.
    fn from_f64(x: f64) -> Self;
    /// Exact widening to `f64`.
    fn as_f64(self) -> f64;
}

impl Real for f32 {
    fn from_f32(x: f32) -> Self {
        x
    }
    fn to_f32(self) -> f32 {
        self
    }
    fn from_f64(x: f64) -> Self {
        x as f32
    }
    fn as_f64(self) -> f64 {
        self as f64
    }
}

impl Real for f64 {
    fn from_f32(x: f32) -> Self {
        x as f64
    }
    fn to_f32(self) -> f32 {
        self as f32
    }
    fn from_f64(x: f64) -> Self {
        x
    }
    fn as_f64(self) -> f64 {
        self
    }
}

/// Batch dimensions: `frames` (F), `views` (V), `joints` (J).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Dims {
    pub frames: usize,
    pub views: usize,
    pub joints: usize,
}

impl Dims {
    /// Network samples, `F * V`.
    pub fn samples(&self) -> usize {
        self.frames * self.views
    }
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

/// `R^T v` for a row-major 3x3 `r`.
fn mat_t_vec<T: Real>(r: &[T], v: [T; 3]) -> [T; 3] {
    [
        r[0] * v[0] + r[3] * v[1] + r[6] * v[2],
        r[1] * v[0] + r[4] * v[1] + r[7] * v[2],
        r[2] * v[0] + r[5] * v[1] + r[8] * v[2],
    ]
}

/// `R v` for a row-major 3x3 `r` (the first 9 values of the slice).
pub fn mat_vec<T: Real>(r: &[T], v: [T; 3]) -> [T; 3] {
    [
        r[0] * v[0] + r[1] * v[1] + r[2] * v[2],
        r[3] * v[0] + r[4] * v[1] + r[5] * v[2],
        r[6] * v[0] + r[7] * v[1] + r[8] * v[2],
    ]
}

fn vec3<T: Real>(a: &[T]) -> [T; 3] {
    [a[0], a[1], a[2]]
}

/// `X = X_N * sigma_X + mu_X`, per coordinate.
///
/// # Shapes
/// - `x_n`: (S, 3J) network output;  `mu`, `sigma`: (3J);  `x`: (S, 3J) output, mm
pub fn unnormalize_forward<T: Real>(x_n: &[T], mu: &[T], sigma: &[T], x: &mut [T]) {
    let d = mu.len();
    for s in 0..x_n.len() / d {
        for k in 0..d {
            x[s * d + k] = x_n[s * d + k] * sigma[k] + mu[k];
        }
    }
}

/// `dX_N += dX * sigma_X`.
///
/// # Shapes
/// - `dx`: (S, 3J);  `sigma`: (3J);  `dx_n`: (S, 3J), accumulated
pub fn unnormalize_backward<T: Real>(dx: &[T], sigma: &[T], dx_n: &mut [T]) {
    let d = sigma.len();
    for s in 0..dx.len() / d {
        for k in 0..d {
            dx_n[s * d + k] = dx_n[s * d + k] + dx[s * d + k] * sigma[k];
        }
    }
}

/// `W_ij = R_i^T X_ij`: each view's camera-frame relative pose turned into the world frame (a
/// relative pose has no translation).
///
/// # Shapes
/// - `rot`: (S, 3, 3) world -> camera;  `x`: (S, J, 3);  `w`: (S, J, 3) output
pub fn rotate_to_world_forward<T: Real>(rot: &[T], x: &[T], joints: usize, w: &mut [T]) {
    for s in 0..rot.len() / 9 {
        let r = &rot[s * 9..s * 9 + 9];
        for j in 0..joints {
            let e = (s * joints + j) * 3;
            w[e..e + 3].copy_from_slice(&mat_t_vec(r, vec3(&x[e..])));
        }
    }
}

/// `dX_ij += R_i dW_ij`.
///
/// # Shapes
/// - `rot`: (S, 3, 3);  `dw`: (S, J, 3);  `dx`: (S, J, 3), accumulated
pub fn rotate_to_world_backward<T: Real>(rot: &[T], dw: &[T], joints: usize, dx: &mut [T]) {
    for s in 0..rot.len() / 9 {
        let r = &rot[s * 9..s * 9 + 9];
        for j in 0..joints {
            let e = (s * joints + j) * 3;
            let g = mat_vec(r, vec3(&dw[e..]));
            for c in 0..3 {
                dx[e + c] = dx[e + c] + g[c];
            }
        }
    }
}

/// Number of real views of frame `f`, `n_f = sum_i m_fi`.
pub fn frame_views<T: Real>(view_mask: &[T], dims: Dims, f: usize) -> T {
    view_mask[f * dims.views..(f + 1) * dims.views].iter().copied().sum()
}

/// `Wbar_fj = (1/n_f) sum_i m_fi W_fij`, the mean pose over a frame's real views. A frame with no
/// real view (`n_f = 0`) gets a zero mean; every term that would use it is masked anyway.
///
/// # Shapes
/// - `w`: (F, V, J, 3);  `view_mask`: (F, V);  `wbar`: (F, J, 3) output
pub fn mean_pose_forward<T: Real>(w: &[T], view_mask: &[T], dims: Dims, wbar: &mut [T]) {
    let Dims { frames, views, joints } = dims;
    for f in 0..frames {
        let n = frame_views(view_mask, dims, f);
        for j in 0..joints {
            let mut sum = [T::zero(); 3];
            for i in 0..views {
                let m = view_mask[f * views + i];
                if m == T::zero() {
                    continue;
                }
                let e = ((f * views + i) * joints + j) * 3;
                for c in 0..3 {
                    sum[c] = sum[c] + m * w[e + c];
                }
            }
            for c in 0..3 {
                wbar[(f * joints + j) * 3 + c] = if n > T::zero() { sum[c] / n } else { T::zero() };
            }
        }
    }
}

/// `dW_fij += (m_fi / n_f) dWbar_fj`.
///
/// # Shapes
/// - `dwbar`: (F, J, 3);  `view_mask`: (F, V);  `dw`: (F, V, J, 3), accumulated
pub fn mean_pose_backward<T: Real>(dwbar: &[T], view_mask: &[T], dims: Dims, dw: &mut [T]) {
    let Dims { frames, views, joints } = dims;
    for f in 0..frames {
        let n = frame_views(view_mask, dims, f);
        for i in 0..views {
            let m = view_mask[f * views + i];
            if m == T::zero() {
                continue;
            }
            for j in 0..joints {
                let e = ((f * views + i) * joints + j) * 3;
                for c in 0..3 {
                    dw[e + c] = dw[e + c] + m / n * dwbar[(f * joints + j) * 3 + c];
                }
            }
        }
    }
}

/// Cameras of one batch, borrowed. `K`'s last row is taken to be `(0, 0, 1)`.
///
/// # Shapes
/// - `rot`: (F, V, 3, 3) world -> camera;  `trans`: (F, V, 3) mm;  `intr`: (F, V, 3, 3) px
#[derive(Debug, Clone, Copy)]
pub struct Cameras<'a, T> {
    pub rot: &'a [T],
    pub trans: &'a [T],
    pub intr: &'a [T],
}

/// The depth used to divide by, and whether the guard replaced it (then its gradient is 0).
/// A depth below `min_depth` (near zero, or behind the camera) becomes `min_depth`.
fn guarded_depth<T: Real>(z: T, min_depth: T) -> (T, bool) {
    if z >= min_depth {
        (z, false)
    } else {
        (min_depth, true)
    }
}

/// Camera coordinates `Y = R A + t` of world point `a` in sample `s`.
fn to_camera<T: Real>(cams: &Cameras<T>, s: usize, a: [T; 3]) -> [T; 3] {
    let y = mat_vec(&cams.rot[s * 9..s * 9 + 9], a);
    [y[0] + cams.trans[s * 3], y[1] + cams.trans[s * 3 + 1], y[2] + cams.trans[s * 3 + 2]]
}

/// Re-projection of the mean pose plus root into every real view:
///
/// ```text
/// A_j = Wbar_j + r;  Y_ij = R_i A_j + t_i
/// perspective:   p_ij = (Y_x, Y_y) / max(Y_z, min_depth)
/// orthographic:  p_ij = (Y_x, Y_y) / max(z_i, min_depth),  z_i = (R_i r + t_i)_z held constant
/// xbar_ij = K_i[0:2, 0:2] p_ij + K_i[0:2, 2]
/// ```
/// Masked views get `xbar = 0`.
///
/// # Shapes
/// - `wbar`: (F, J, 3);  `root`: (F, 3) world, mm;  `view_mask`: (F, V);  `xbar`: (F, V, J, 2) px
pub fn reproject_forward<T: Real>(
    wbar: &[T],
    b: &LossBatch<T>,
    projection: Projection,
    min_depth: T,
    xbar: &mut [T],
) {
    let (root, cams, view_mask) = (b.root, &b.cams, b.view_mask);
    let Dims { frames, views, joints } = b.dims;
    for f in 0..frames {
        let r = vec3(&root[f * 3..]);
        for i in 0..views {
            let s = f * views + i;
            let k = &cams.intr[s * 9..s * 9 + 9];
            let root_depth = to_camera(cams, s, r)[2];
            for j in 0..joints {
                let o = (s * joints + j) * 2;
                if view_mask[s] == T::zero() {
                    xbar[o] = T::zero();
                    xbar[o + 1] = T::zero();
                    continue;
                }
                let wb = vec3(&wbar[(f * joints + j) * 3..]);
                let y = to_camera(cams, s, [wb[0] + r[0], wb[1] + r[1], wb[2] + r[2]]);
                let depth = match projection {
                    Projection::Perspective => y[2],
                    Projection::Orthographic => root_depth,
                };
                let (z, _) = guarded_depth(depth, min_depth);
                let p = [y[0] / z, y[1] / z];
                xbar[o] = k[0] * p[0] + k[1] * p[1] + k[2];
                xbar[o + 1] = k[3] * p[0] + k[4] * p[1] + k[5];
            }
        }
    }
}

/// `dWbar_j += sum_i R_i^T dY_ij` with `dp = K[0:2, 0:2]^T dxbar` and
///
/// ```text
/// perspective:   dY = (dp_x / z, dp_y / z, -(dp_x Y_x + dp_y Y_y) / z^2)   (z = Y_z)
/// orthographic:  dY = (dp_x / z_i, dp_y / z_i, 0)
/// ```
/// Where the depth guard acted, the clamped depth is a constant: its term of `dY_z` is 0.
///
/// # Shapes
/// - `dxbar`: (F, V, J, 2);  `wbar`: (F, J, 3);  `root`: (F, 3);  `dwbar`: (F, J, 3), accumulated
pub fn reproject_backward<T: Real>(
    dxbar: &[T],
    wbar: &[T],
    b: &LossBatch<T>,
    projection: Projection,
    min_depth: T,
    dwbar: &mut [T],
) {
    let (root, cams, view_mask) = (b.root, &b.cams, b.view_mask);
    let Dims { frames, views, joints } = b.dims;
    for f in 0..frames {
        let r = vec3(&root[f * 3..]);
        for i in 0..views {
            let s = f * views + i;
            if view_mask[s] == T::zero() {
                continue;
            }
            let k = &cams.intr[s * 9..s * 9 + 9];
            let root_depth = to_camera(cams, s, r)[2];
            for j in 0..joints {
                let o = (s * joints + j) * 2;
                let dp =
                    [k[0] * dxbar[o] + k[3] * dxbar[o + 1], k[1] * dxbar[o] + k[4] * dxbar[o + 1]];
                let wb = vec3(&wbar[(f * joints + j) * 3..]);
                let y = to_camera(cams, s, [wb[0] + r[0], wb[1] + r[1], wb[2] + r[2]]);
                let dy = match projection {
                    Projection::Perspective => {
                        let (z, clamped) = guarded_depth(y[2], min_depth);
                        let dz = if clamped {
                            T::zero()
                        } else {
                            -(dp[0] * y[0] + dp[1] * y[1]) / (z * z)
                        };
                        [dp[0] / z, dp[1] / z, dz]
                    }
                    Projection::Orthographic => {
                        let (z, _) = guarded_depth(root_depth, min_depth);
                        [dp[0] / z, dp[1] / z, T::zero()]
                    }
                };
                let da = mat_t_vec(&cams.rot[s * 9..s * 9 + 9], dy);
                let e = (f * joints + j) * 3;
                for c in 0..3 {
                    dwbar[e + c] = dwbar[e + c] + da[c];
                }
            }
        }
    }
}
