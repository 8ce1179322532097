//! Views turned upright (`[model] view_norm`): before the input convention (`input_norm.rs`)
//! reads a view, its 2D is mapped into a **virtual camera** with the same centre and the same
//! intrinsics `K`, turned by a rotation `R_v` about the centre.
//!
//! A rotation about the camera centre moves rays, not points, so the virtual image needs no
//! depth: with `x_v = R_v x_c` (camera coordinates, x right, y down, z forward) a pixel `u` of the
//! real camera is seen at
//!
//! ```text
//! u' ~ K R_v K^-1 [u, 1]            (a homography; exact for undistorted pixels)
//! ```
//!
//! and the virtual camera of a calibrated camera `(R, t, K)` is `(R_v R, R_v t, K)`: its image of
//! a world point `X` is `K pi(R_v (R X + t))`, the warped pixel. The network lifts in the virtual
//! camera's frame; its output is turned back with `R_v^T` ([`rotate_poses`]).
//!
//! `R_v` is the frame whose optical axis is a chosen unit vector `a` (in the real camera's
//! coordinates) and whose image down is the world's down made orthogonal to `a`: with `u` the
//! world's up in camera coordinates (`R up_world`),
//!
//! ```text
//! u_perp = u - (u . a) a,    y' = -u_perp / |u_perp|,    z' = a,    x' = y' x z'
//! R_v    = [x'; y'; z']      (rows: the virtual axes in real camera coordinates)
//! ```
//!
//! so that the virtual up `R_v u = (0, -|u_perp|, u . a)` has no x component (zero roll) and points
//! up the image. `x' = y' x z'` keeps the frame right-handed (`x' x y' = z'`).
//!
//! - `none`: `R_v = I`.
//! - `upright`: `a = (0, 0, 1)`, the real optical axis: a turn about it, nothing else. Depths are
//!   unchanged and, with square pixels and no skew, so are image distances.
//! - `look_at_root`: `a = K^-1 [u_root, 1] / |.|`, the ray of the view's **2D root detection**
//!   (so that one view at inference can do it), then zero roll about it: the root lands on the
//!   principal point.
//!
//! **Degenerate case**: when `|u_perp| < MIN_PERP |u|` (the axis within 0.06 degrees of the
//! world's vertical: a camera looking straight down or up) there is no image up to turn to, and
//! the view is left as it is, `R_v = I`. A view without a world (no calibration) is not turned
//! either ([`turn_view`] with no up).

use glam::{DMat3, DVec2, DVec3, Mat3, Vec2, Vec3};
use serde::{Deserialize, Serialize};

use crate::camera::Camera;

/// Below this `|u_perp| / |u|` the axis is taken to be vertical and the view is not turned
/// (`sin` of about 0.06 degrees).
pub const MIN_PERP: f64 = 1e-3;
/// A warped joint whose ray has a depth at or below this in the virtual camera (behind it or
/// on its image plane's horizon) is missing there. Rays are `[x, y, 1]`, so this is about
/// 90 degrees off the virtual axis: no joint of a person in the image comes close.
pub const MIN_VIRTUAL_DEPTH: f64 = 1e-6;

/// `[model] view_norm`: how each view is turned before the input convention (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ViewNorm {
    /// The real camera as it is (`R_v = I`); checkpoints written before view_norm read as this.
    #[default]
    None,
    /// Turned about the optical axis to zero roll: the image's up is the world's up.
    Upright,
    /// Turned to look along the 2D root's ray, with zero roll.
    LookAtRoot,
}

impl ViewNorm {
    /// The config spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            ViewNorm::None => "none",
            ViewNorm::Upright => "upright",
            ViewNorm::LookAtRoot => "look_at_root",
        }
    }

    /// Whether turning a view needs the world's up direction (and so a calibrated camera).
    pub fn needs_up(self) -> bool {
        self != ViewNorm::None
    }
}

/// The frame `[x'; y'; z']` with `z' = axis` and `y'` the world's down orthogonal to it (module
/// docs), or `None` when `up` is (nearly) parallel to `axis`. `axis` must be a unit vector.
pub fn axis_frame(axis: DVec3, up: DVec3) -> Option<DMat3> {
    let perp = up - up.dot(axis) * axis;
    let norm = perp.length();
    // also refuses NaN (a comparison with NaN is false) and a zero up
    let enough = norm > MIN_PERP * up.length() && norm > 0.0;
    if !enough {
        return None;
    }
    let y = -perp / norm;
    let x = y.cross(axis);
    // rows of R_v are the virtual axes: glam builds from columns, so transpose
    Some(DMat3::from_cols(x, y, axis).transpose())
}

/// The ray `K^-1 [p, 1]` of pixel `p` (z = 1), camera coordinates.
pub fn pixel_ray(k: &Mat3, p: Vec2) -> DVec3 {
    k.as_dmat3().inverse() * DVec3::new(p.x as f64, p.y as f64, 1.0)
}

/// `R_v` of one view (module docs): `up_cam` the world's up in this camera's coordinates (any
/// length > 0), `k` its intrinsics, `root_px` its 2D root detection (read by `look_at_root`;
/// `None` when the root is missing: such a view cannot be lifted, and is turned as `upright`
/// would turn it). `I` for `none` and in the degenerate case.
pub fn view_rotation(mode: ViewNorm, up_cam: DVec3, k: &Mat3, root_px: Option<Vec2>) -> DMat3 {
    let axis = match (mode, root_px) {
        (ViewNorm::None, _) => return DMat3::IDENTITY,
        (ViewNorm::LookAtRoot, Some(root)) => pixel_ray(k, root).normalize(),
        (ViewNorm::Upright | ViewNorm::LookAtRoot, _) => DVec3::Z,
    };
    axis_frame(axis, up_cam).unwrap_or(DMat3::IDENTITY)
}

/// The pixels `joints` (J) of the real camera `K` seen by the virtual camera `R_v`:
/// `u' = K pi(R_v K^-1 [u, 1])`, in f64. A missing joint (`vis = 0`) stays `(0, 0)`; a joint whose
/// virtual depth is at most [`MIN_VIRTUAL_DEPTH`] becomes missing. Returns (joints, vis), (J) each.
pub fn warp_points(r_v: &DMat3, k: &Mat3, joints: &[Vec2], vis: &[f32]) -> (Vec<Vec2>, Vec<f32>) {
    let kd = k.as_dmat3();
    let h = kd * *r_v * kd.inverse(); // the homography K R_v K^-1
    let mut out = vec![Vec2::ZERO; joints.len()];
    let mut w = vis.to_vec();
    for (i, (p, v)) in joints.iter().zip(vis).enumerate() {
        if *v <= 0.0 {
            continue;
        }
        // depth in the virtual camera: the third row of R_v K^-1 [u, 1] (K's last row is 0 0 1,
        // so it is also the homography's third coordinate)
        let q = h * DVec3::new(p.x as f64, p.y as f64, 1.0);
        if q.z <= MIN_VIRTUAL_DEPTH {
            w[i] = 0.0;
            continue;
        }
        out[i] = (DVec2::new(q.x, q.y) / q.z).as_vec2();
    }
    (out, w)
}

/// Turns every joint of `poses` ((N, J, 3) flat, mm) by `r`: `X <- r X`. With `r = R_v^T` this
/// takes a lift in the virtual camera's frame back to the real camera's.
pub fn rotate_poses(r: &Mat3, poses: &mut [f32]) {
    for p in poses.chunks_exact_mut(3) {
        let x = *r * Vec3::new(p[0], p[1], p[2]);
        p.copy_from_slice(&x.to_array());
    }
}

/// One view in its virtual camera: `R_v`, and its 2D there.
#[derive(Debug, Clone, PartialEq)]
pub struct TurnedView {
    /// Real camera coordinates -> virtual camera coordinates.
    pub r_v: DMat3,
    /// Warped pixels, (J); missing joints (0, 0).
    pub joints: Vec<Vec2>,
    /// Visibility weights, (J): the view's, 0 where a joint left the virtual camera.
    pub vis: Vec<f32>,
}

impl TurnedView {
    /// Whether the view was turned at all (`R_v != I`).
    pub fn is_turned(&self) -> bool {
        self.r_v != DMat3::IDENTITY
    }

    /// `R_v` in f32, for the batches' rotations and the back rotation (`R_v^T`).
    pub fn rotation(&self) -> Mat3 {
        self.r_v.as_mat3()
    }

    /// Another frame of the same camera (`joints`, `vis`: (J) each, real pixels) seen by this
    /// virtual camera, as [`warp_points`] warps it (as it is when not turned): how a window's
    /// neighbours are seen by its centre's virtual camera.
    pub fn see(&self, k: &Mat3, joints: &[Vec2], vis: &[f32]) -> (Vec<Vec2>, Vec<f32>) {
        if !self.is_turned() {
            return (joints.to_vec(), vis.to_vec());
        }
        warp_points(&self.r_v, k, joints, vis)
    }

    /// The virtual camera's extrinsics `(R_v R, R_v t)` for a real camera `(R, t)`.
    pub fn extrinsics(&self, r: &Mat3, t: Vec3) -> (Mat3, Vec3) {
        if !self.is_turned() {
            return (*r, t);
        }
        ((self.r_v * r.as_dmat3()).as_mat3(), (self.r_v * t.as_dvec3()).as_vec3())
    }
}

/// One view of `cam` in its virtual camera under `mode`. `up_world`: the world's up (any length
/// above 0), `None` when the view has no world (no calibration): then, like `none` and the
/// degenerate case, `R_v = I` and the 2D is returned as it is. `root` indexes the root joint.
pub fn turn_view(
    mode: ViewNorm,
    up_world: Option<Vec3>,
    cam: &Camera,
    joints: &[Vec2],
    vis: &[f32],
    root: usize,
) -> TurnedView {
    turn_in_camera(mode, up_world.map(|up| cam.r * up), &cam.k, joints, vis, root)
}

/// [`turn_view`] given the world's up in the camera's own coordinates, `up_cam` (`R up_world`:
/// all that a single view needs besides `K`; `None` for a view without a world).
pub fn turn_in_camera(
    mode: ViewNorm,
    up_cam: Option<Vec3>,
    k: &Mat3,
    joints: &[Vec2],
    vis: &[f32],
    root: usize,
) -> TurnedView {
    let root_px = (vis[root] > 0.0).then(|| joints[root]);
    let r_v = match up_cam {
        Some(up) if mode.needs_up() => view_rotation(mode, up.as_dvec3(), k, root_px),
        _ => DMat3::IDENTITY,
    };
    if r_v == DMat3::IDENTITY {
        return TurnedView { r_v, joints: joints.to_vec(), vis: vis.to_vec() };
    }
    let (joints, vis) = warp_points(&r_v, k, joints, vis);
    TurnedView { r_v, joints, vis }
}

#[cfg(test)]
#[path = "view_norm_tests.rs"]
mod tests;
