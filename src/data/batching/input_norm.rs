//! The input convention (`[model] input_norm`): how one view's 2D pose becomes the root-relative
//! offsets `d_j` that the dataset statistics then standardise (the normaliser, `normalize.rs`).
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
            InputNorm::Pixels => Some(
                (0..joints.len())
                    .map(|i| if visible(i) { joints[i] - o } else { Vec2::ZERO })
                    .collect(),
            ),
            InputNorm::Camera => {
                let kinv = k.as_dmat3().inverse();
                let normalised = |p: Vec2| {
                    let n = kinv * DVec3::new(p.x as f64, p.y as f64, 1.0);
                    glam::DVec2::new(n.x / n.z, n.y / n.z)
                };
                let no = normalised(o);
                Some(
                    (0..joints.len())
                        .map(|i| {
                            if visible(i) {
                                (normalised(joints[i]) - no).as_vec2()
                            } else {
                                Vec2::ZERO
                            }
                        })
                        .collect(),
                )
            }
            InputNorm::PoseScale => {
                let s = pose_scale(joints, vis, root)?;
                Some(
                    (0..joints.len())
                        .map(|i| {
                            if visible(i) {
                                ((joints[i] - o).as_dvec2() / s).as_vec2()
                            } else {
                                Vec2::ZERO
                            }
                        })
                        .collect(),
                )
            }
        }
    }

    /// Whether a view can be fed to the network under this convention (see [`InputNorm::offsets`]).
    pub fn usable(self, joints: &[Vec2], vis: &[f32], root: usize) -> bool {
        vis.get(root).is_some_and(|&w| w > 0.0)
            && (self != InputNorm::PoseScale || pose_scale(joints, vis, root).is_some())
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

#[cfg(test)]
mod tests {
    use super::*;

    const ROOT: usize = 1;

    /// A 6-joint pose around `(900, 500)` px with joint 4 missing.
    fn pose() -> (Vec<Vec2>, Vec<f32>) {
        let joints = [
            (900.0, 500.0),
            (910.0, 430.0),
            (850.0, 470.0),
            (990.0, 520.0),
            (0.0, 0.0),
            (905.0, 650.0),
        ];
        (joints.iter().map(|&(x, y)| Vec2::new(x, y)).collect(), vec![1.0, 1.0, 0.8, 0.6, 0.0, 1.0])
    }

    fn k(f: f32, c: Vec2) -> Mat3 {
        Mat3::from_cols_array(&[f, 0.0, 0.0, 0.3, 1.01 * f, 0.0, c.x, c.y, 1.0])
    }

    fn max_diff(a: &[Vec2], b: &[Vec2]) -> f32 {
        a.iter().zip(b).map(|(x, y)| (*x - *y).abs().max_element()).fold(0.0, f32::max)
    }

    #[test]
    fn pixels_are_root_relative_pixels() {
        let (j, v) = pose();
        let d = InputNorm::Pixels.offsets(&j, &v, ROOT, &Mat3::IDENTITY).unwrap();
        assert_eq!(d[3], j[3] - j[ROOT]);
        assert_eq!((d[ROOT], d[4]), (Vec2::ZERO, Vec2::ZERO));
    }

    #[test]
    fn camera_input_is_k_inverse_and_ignores_the_focal_length_with_the_pixels() {
        let (j, v) = pose();
        let c = Vec2::new(960.0, 540.0);
        let d = InputNorm::Camera.offsets(&j, &v, ROOT, &k(1500.0, c)).unwrap();
        // K^-1 by hand for joint 3: y = (v - cy) / fy, x = (u - cx - s y) / fx
        let n = |p: Vec2| {
            let y = (p.y - c.y) / 1515.0;
            Vec2::new((p.x - c.x - 0.3 * y) / 1500.0, y)
        };
        assert!(max_diff(&[d[3]], &[n(j[3]) - n(j[ROOT])]) < 1e-7, "{:?}", d[3]);
        // a 1.4x longer lens sees the same pose 1.4x larger about the principal point
        let zoomed: Vec<Vec2> = j.iter().map(|&p| c + 1.4 * (p - c)).collect();
        let mut k2 = k(1.4 * 1500.0, c);
        k2.y_axis.x *= 1.4; // the skew scales with the focal length
        let dz = InputNorm::Camera.offsets(&zoomed, &v, ROOT, &k2).unwrap();
        assert!(max_diff(&d, &dz) < 1e-6, "{}", max_diff(&d, &dz));
        // the pixel input does change
        let pz = InputNorm::Pixels.offsets(&zoomed, &v, ROOT, &k2).unwrap();
        assert!(max_diff(&pz, &InputNorm::Pixels.offsets(&j, &v, ROOT, &k2).unwrap()) > 10.0);
        // another principal point with the pixels shifted alike: the same input
        let shifted: Vec<Vec2> = j.iter().map(|&p| p + Vec2::new(-300.0, 200.0)).collect();
        let ds = InputNorm::Camera
            .offsets(&shifted, &v, ROOT, &k(1500.0, c + Vec2::new(-300.0, 200.0)))
            .unwrap();
        assert!(max_diff(&d, &ds) < 1e-6);
    }

    #[test]
    fn pose_scale_input_ignores_scaling_about_the_root() {
        let (j, v) = pose();
        let d = InputNorm::PoseScale.offsets(&j, &v, ROOT, &Mat3::IDENTITY).unwrap();
        // RMS distance of the visible non-root joints from the root is 1
        let ms: f32 = [0, 2, 3, 5].iter().map(|&i| d[i].length_squared()).sum::<f32>() / 4.0;
        assert!((ms - 1.0).abs() < 1e-6, "{ms}");
        let o = j[ROOT];
        for scale in [0.3f32, 2.5] {
            let scaled: Vec<Vec2> = j.iter().map(|&p| o + scale * (p - o)).collect();
            let ds = InputNorm::PoseScale.offsets(&scaled, &v, ROOT, &Mat3::IDENTITY).unwrap();
            assert!(max_diff(&d, &ds) < 1e-5, "scale {scale}: {}", max_diff(&d, &ds));
        }
        // the pose's shape still shows: one joint moved changes the input
        let mut moved = j.clone();
        moved[5].x += 40.0;
        assert!(
            max_diff(&d, &InputNorm::PoseScale.offsets(&moved, &v, ROOT, &Mat3::IDENTITY).unwrap())
                > 0.05
        );
    }

    #[test]
    fn unusable_views_have_no_offsets() {
        let (j, mut v) = pose();
        assert!(InputNorm::PoseScale.usable(&j, &v, ROOT));
        // one joint besides the root: no pose scale, but pixels and camera still lift it
        let mut few = v.clone();
        for i in [2, 3, 5] {
            few[i] = 0.0;
        }
        assert_eq!(pose_scale(&j, &few, ROOT), None);
        assert!(
            !InputNorm::PoseScale.usable(&j, &few, ROOT)
                && InputNorm::PoseScale.offsets(&j, &few, ROOT, &Mat3::IDENTITY).is_none()
        );
        assert!(
            InputNorm::Pixels.usable(&j, &few, ROOT) && InputNorm::Camera.usable(&j, &few, ROOT)
        );
        // every joint on the root: size 0
        let collapsed = vec![j[ROOT]; j.len()];
        assert_eq!(pose_scale(&collapsed, &v, ROOT), None);
        // no root: unusable in every convention
        v[ROOT] = 0.0;
        for input in [InputNorm::Pixels, InputNorm::Camera, InputNorm::PoseScale] {
            assert!(
                !input.usable(&j, &v, ROOT)
                    && input.offsets(&j, &v, ROOT, &Mat3::IDENTITY).is_none(),
                "{input:?}"
            );
        }
    }

    #[test]
    fn the_config_spelling_round_trips() {
        for input in [InputNorm::Pixels, InputNorm::Camera, InputNorm::PoseScale] {
            let s = serde_json::to_string(&input).unwrap();
            assert_eq!(s, format!("\"{}\"", input.as_str()));
            assert_eq!(serde_json::from_str::<InputNorm>(&s).unwrap(), input);
        }
    }
}
