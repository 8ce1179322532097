//! Joint sets: names, order, bones and root.
//!
//! mvlift's body model is the one of the paper, **OpenPose COCO-18**, rooted at the **Neck**. Two
//! other body orders appear in the real data and are mapped onto it: Panoptic's own `coco19`
//! (the 3D ground truth; its `BodyCenter` has no COCO-18 counterpart and is dropped) and OpenPose
//! `BODY_25` (its `MidHip` and six foot points are dropped). Hands are 21 keypoints each in
//! OpenPose hand order; the body-and-hands set is 18 + 2 x 21 = 60 joints: body 0..18, left hand
//! 18..39, right hand 39..60.
//!
//! Mappings are computed by joint name (case-insensitive, so Panoptic's `lShoulder` is OpenPose's
//! `LShoulder`), and the tests compare them with tables written by hand, joint by joint.

use serde::{Deserialize, Serialize};

/// Number of body joints: OpenPose COCO-18, the paper's body model.
pub const BODY_JOINTS: usize = 18;

/// OpenPose COCO-18 body order (the paper's body model).
#[rustfmt::skip]
pub const COCO18_NAMES: [&str; BODY_JOINTS] = [
    "Nose", "Neck", "RShoulder", "RElbow", "RWrist", "LShoulder", "LElbow", "LWrist", "RHip",
    "RKnee", "RAnkle", "LHip", "LKnee", "LAnkle", "REye", "LEye", "REar", "LEar",
];

/// Index of the root (Neck) in COCO-18.
pub const COCO18_ROOT: usize = 1;

/// OpenPose COCO-18 limbs, as in OpenPose's own rendering (parent, child).
#[rustfmt::skip]
pub const COCO18_BONES: [(usize, usize); 17] = [
    (1, 2), (2, 3), (3, 4), // right arm
    (1, 5), (5, 6), (6, 7), // left arm
    (1, 8), (8, 9), (9, 10), // right leg
    (1, 11), (11, 12), (12, 13), // left leg
    (1, 0), (0, 14), (14, 16), (0, 15), (15, 17), // head
];

/// Longest plausible length of each [`COCO18_BONES`] bone, mm, for anyone up to about 2.1 m tall
/// (a 1.62 m adult's bones are roughly 55 % of these): a triangulated bone longer than this is a
/// wrong joint, whatever the subject.
#[rustfmt::skip]
pub const COCO18_BONE_MAX_MM: [f32; 17] = [
    350.0, 450.0, 400.0, // right arm: neck-shoulder, upper arm, forearm
    350.0, 450.0, 400.0, // left arm
    800.0, 650.0, 650.0, // right leg: neck-hip (the torso), thigh, shin
    800.0, 650.0, 650.0, // left leg
    400.0, 150.0, 200.0, 150.0, 200.0, // head: neck-nose, nose-eye, eye-ear (both sides)
];

/// Longest plausible hand bone (and body wrist to hand wrist), mm: a palm is under 130 mm long.
pub const HAND_BONE_MAX_MM: f32 = 200.0;

/// A triangulated bone longer than this times the subject's median length of that bone over its
/// sequence (plus [`BONE_SLACK_MM`]) is implausible: a wrong joint, not an unusual pose.
pub const BONE_RELATIVE_MAX: f32 = 1.6;

/// Added to the relative bound so that short bones (fingers, face) are not dropped for the
/// ordinary triangulation error of their two ends (~10 mm each).
pub const BONE_SLACK_MM: f32 = 30.0;

/// Panoptic Studio `coco19` order (hdPose3d_stage1_coco19), as in the current toolbox README.
#[rustfmt::skip]
pub const PANOPTIC_COCO19_NAMES: [&str; 19] = [
    "Neck", "Nose", "BodyCenter", "lShoulder", "lElbow", "lWrist", "lHip", "lKnee", "lAnkle",
    "rShoulder", "rElbow", "rWrist", "rHip", "rKnee", "rAnkle", "lEye", "lEar", "rEye", "rEar",
];

/// OpenPose BODY_25 order.
#[rustfmt::skip]
pub const BODY25_NAMES: [&str; 25] = [
    "Nose", "Neck", "RShoulder", "RElbow", "RWrist", "LShoulder", "LElbow", "LWrist", "MidHip",
    "RHip", "RKnee", "RAnkle", "LHip", "LKnee", "LAnkle", "REye", "LEye", "REar", "LEar",
    "LBigToe", "LSmallToe", "LHeel", "RBigToe", "RSmallToe", "RHeel",
];

/// OpenPose hand order: wrist, then four points per finger from the palm outwards.
#[rustfmt::skip]
pub const HAND21_NAMES: [&str; 21] = [
    "Wrist", "Thumb1", "Thumb2", "Thumb3", "Thumb4", "Index1", "Index2", "Index3", "Index4",
    "Middle1", "Middle2", "Middle3", "Middle4", "Ring1", "Ring2", "Ring3", "Ring4", "Pinky1",
    "Pinky2", "Pinky3", "Pinky4",
];

/// Number of keypoints of one OpenPose hand.
pub const HAND_JOINTS: usize = 21;

/// First index of the left hand in the 60-joint body-and-hands set.
pub const LEFT_HAND_OFFSET: usize = BODY_JOINTS;
/// First index of the right hand in the 60-joint body-and-hands set.
pub const RIGHT_HAND_OFFSET: usize = BODY_JOINTS + HAND_JOINTS;

/// Which joint set a run uses (config value `skeleton = "body" | "body-hands"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum SkeletonKind {
    /// COCO-18 body, 18 joints.
    #[default]
    Body,
    /// COCO-18 body then left and right OpenPose hands, 60 joints.
    BodyHands,
}

impl SkeletonKind {
    pub fn skeleton(self) -> Skeleton {
        match self {
            SkeletonKind::Body => Skeleton::coco18(),
            SkeletonKind::BodyHands => Skeleton::body_hands(),
        }
    }

    /// Number of joints `J`.
    pub fn joints(self) -> usize {
        match self {
            SkeletonKind::Body => BODY_JOINTS,
            SkeletonKind::BodyHands => BODY_JOINTS + 2 * HAND_JOINTS,
        }
    }

    /// The skeleton's bones with the longest plausible length of each, mm
    /// ([`COCO18_BONE_MAX_MM`], [`HAND_BONE_MAX_MM`]).
    pub fn bone_bounds(self) -> Vec<((usize, usize), f32)> {
        self.skeleton()
            .bones
            .into_iter()
            .map(|bone| {
                let max = match COCO18_BONES.iter().position(|&b| b == bone) {
                    Some(i) => COCO18_BONE_MAX_MM[i],
                    None => HAND_BONE_MAX_MM,
                };
                (bone, max)
            })
            .collect()
    }

    /// The rows of the paper's Table 2 for this set, each a label and the joints it pools: the
    /// body alone has one row ("Body"); body and hands report the body's 18 joints, the 42 hand
    /// keypoints and all 60 ("Body and Hands", the paper's row).
    pub fn table2_groups(self) -> Vec<(&'static str, Vec<usize>)> {
        let body: Vec<usize> = (0..BODY_JOINTS).collect();
        match self {
            SkeletonKind::Body => vec![("Body", body)],
            SkeletonKind::BodyHands => vec![
                ("Body", body),
                ("Hands", (LEFT_HAND_OFFSET..RIGHT_HAND_OFFSET + HAND_JOINTS).collect()),
                ("Body and Hands", (0..self.joints()).collect()),
            ],
        }
    }

    /// Whether hands are part of the set.
    pub fn has_hands(self) -> bool {
        self == SkeletonKind::BodyHands
    }

    /// The config spelling: `"body"` or `"body-hands"`.
    pub fn as_str(self) -> &'static str {
        match self {
            SkeletonKind::Body => "body",
            SkeletonKind::BodyHands => "body-hands",
        }
    }
}

impl std::str::FromStr for SkeletonKind {
    type Err = crate::Error;
    fn from_str(s: &str) -> crate::Result<Self> {
        match s {
            "body" => Ok(SkeletonKind::Body),
            "body-hands" => Ok(SkeletonKind::BodyHands),
            other => Err(crate::Error::Config {
                key: "skeleton".into(),
                msg: format!("`{other}` is not a skeleton; expected \"body\" or \"body-hands\""),
            }),
        }
    }
}

/// A joint set: names in order, bones as (parent, child) index pairs, and the root joint.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Skeleton {
    pub name: String,
    pub joints: Vec<String>,
    pub bones: Vec<(usize, usize)>,
    pub root: usize,
}

impl Skeleton {
    /// OpenPose COCO-18, root Neck.
    pub fn coco18() -> Self {
        Skeleton {
            name: "coco18".into(),
            joints: COCO18_NAMES.iter().map(|s| s.to_string()).collect(),
            bones: COCO18_BONES.to_vec(),
            root: COCO18_ROOT,
        }
    }

    /// Panoptic coco19, root Neck (index 0).
    #[rustfmt::skip]
    pub fn panoptic_coco19() -> Self {
        Skeleton {
            name: "panoptic-coco19".into(),
            joints: PANOPTIC_COCO19_NAMES.iter().map(|s| s.to_string()).collect(),
            // Panoptic toolbox drawing order (0-based).
            bones: vec![
                (0, 1), (0, 3), (3, 4), (4, 5), (0, 2), (2, 6), (6, 7), (7, 8), (2, 12),
                (12, 13), (13, 14), (0, 9), (9, 10), (10, 11), (1, 15), (15, 16), (1, 17),
                (17, 18),
            ],
            root: 0,
        }
    }

    /// OpenPose BODY_25, root Neck (index 1).
    #[rustfmt::skip]
    pub fn body25() -> Self {
        Skeleton {
            name: "body25".into(),
            joints: BODY25_NAMES.iter().map(|s| s.to_string()).collect(),
            bones: vec![
                (1, 8), (1, 2), (1, 5), (2, 3), (3, 4), (5, 6), (6, 7), (8, 9), (9, 10), (10, 11),
                (8, 12), (12, 13), (13, 14), (1, 0), (0, 15), (15, 17), (0, 16), (16, 18),
                (14, 19), (19, 20), (14, 21), (11, 22), (22, 23), (11, 24),
            ],
            root: 1,
        }
    }

    /// One OpenPose hand (21 keypoints), root Wrist.
    pub fn hand21() -> Self {
        Skeleton {
            name: "hand21".into(),
            joints: HAND21_NAMES.iter().map(|s| s.to_string()).collect(),
            bones: hand_bones(0),
            root: 0,
        }
    }

    /// COCO-18 body, then left hand (`L_` + hand name), then right hand (`R_` + hand name).
    /// Each hand's wrist keypoint hangs off the body wrist of its side.
    pub fn body_hands() -> Self {
        let mut joints: Vec<String> = COCO18_NAMES.iter().map(|s| s.to_string()).collect();
        joints.extend(HAND21_NAMES.iter().map(|s| format!("L_{s}")));
        joints.extend(HAND21_NAMES.iter().map(|s| format!("R_{s}")));
        let lwrist = 7;
        let rwrist = 4;
        let mut bones = COCO18_BONES.to_vec();
        bones.push((lwrist, LEFT_HAND_OFFSET));
        bones.extend(hand_bones(LEFT_HAND_OFFSET));
        bones.push((rwrist, RIGHT_HAND_OFFSET));
        bones.extend(hand_bones(RIGHT_HAND_OFFSET));
        Skeleton { name: "body-hands".into(), joints, bones, root: COCO18_ROOT }
    }

    /// Number of joints `J`.
    pub fn len(&self) -> usize {
        self.joints.len()
    }

    pub fn is_empty(&self) -> bool {
        self.joints.is_empty()
    }

    /// Index of a joint by name (case-insensitive).
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.eq_ignore_ascii_case(name))
    }

    /// For each joint of `self`, the index of the same-named joint in `source`, or `None` if the
    /// source lacks it. `out[j] = source index`: a pose in `source` order maps to `self` order by
    /// `target[j] = src[map[j]]`.
    pub fn mapping_from(&self, source: &Skeleton) -> Vec<Option<usize>> {
        self.joints.iter().map(|j| source.index_of(j)).collect()
    }

    /// For each joint, the index of its left/right mirror image (itself for centre joints).
    /// A joint named `R...`/`L...` (or `r...`/`l...`, `R_...`/`L_...`) swaps with its namesake.
    pub fn mirror(&self) -> Vec<usize> {
        (0..self.len())
            .map(|j| {
                let name = &self.joints[j];
                let swapped = swap_side(name);
                swapped.and_then(|s| self.index_of(&s)).unwrap_or(j)
            })
            .collect()
    }
}

/// `R` <-> `L` on the first letter, when the next letter starts a word (`RShoulder`, `lEye`,
/// `L_Wrist`); `None` for centre joints such as `Nose` or `Neck`.
fn swap_side(name: &str) -> Option<String> {
    let mut chars = name.chars();
    let first = chars.next()?;
    let second = chars.next()?;
    if !(second.is_ascii_uppercase() || second == '_') {
        return None;
    }
    let swapped = match first {
        'R' => 'L',
        'L' => 'R',
        'r' => 'l',
        'l' => 'r',
        _ => return None,
    };
    Some(format!("{swapped}{}", &name[1..]))
}

/// OpenPose hand limbs: each finger is a chain from the wrist, offset to where the hand starts.
fn hand_bones(offset: usize) -> Vec<(usize, usize)> {
    let mut bones = Vec::with_capacity(20);
    for finger in 0..5 {
        let base = 1 + 4 * finger;
        bones.push((offset, offset + base));
        for k in 0..3 {
            bones.push((offset + base + k, offset + base + k + 1));
        }
    }
    bones
}

/// coco19 index of each COCO-18 joint (BodyCenter, coco19 index 2, is dropped).
pub fn coco19_to_coco18() -> [usize; 18] {
    let map = Skeleton::coco18().mapping_from(&Skeleton::panoptic_coco19());
    let mut out = [0usize; 18];
    for (o, m) in out.iter_mut().zip(map) {
        *o = m.expect("every COCO-18 joint has a coco19 namesake");
    }
    out
}

/// BODY_25 index of each COCO-18 joint (MidHip and the feet are dropped).
pub fn body25_to_coco18() -> [usize; 18] {
    let map = Skeleton::coco18().mapping_from(&Skeleton::body25());
    let mut out = [0usize; 18];
    for (o, m) in out.iter_mut().zip(map) {
        *o = m.expect("every COCO-18 joint has a BODY_25 namesake");
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_bone_has_a_plausible_bound() {
        let body = SkeletonKind::Body.bone_bounds();
        assert_eq!(body.len(), COCO18_BONES.len());
        // the torso is the longest body bone, the face's the shortest
        assert_eq!(body[6], ((1, 8), 800.0));
        assert_eq!(body[13], ((0, 14), 150.0));
        let hands = SkeletonKind::BodyHands.bone_bounds();
        assert_eq!(hands.len(), SkeletonKind::BodyHands.skeleton().bones.len());
        assert_eq!(&hands[..COCO18_BONES.len()], &body[..]);
        assert!(hands[COCO18_BONES.len()..].iter().all(|&(_, m)| m == HAND_BONE_MAX_MM));
    }

    #[test]
    fn coco19_maps_joint_by_joint() {
        // Written by hand from the two orders in the module docs.
        let expected = [
            1,  // Nose      <- coco19 1 Nose
            0,  // Neck      <- 0 Neck
            9,  // RShoulder <- 9 rShoulder
            10, // RElbow    <- 10 rElbow
            11, // RWrist    <- 11 rWrist
            3,  // LShoulder <- 3 lShoulder
            4,  // LElbow    <- 4 lElbow
            5,  // LWrist    <- 5 lWrist
            12, // RHip      <- 12 rHip
            13, // RKnee     <- 13 rKnee
            14, // RAnkle    <- 14 rAnkle
            6,  // LHip      <- 6 lHip
            7,  // LKnee     <- 7 lKnee
            8,  // LAnkle    <- 8 lAnkle
            17, // REye      <- 17 rEye
            15, // LEye      <- 15 lEye
            18, // REar      <- 18 rEar
            16, // LEar      <- 16 lEar
        ];
        assert_eq!(coco19_to_coco18(), expected);
        assert!(!coco19_to_coco18().contains(&2), "BodyCenter must be dropped");
    }

    #[test]
    fn body25_maps_joint_by_joint() {
        // BODY_25 is COCO-18 with MidHip inserted at 8 and feet appended at 19..25.
        let expected = [0, 1, 2, 3, 4, 5, 6, 7, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18];
        assert_eq!(body25_to_coco18(), expected);
    }

    #[test]
    fn body_hands_layout() {
        let s = Skeleton::body_hands();
        assert_eq!(s.len(), 60);
        assert_eq!(s.joints[LEFT_HAND_OFFSET], "L_Wrist");
        assert_eq!(s.joints[RIGHT_HAND_OFFSET], "R_Wrist");
        assert_eq!(s.joints[59], "R_Pinky4");
        assert_eq!(s.root, 1);
        assert_eq!(s.joints[s.root], "Neck");
        // a tree: J - 1 bones, every non-root joint is a child exactly once
        assert_eq!(s.bones.len(), 59);
        let mut is_child = vec![0; 60];
        for &(p, c) in &s.bones {
            assert!(p < 60 && c < 60);
            is_child[c] += 1;
        }
        for (j, &n) in is_child.iter().enumerate() {
            assert_eq!(n, if j == s.root { 0 } else { 1 }, "joint {}", s.joints[j]);
        }
    }

    #[test]
    fn coco18_is_a_tree_rooted_at_neck() {
        let s = Skeleton::coco18();
        let mut is_child = [0; 18];
        for &(_, c) in &s.bones {
            is_child[c] += 1;
        }
        assert_eq!(is_child[1], 0);
        assert!(is_child.iter().enumerate().all(|(j, &n)| j == 1 || n == 1));
    }

    #[test]
    fn mirror_swaps_sides() {
        let s = Skeleton::coco18();
        let m = s.mirror();
        assert_eq!(m[0], 0); // Nose
        assert_eq!(m[1], 1); // Neck
        assert_eq!(m[2], 5); // RShoulder <-> LShoulder
        assert_eq!(m[10], 13); // RAnkle <-> LAnkle
        assert_eq!(m[16], 17); // REar <-> LEar
        let bh = Skeleton::body_hands();
        let mb = bh.mirror();
        assert_eq!(mb[LEFT_HAND_OFFSET + 4], RIGHT_HAND_OFFSET + 4);
        let p = Skeleton::panoptic_coco19().mirror();
        assert_eq!(p[3], 9); // lShoulder <-> rShoulder
        assert_eq!(p[2], 2); // BodyCenter
    }

    #[test]
    fn kind_parses_and_counts() {
        assert_eq!("body".parse::<SkeletonKind>().unwrap(), SkeletonKind::Body);
        assert_eq!("body-hands".parse::<SkeletonKind>().unwrap().joints(), 60);
        assert!("hands".parse::<SkeletonKind>().is_err());
        assert_eq!(SkeletonKind::Body.skeleton().len(), SkeletonKind::Body.joints());
    }
}
