//! Front/back confusion: OpenPose now and then labels a whole person left for right (most often
//! seen from behind). Such a detection re-projects badly onto the person's body as it is, and well
//! once its left and right are exchanged; [`fit`] tries both, so the view is kept, flipped, rather
//! than lost. A detection that fits as it is is never flipped.

use std::sync::OnceLock;

use glam::Vec3;

use crate::associate::hypothesis::{quantile_error, SubjectOptions};
use crate::camera::Camera;
use crate::data::formats::openpose::PersonKeypoints;
use crate::data::formats::pose2sim::markers::extras;
use crate::skeleton::SkeletonKind;
#[cfg(test)]
use crate::skeleton::BODY_JOINTS;

/// For each joint, its left/right mirror, of the body (18 joints) and of the body with hands (60),
/// each with or without the detector's extra markers after it (a TRC load,
/// [`crate::data::formats::pose2sim::markers`]): a flipped detection's left hand is the hand found at its
/// (mislabelled) right wrist, its left heel the point at its right heel.
fn mirror(joints: usize) -> &'static [usize] {
    static TABLES: OnceLock<Vec<Vec<usize>>> = OnceLock::new();
    let tables = TABLES.get_or_init(|| {
        [SkeletonKind::Body, SkeletonKind::BodyHands]
            .into_iter()
            .flat_map(|kind| {
                let base = kind.skeleton().mirror();
                let extras = extras(kind);
                let with_extras = base.iter().copied().chain(extras.iter().map(|e| {
                    base.len()
                        + extras
                            .iter()
                            .position(|m| *m == e.mirrored())
                            .expect("every extra's mirror is an extra of the same skeleton")
                }));
                [base.clone(), with_extras.collect()]
            })
            .collect()
    });
    tables
        .iter()
        .find(|t| t.len() == joints)
        .unwrap_or_else(|| panic!("no left/right mirror for a detection of {joints} keypoints"))
}

/// `det` with left and right exchanged.
pub fn flipped(det: &PersonKeypoints) -> PersonKeypoints {
    let m = mirror(det.joints.len());
    PersonKeypoints {
        joints: m.iter().map(|&k| det.joints[k]).collect(),
        vis: m.iter().map(|&k| det.vis[k]).collect(),
    }
}

/// How well `det` fits `body` in `cam`: the re-projection error (px) at `opts.assign_quantile`
/// of its body joints, and whether it is the flipped detection that fits, which is only when
/// `det` as it is does not agree (error `agree_px` or more) and flipped it does better. `None`
/// when too few joints can be compared.
pub fn fit(
    cam: &Camera,
    body: &[Option<Vec3>],
    det: &PersonKeypoints,
    opts: &SubjectOptions,
) -> Option<(f32, bool)> {
    let error = |det: &PersonKeypoints| {
        quantile_error(cam, body, det, opts.min_joints, opts.assign_quantile)
    };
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
        let det = PersonKeypoints {
            joints: (0..BODY_JOINTS).map(|j| Vec2::new(j as f32, 0.0)).collect(),
            vis: (0..BODY_JOINTS).map(|j| j as f32 / 20.0).collect(),
        };
        let f = flipped(&det);
        assert_eq!(f.joints[0], det.joints[0]); // Nose stays
        assert_eq!(f.joints[2], det.joints[5]); // RShoulder <- LShoulder
        assert_eq!(f.vis[13], det.vis[10]); // LAnkle <- RAnkle
        assert_eq!(flipped(&f), det);
    }

    #[test]
    fn the_extra_markers_swap_sides_too() {
        // a TRC load: COCO-18 then the 14 extras (hip centre, left toes and heel, right ones,
        // head top, left hand points, right ones); with hands, 60 joints then 8 extras
        for (kind, len) in [(SkeletonKind::Body, 32), (SkeletonKind::BodyHands, 68)] {
            let j = kind.joints();
            let det = PersonKeypoints {
                joints: (0..len).map(|k| Vec2::new(k as f32, 0.0)).collect(),
                vis: vec![1.0; len],
            };
            let f = flipped(&det);
            assert_eq!(f.joints[2], det.joints[5], "{kind:?}: the body still swaps");
            assert_eq!(f.joints[j], det.joints[j], "{kind:?}: the hip centre stays");
            assert_eq!(f.joints[j + 3], det.joints[j + 6], "{kind:?}: LHeel <- RHeel");
            assert_eq!(f.joints[j + 7], det.joints[j + 7], "{kind:?}: the head top stays");
            assert_eq!(flipped(&f), det);
        }
    }
}
