//! Front/back confusion: OpenPose now and then labels a whole person left for right (most often
//! seen from behind). Such a detection re-projects badly onto the person's body as it is, and well
//! once its left and right are exchanged; [`fit`] tries both, so the view is kept, flipped, rather
//! than lost. A detection that fits as it is is never flipped.

use std::sync::OnceLock;

use glam::Vec3;

use crate::camera::Camera;
use crate::data::openpose::PersonKeypoints;
use crate::data::subject::{quantile_error, SubjectOptions};
use crate::skeleton::{Skeleton, BODY_JOINTS};

/// For each joint, its left/right mirror, of the body (18 joints) and of the body with hands (60):
/// a flipped detection's left hand is the hand found at its (mislabelled) right wrist.
fn mirror(joints: usize) -> &'static [usize] {
    static BODY: OnceLock<Vec<usize>> = OnceLock::new();
    static BODY_HANDS: OnceLock<Vec<usize>> = OnceLock::new();
    if joints == BODY_JOINTS {
        BODY.get_or_init(|| Skeleton::coco18().mirror())
    } else {
        BODY_HANDS.get_or_init(|| Skeleton::body_hands().mirror())
    }
}

/// `det` with left and right exchanged.
pub fn flipped(det: &PersonKeypoints) -> PersonKeypoints {
    let m = mirror(det.joints.len());
    PersonKeypoints { joints: m.iter().map(|&k| det.joints[k]).collect(), vis: m.iter().map(|&k| det.vis[k]).collect() }
}

/// How well `det` fits `body` in `cam`: the re-projection error (px) at `opts.assign_quantile`
/// of its body joints, and whether it is the flipped detection that fits, which is only when
/// `det` as it is does not agree (error `agree_px` or more) and flipped it does better. `None`
/// when too few joints can be compared.
pub fn fit(cam: &Camera, body: &[Option<Vec3>], det: &PersonKeypoints, opts: &SubjectOptions) -> Option<(f32, bool)> {
    let error = |det: &PersonKeypoints| quantile_error(cam, body, det, opts.min_joints, opts.assign_quantile);
    let direct = error(det);
    if direct.is_some_and(|e| e < opts.agree_px) {
        return direct.map(|e| (e, false));
    }
    let flip = error(&flipped(det));
    match (direct, flip) {
        (Some(d), Some(f)) if f < d => Some((f, true)),
        (None, Some(f)) => Some((f, true)),
        (d, _) => d.map(|e| (e, false)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec2;

    #[test]
    fn flipping_twice_is_the_detection_and_sides_swap() {
        let det = PersonKeypoints { joints: (0..BODY_JOINTS).map(|j| Vec2::new(j as f32, 0.0)).collect(), vis: (0..BODY_JOINTS).map(|j| j as f32 / 20.0).collect() };
        let f = flipped(&det);
        assert_eq!(f.joints[0], det.joints[0]); // Nose stays
        assert_eq!(f.joints[2], det.joints[5]); // RShoulder <- LShoulder
        assert_eq!(f.vis[13], det.vis[10]); // LAnkle <- RAnkle
        assert_eq!(flipped(&f), det);
    }
}
