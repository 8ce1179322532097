//! The detector's markers for OpenSim: every keypoint that pose2sim's skeleton for the detector's
//! set names, under pose2sim's name, including those mvlift's skeletons have no joint for (feet,
//! head top, hip centre, COCO-WholeBody's three hand points).
//!
//! Those are [`Extra`]s. The loader keeps them only when asked (`LoadOptions::markers`, for TRC
//! output): every view and pose then holds the skeleton's `J` joints followed by the skeleton's
//! extras ([`extras`]), triangulated with the same consensus as the body; the training path,
//! which never asks, keeps `J`. [`trc_markers`] says, for a set, which slot of that vector each
//! of pose2sim's markers is.
//!
//! pose2sim's markers are the nodes with an `id` of its skeleton trees, in `RenderTree` order
//! (pre-order, as written), which is what its triangulation writes (`keypoints_names` in
//! `triangulate_all`, `Pose2Sim/triangulation.py`). The tables below are `Pose2Sim/skeletons.py`
//! of pose2sim 0.9.12: `BODY_25B`, `BODY_25`, `HALPE_26` and `COCO` are the same in 0.8.4 and
//! today; `COCO_17` is not in 0.8; `COCO_133` is 0.9's (today named `COCO_133_WRIST`, while
//! today's `COCO_133` adds the finger joints and the face).

use crate::keypoint_sets::{BodySource, KeypointSet};
use crate::skeleton::{
    SkeletonKind, BODY_JOINTS, HAND_JOINTS, LEFT_HAND_OFFSET, RIGHT_HAND_OFFSET,
};

/// A keypoint some set has and mvlift's skeletons do not (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Extra {
    /// BODY_25's `MidHip` (pose2sim's `CHip`), HALPE-26's `Hip`.
    HipCentre,
    LBigToe,
    LSmallToe,
    LHeel,
    RBigToe,
    RSmallToe,
    RHeel,
    /// BODY_25B's `HeadTop`, HALPE-26's `Head` (both pose2sim's `Head`).
    HeadTop,
    /// COCO-WholeBody's left hand point 2 (`Thumb2`), pose2sim's `LThumb`.
    LThumb,
    /// Left hand point 5 (`Index1`), pose2sim's `LIndex`.
    LIndex,
    /// Left hand point 17 (`Pinky1`), pose2sim's `LPinky`.
    LPinky,
    RThumb,
    RIndex,
    RPinky,
}

/// Every extra, in slot order; the last six are hand points, joints of the body-and-hands skeleton.
#[rustfmt::skip]
const ALL_EXTRAS: [Extra; 14] = [
    Extra::HipCentre,
    Extra::LBigToe,
    Extra::LSmallToe,
    Extra::LHeel,
    Extra::RBigToe,
    Extra::RSmallToe,
    Extra::RHeel,
    Extra::HeadTop,
    Extra::LThumb,
    Extra::LIndex,
    Extra::LPinky,
    Extra::RThumb,
    Extra::RIndex,
    Extra::RPinky,
];

/// The extras kept after `skeleton`'s joints, in slot order: with hands, the hand points are
/// joints already.
pub fn extras(skeleton: SkeletonKind) -> &'static [Extra] {
    match skeleton {
        SkeletonKind::Body => &ALL_EXTRAS,
        SkeletonKind::BodyHands => &ALL_EXTRAS[..8],
    }
}

impl Extra {
    /// The same point on the other side (itself for the centre points): what a detection
    /// labelled left for right holds in its slot.
    pub fn mirrored(self) -> Self {
        use Extra::*;
        match self {
            LBigToe => RBigToe,
            LSmallToe => RSmallToe,
            LHeel => RHeel,
            RBigToe => LBigToe,
            RSmallToe => LSmallToe,
            RHeel => LHeel,
            LThumb => RThumb,
            LIndex => RIndex,
            LPinky => RPinky,
            RThumb => LThumb,
            RIndex => LIndex,
            RPinky => LPinky,
            HipCentre | HeadTop => self,
        }
    }

    /// Which keypoint of `set` this is, if the set has it: by the set's own name, or, for the
    /// hand points, by position in COCO-WholeBody's hands (OpenPose hand order).
    pub fn source(self, set: KeypointSet) -> Option<usize> {
        let by_name = |names: &[&str]| {
            set.body_names().iter().position(|n| names.iter().any(|m| n.eq_ignore_ascii_case(m)))
        };
        let hand =
            |left: bool, k: usize| set.hands_in_body().map(|(l, r)| if left { l } else { r } + k);
        match self {
            Self::HipCentre => by_name(&["MidHip", "Hip"]),
            Self::LBigToe => by_name(&["LBigToe"]),
            Self::LSmallToe => by_name(&["LSmallToe"]),
            Self::LHeel => by_name(&["LHeel"]),
            Self::RBigToe => by_name(&["RBigToe"]),
            Self::RSmallToe => by_name(&["RSmallToe"]),
            Self::RHeel => by_name(&["RHeel"]),
            Self::HeadTop => by_name(&["HeadTop", "Head"]),
            Self::LThumb => hand(true, 2),
            Self::LIndex => hand(true, 5),
            Self::LPinky => hand(true, 17),
            Self::RThumb => hand(false, 2),
            Self::RIndex => hand(false, 5),
            Self::RPinky => hand(false, 17),
        }
    }
}

/// pose2sim's markers for a set: (name, keypoint id), in its skeleton's order (module docs).
#[rustfmt::skip]
pub fn pose2sim_markers(set: KeypointSet) -> &'static [(&'static str, usize)] {
    match set {
        KeypointSet::Body25b => &[
            ("RHip", 12), ("RKnee", 14), ("RAnkle", 16), ("RBigToe", 22), ("RSmallToe", 23), ("RHeel", 24),
            ("LHip", 11), ("LKnee", 13), ("LAnkle", 15), ("LBigToe", 19), ("LSmallToe", 20), ("LHeel", 21),
            ("Neck", 17), ("Head", 18), ("Nose", 0),
            ("RShoulder", 6), ("RElbow", 8), ("RWrist", 10), ("LShoulder", 5), ("LElbow", 7), ("LWrist", 9),
        ],
        KeypointSet::Body25 => &[
            ("CHip", 8), ("RHip", 9), ("RKnee", 10), ("RAnkle", 11), ("RBigToe", 22), ("RSmallToe", 23), ("RHeel", 24),
            ("LHip", 12), ("LKnee", 13), ("LAnkle", 14), ("LBigToe", 19), ("LSmallToe", 20), ("LHeel", 21),
            ("Neck", 1), ("Nose", 0),
            ("RShoulder", 2), ("RElbow", 3), ("RWrist", 4), ("LShoulder", 5), ("LElbow", 6), ("LWrist", 7),
        ],
        KeypointSet::Halpe26 => &[
            ("Hip", 19), ("RHip", 12), ("RKnee", 14), ("RAnkle", 16), ("RBigToe", 21), ("RSmallToe", 23), ("RHeel", 25),
            ("LHip", 11), ("LKnee", 13), ("LAnkle", 15), ("LBigToe", 20), ("LSmallToe", 22), ("LHeel", 24),
            ("Neck", 18), ("Head", 17), ("Nose", 0),
            ("RShoulder", 6), ("RElbow", 8), ("RWrist", 10), ("LShoulder", 5), ("LElbow", 7), ("LWrist", 9),
        ],
        KeypointSet::Coco17 => &[
            ("RHip", 12), ("RKnee", 14), ("RAnkle", 16), ("LHip", 11), ("LKnee", 13), ("LAnkle", 15), ("Nose", 0),
            ("RShoulder", 6), ("RElbow", 8), ("RWrist", 10), ("LShoulder", 5), ("LElbow", 7), ("LWrist", 9),
        ],
        KeypointSet::Wholebody133 => &[
            ("RHip", 12), ("RKnee", 14), ("RAnkle", 16), ("RBigToe", 20), ("RSmallToe", 21), ("RHeel", 22),
            ("LHip", 11), ("LKnee", 13), ("LAnkle", 15), ("LBigToe", 17), ("LSmallToe", 18), ("LHeel", 19),
            ("Nose", 0), ("REye", 2), ("LEye", 1),
            ("RShoulder", 6), ("RElbow", 8), ("RWrist", 10), ("RThumb", 114), ("RIndex", 117), ("RPinky", 129),
            ("LShoulder", 5), ("LElbow", 7), ("LWrist", 9), ("LThumb", 93), ("LIndex", 96), ("LPinky", 108),
        ],
        // pose2sim's `COCO`: OpenPose's 18-keypoint model (no eyes nor ears in its tree)
        KeypointSet::Coco18 => &[
            ("RHip", 8), ("RKnee", 9), ("RAnkle", 10), ("LHip", 11), ("LKnee", 12), ("LAnkle", 13), ("Neck", 1), ("Nose", 0),
            ("RShoulder", 2), ("RElbow", 3), ("RWrist", 4), ("LShoulder", 5), ("LElbow", 6), ("LWrist", 7),
        ],
    }
}

/// The name pose2sim gives the set's skeleton (its Config.toml `pose_model`).
pub fn pose2sim_name(set: KeypointSet) -> &'static str {
    match set {
        KeypointSet::Coco18 => "COCO",
        KeypointSet::Body25 => "BODY_25",
        KeypointSet::Body25b => "BODY_25B",
        KeypointSet::Coco17 => "COCO_17",
        KeypointSet::Halpe26 => "HALPE_26",
        KeypointSet::Wholebody133 => "COCO_133",
    }
}

/// Where keypoint `id` of `set` is in a pose of `skeleton` loaded with markers: a skeleton
/// joint, or `J + e` for the `e`-th extra; `None` if neither holds it.
pub fn slot(set: KeypointSet, skeleton: SkeletonKind, id: usize) -> Option<usize> {
    if let Some(k) = set.body_sources().iter().position(|s| *s == BodySource::Index(id)) {
        return Some(k);
    }
    if let (true, Some((l, r))) = (skeleton.has_hands(), set.hands_in_body()) {
        if (l..l + HAND_JOINTS).contains(&id) {
            return Some(LEFT_HAND_OFFSET + id - l);
        }
        if (r..r + HAND_JOINTS).contains(&id) {
            return Some(RIGHT_HAND_OFFSET + id - r);
        }
    }
    extras(skeleton).iter().position(|e| e.source(set) == Some(id)).map(|e| skeleton.joints() + e)
}

/// The markers of a TRC: pose2sim's names, and where each is in a pose loaded with markers.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TrcMarkers {
    pub names: Vec<String>,
    /// Index into a pose of `J + extras` joints, one per name.
    pub slots: Vec<usize>,
}

/// pose2sim's markers of `set` and their slots in a `skeleton` pose loaded with markers. Every
/// marker of every set has one (tested); an error would name the one without.
pub fn trc_markers(set: KeypointSet, skeleton: SkeletonKind) -> Result<TrcMarkers, String> {
    let mut out = TrcMarkers { names: Vec::new(), slots: Vec::new() };
    for &(name, id) in pose2sim_markers(set) {
        let s = slot(set, skeleton, id).ok_or_else(|| {
            format!(
                "pose2sim's {} marker {name} (keypoint {id}) has no place in a `{}` pose",
                pose2sim_name(set),
                skeleton.as_str()
            )
        })?;
        out.names.push(name.to_string());
        out.slots.push(s);
    }
    debug_assert!(out.slots.iter().all(|&s| s < BODY_JOINTS + 2 * HAND_JOINTS + ALL_EXTRAS.len()));
    Ok(out)
}
