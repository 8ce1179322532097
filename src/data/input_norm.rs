//! The input convention (`[model] input_norm`): how one view's 2D pose becomes the root-relative
//! offsets `d_j` that the dataset statistics then standardise ([`crate::data::normalize`]).
//!
//! - `pixels`: `d_j = u_j - u_root`, undistorted pixels (the original convention).
//! - `camera`: normalised camera coordinates, `n_j = pi(K^-1 [u_j, 1])` with `pi(x, y, z) =
//!   (x/z, y/z)`, then `d_j = n_j - n_root`. Focal length, principal point and image size leave
//!   the input: a rig with another lens or sensor gives the same input for the same pose.
//! - `pose_scale`: `d_j = (u_j - u_root) / s`, with the pose's own 2D size
//!   `s = sqrt(mean_{j visible, j != root} |u_j - u_root|^2)` (the RMS distance of the visible
//!   joints from the root, px). It removes focal length times distance (the image size of the
//!   subject), not the principal point's offset, which root-relative input has already removed, nor
//!   an aspect ratio or skew. A pose with fewer than [`MIN_SCALE_JOINTS`] visible joints besides
//!   the root, or with `s` below [`MIN_POSE_SCALE_PX`], has no measurable size: such a view is
//!   unusable, like a view without its root (training and evaluation leave it out, `predict`
//!   skips it, its input is 0).
//!
//! Only the network input changes: the 3D output is root-relative camera-frame mm in every mode,
//! and the losses still project into pixels with `K`.

use glam::{DVec3, Mat3, Vec2};
use serde::{Deserialize, Serialize};

/// Fewest visible joints besides the root for a pose scale (one joint would always give a unit
/// offset: no shape left).
pub const MIN_SCALE_JOINTS: usize = 2;
/// Smallest pose scale, px: below it the joints sit on the root and the scale is noise.
pub const MIN_POSE_SCALE_PX: f64 = 1.0;

/// `[model] input_norm`: the 2D input convention (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InputNorm {
    /// Root-relative undistorted pixels.
    #[default]
    Pixels,
    /// Root-relative normalised camera coordinates `K^-1 [u, 1]` (needs each view's `K`).
    Camera,
    /// Root-relative pixels divided by the pose's RMS joint distance from the root.
    PoseScale,
}

impl InputNorm {
    /// The config spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            InputNorm::Pixels => "pixels",
            InputNorm::Camera => "camera",
            InputNorm::PoseScale => "pose_scale",
        }
    }

    /// Whether the input needs the view's intrinsics `K`.
    pub fn needs_intrinsics(self) -> bool {
        self == InputNorm::Camera
    }

    /// The units of the offsets `d_j` (and so of `mu_2d`, `sigma_2d`).
    pub fn units(self) -> &'static str {
        match self {
            InputNorm::Pixels => "pixels",
            InputNorm::Camera => "normalised camera coordinates (x/z, y/z)",
            InputNorm::PoseScale => "pose scales (RMS joint distance from the root = 1)",
        }
    }

    /// The root-relative offsets `d_j` (J) of one view, or `None` when the view is unusable (its
    /// root missing, or for `pose_scale` no measurable size). `joints` (J) undistorted pixels,
    /// `vis` (J), `k` the view's intrinsics (read by `camera` only). A missing joint's offset is
    /// 0 (never read).
    pub fn offsets(self, joints: &[Vec2], vis: &[f32], root: usize, k: &Mat3) -> Option<Vec<Vec2>> {
        if vis[root] <= 0.0 {
            return None;
        }
        let visible = |i: usize| vis[i] > 0.0;
        let o = joints[root];
        match self {
            InputNorm::Pixels => Some((0..joints.len()).map(|i| if visible(i) { joints[i] - o } else { Vec2::ZERO }).collect()),
            InputNorm::Camera => {
                let kinv = k.as_dmat3().inverse();
                let normalised = |p: Vec2| {
                    let n = kinv * DVec3::new(p.x as f64, p.y as f64, 1.0);
                    glam::DVec2::new(n.x / n.z, n.y / n.z)
                };
                let no = normalised(o);
                Some((0..joints.len()).map(|i| if visible(i) { (normalised(joints[i]) - no).as_vec2() } else { Vec2::ZERO }).collect())
            }
            InputNorm::PoseScale => {
                let s = pose_scale(joints, vis, root)?;
                Some((0..joints.len()).map(|i| if visible(i) { ((joints[i] - o).as_dvec2() / s).as_vec2() } else { Vec2::ZERO }).collect())
            }
        }
    }

    /// Whether a view can be fed to the network under this convention (see [`InputNorm::offsets`]).
    pub fn usable(self, joints: &[Vec2], vis: &[f32], root: usize) -> bool {
        vis.get(root).is_some_and(|&w| w > 0.0) && (self != InputNorm::PoseScale || pose_scale(joints, vis, root).is_some())
    }
}

/// The pose's 2D size `s` (px, see the module docs), or `None` when it cannot be measured.
pub fn pose_scale(joints: &[Vec2], vis: &[f32], root: usize) -> Option<f64> {
    let o = joints[root].as_dvec2();
    let (mut n, mut sq) = (0usize, 0.0f64);
    for i in (0..joints.len()).filter(|&i| i != root && vis[i] > 0.0) {
        n += 1;
        sq += (joints[i].as_dvec2() - o).length_squared();
    }
    if n < MIN_SCALE_JOINTS {
        return None;
    }
    let s = (sq / n as f64).sqrt();
    (s >= MIN_POSE_SCALE_PX).then_some(s)
}
