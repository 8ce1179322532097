//! What a viewer shows, before it is encoded into the page: per sequence its cameras, the world's
//! up and frame rate, and per person of every frame the 3D layers (fused, triangulated, truth)
//! and each view's 2D detection and lift, with the view's error against the reference.
//!
//! Every input kind ([`InputKind`](super::kind::InputKind)) is turned into a [`Scene`] by its own
//! file of this folder; [`encode`](super::encode) packs it, [`html`](super::html) writes the page.

use glam::{Vec2, Vec3};

use crate::camera::Camera;
use crate::data::frame::Pose3d;
use crate::eval::reference::Reference;
use crate::skeleton::Skeleton;

/// Everything one viewer file holds.
#[derive(Debug, Clone)]
pub struct Scene {
    /// The page's title: what was opened.
    pub title: String,
    /// Which kind of input it is, in words ("prediction", "run", ...).
    pub kind: String,
    /// Joint names, bones and root of every pose.
    pub skeleton: Skeleton,
    /// What each view's error is against (`None`: no reference, no errors shown).
    pub reference: Option<Reference>,
    /// Lines the page shows above everything (what was assumed, what was left out).
    pub notes: Vec<String>,
    pub sequences: Vec<SceneSequence>,
}

/// One capture: a fixed set of cameras and its frames.
#[derive(Debug, Clone)]
pub struct SceneSequence {
    pub name: String,
    pub fps: FrameRate,
    /// Its cameras; `calibrated` false for views known by name only (no frustum, no world).
    pub cameras: Vec<SceneCamera>,
    /// The world's up (unit) and where it came from; `None`: no world (nothing calibrated).
    pub up: Option<(Vec3, String)>,
    /// One person of one frame each, in (frame, person) order.
    pub entries: Vec<Entry>,
}

/// A camera as the page draws it.
#[derive(Debug, Clone)]
pub struct SceneCamera {
    pub camera: Camera,
    pub calibrated: bool,
}

/// The capture's frame rate and what says so.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameRate {
    pub fps: f64,
    /// "Config.toml", "--fps", "assumed" ...
    pub from: String,
}

/// One person in one frame.
#[derive(Debug, Clone, Default)]
pub struct Entry {
    pub frame: u32,
    pub person: u32,
    /// Where each view's root-relative lift is placed, world mm (the triangulated root).
    pub root: Option<Vec3>,
    /// `mean_i R_i^T X_i + root`, world mm.
    pub fused: Option<Pose3d>,
    pub triangulated: Option<Pose3d>,
    pub truth: Option<Pose3d>,
    /// The triangulated 3D against the truth (both present).
    pub triangulated_error: Option<PoseError>,
    pub views: Vec<EntryView>,
}

/// One camera's view of one person in one frame.
#[derive(Debug, Clone, Default)]
pub struct EntryView {
    /// Index into the sequence's cameras.
    pub camera: usize,
    /// Undistorted pixels and confidences (0: missing), (J) each.
    pub detection: Option<(Vec<Vec2>, Vec<f32>)>,
    /// Root-relative 3D in this camera's frame, mm, (J).
    pub lift: Option<Vec<Vec3>>,
    /// The lift against the reference (root-relative, camera frame).
    pub error: Option<PoseError>,
}

/// A pose's error against a reference: the weighted mean over its joints and the joint that is
/// farthest off.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseError {
    pub mean_mm: f32,
    pub worst_joint: usize,
    pub worst_mm: f32,
}

impl PoseError {
    /// `sum_j w_j |p_j - r_j| / sum_j w_j` over the joints with a reference weight `w_j > 0`,
    /// `skip` left out (the root, where both root-relative poses are 0 by construction), as the
    /// MPJPE of [`crate::eval`] weighs them; `None` where no joint is counted.
    pub fn between(
        pred: &[Vec3],
        reference: &[Vec3],
        weight: &[f32],
        skip: Option<usize>,
    ) -> Option<PoseError> {
        let (mut sum, mut wsum, mut worst) = (0.0f32, 0.0f32, None::<(usize, f32)>);
        for (j, ((p, r), &w)) in pred.iter().zip(reference).zip(weight).enumerate() {
            if w <= 0.0 || Some(j) == skip {
                continue;
            }
            let e = (*p - *r).length();
            sum += w * e;
            wsum += w;
            if worst.is_none_or(|(_, m)| e > m) {
                worst = Some((j, e));
            }
        }
        let (worst_joint, worst_mm) = worst?;
        Some(PoseError { mean_mm: sum / wsum, worst_joint, worst_mm })
    }
}

/// `pose` root-relative in the frame of a camera with world -> camera rotation `r`:
/// `R (X_j - X_root)`, (J); `None` without its root.
pub fn in_camera(pose: &Pose3d, r: glam::Mat3, root: usize) -> Option<Vec<Vec3>> {
    pose.has(root).then(|| pose.joints.iter().map(|x| r * (*x - pose.joints[root])).collect())
}

impl Scene {
    /// Person-frames over every sequence.
    pub fn entries(&self) -> usize {
        self.sequences.iter().map(|s| s.entries.len()).sum()
    }

    /// Views over every entry.
    pub fn views(&self) -> usize {
        self.sequences.iter().flat_map(|s| &s.entries).map(|e| e.views.len()).sum()
    }
}

impl SceneSequence {
    /// The distinct frame numbers, increasing.
    pub fn frame_numbers(&self) -> Vec<u32> {
        let mut f: Vec<u32> = self.entries.iter().map(|e| e.frame).collect();
        f.dedup();
        f
    }

    /// Puts the entries in (frame, person) order.
    pub fn sort(&mut self) {
        self.entries.sort_by_key(|e| (e.frame, e.person));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_error_weighs_joints_skips_the_root_and_names_the_worst() {
        let p = [Vec3::ZERO, Vec3::new(10.0, 0.0, 0.0), Vec3::new(0.0, 40.0, 0.0)];
        let r = [Vec3::new(5.0, 0.0, 0.0), Vec3::ZERO, Vec3::ZERO];
        let e = PoseError::between(&p, &r, &[1.0, 1.0, 0.5], Some(0)).unwrap();
        // (1 * 10 + 0.5 * 40) / 1.5
        assert!((e.mean_mm - 20.0).abs() < 1e-4, "{e:?}");
        assert_eq!((e.worst_joint, e.worst_mm), (2, 40.0));
        assert!(PoseError::between(&p, &r, &[1.0, 0.0, 0.0], Some(0)).is_none());
    }
}
