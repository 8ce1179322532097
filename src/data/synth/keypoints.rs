//! From the 21-joint body to the keypoints a dataset holds: Panoptic's coco19 body and two
//! OpenPose hands, in the world frame (Panoptic: -Y up, mm).
//!
//! Joints that exist in the body map one to one (shoulders, elbows, wrists, hips, knees, ankles);
//! Neck is the base of the neck, BodyCenter the pelvis (the midpoint of the hips). The face
//! (nose, eyes, ears) is the head centre plus fixed offsets turned by the head's rotation; the
//! hands hang from the wrists along the forearms ([`super::body::hands`]).

use glam::Vec3;

use crate::data::synth::body::hands::{hand_keypoints, HandState, N_HAND};
use crate::data::synth::body::subjects::Subject;
use crate::data::synth::body::tree::{j, stage_to_world, BodyPose};

/// Panoptic coco19 joint count and order.
pub const N_COCO19: usize = 19;
pub mod c19 {
    pub const NECK: usize = 0;
    pub const NOSE: usize = 1;
    pub const BODY_CENTER: usize = 2;
    pub const L_SHOULDER: usize = 3;
    pub const L_ELBOW: usize = 4;
    pub const L_WRIST: usize = 5;
    pub const L_HIP: usize = 6;
    pub const L_KNEE: usize = 7;
    pub const L_ANKLE: usize = 8;
    pub const R_SHOULDER: usize = 9;
    pub const R_ELBOW: usize = 10;
    pub const R_WRIST: usize = 11;
    pub const R_HIP: usize = 12;
    pub const R_KNEE: usize = 13;
    pub const R_ANKLE: usize = 14;
    pub const L_EYE: usize = 15;
    pub const L_EAR: usize = 16;
    pub const R_EYE: usize = 17;
    pub const R_EAR: usize = 18;
}

/// Body joint feeding each coco19 joint that maps one to one (`None`: face or built).
#[rustfmt::skip]
const FROM_BODY: [Option<usize>; N_COCO19] = [
    Some(j::NECK),
    None,
    Some(j::PELVIS),
    Some(j::L_SHOULDER),
    Some(j::L_ELBOW),
    Some(j::L_WRIST),
    Some(j::L_HIP),
    Some(j::L_KNEE),
    Some(j::L_ANKLE),
    Some(j::R_SHOULDER),
    Some(j::R_ELBOW),
    Some(j::R_WRIST),
    Some(j::R_HIP),
    Some(j::R_KNEE),
    Some(j::R_ANKLE),
    None,
    None,
    None,
    None,
];

/// Face points in the head's local frame (+x where the face looks, +y the crown, +z the
/// subject's right), mm, for a head of scale 1 (the clips' README offsets).
#[rustfmt::skip]
const FACE: [(usize, [f32; 3]); 5] = [
    (c19::NOSE, [100.0, -10.0, 0.0]),
    (c19::L_EYE, [85.0, 30.0, -32.0]),
    (c19::R_EYE, [85.0, 30.0, 32.0]),
    (c19::L_EAR, [0.0, 0.0, -75.0]),
    (c19::R_EAR, [0.0, 0.0, 75.0]),
];

/// Everything one person shows in one frame, world frame, mm.
///
/// # Shapes
/// - `body`:  (19,) Panoptic coco19 order
/// - `hands`: (2, 21) left hand then right hand, OpenPose hand order
/// - `extra`: (4,) points used only for occlusion volumes:
///   `[head centre, head top, left foot middle, right foot middle]`
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Keypoints {
    pub body: [Vec3; N_COCO19],
    pub hands: [[Vec3; N_HAND]; 2],
    pub extra: [Vec3; 4],
}

/// Builds the keypoints of `pose` (stage frame) for `subject` with hand articulations
/// `hands = [left, right]`, converted to the world frame.
pub fn keypoints(pose: &BodyPose, subject: &Subject, hands: &[HandState; 2]) -> Keypoints {
    let p = &pose.joints;
    let mut body = [Vec3::ZERO; N_COCO19];
    for (k, src) in FROM_BODY.iter().enumerate() {
        if let Some(i) = src {
            body[k] = p[*i];
        }
    }
    for &(k, off) in FACE.iter() {
        body[k] = p[j::HEAD] + pose.head * (Vec3::from_array(off) * subject.head_scale);
    }
    let right = (p[j::R_SHOULDER] - p[j::L_SHOULDER]) + (p[j::R_HIP] - p[j::L_HIP]);
    let left_hand = hand_keypoints(
        p[j::L_SHOULDER],
        p[j::L_ELBOW],
        p[j::L_WRIST],
        right,
        -1.0,
        subject.hand_scale,
        &hands[0],
    );
    let right_hand = hand_keypoints(
        p[j::R_SHOULDER],
        p[j::R_ELBOW],
        p[j::R_WRIST],
        right,
        1.0,
        subject.hand_scale,
        &hands[1],
    );
    let mut out = Keypoints {
        body,
        hands: [left_hand, right_hand],
        extra: [
            p[j::HEAD],
            p[j::HEAD_TOP],
            0.5 * (p[j::L_HEEL] + p[j::L_TOE]),
            0.5 * (p[j::R_HEEL] + p[j::R_TOE]),
        ],
    };
    for q in out.body.iter_mut().chain(out.hands.iter_mut().flatten()).chain(out.extra.iter_mut()) {
        *q = stage_to_world(*q);
    }
    out
}

impl Keypoints {
    pub fn is_finite(&self) -> bool {
        self.body
            .iter()
            .chain(self.hands.iter().flatten())
            .chain(self.extra.iter())
            .all(|p| p.is_finite())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::synth::motion::procedural::{forward_kinematics, Dofs};

    #[test]
    fn coco19_indices_match_the_skeleton_names() {
        use crate::skeleton::PANOPTIC_COCO19_NAMES as N;
        let pairs = [
            (c19::NECK, "Neck"),
            (c19::NOSE, "Nose"),
            (c19::BODY_CENTER, "BodyCenter"),
            (c19::L_SHOULDER, "lShoulder"),
            (c19::L_ELBOW, "lElbow"),
            (c19::L_WRIST, "lWrist"),
            (c19::L_HIP, "lHip"),
            (c19::L_KNEE, "lKnee"),
            (c19::L_ANKLE, "lAnkle"),
            (c19::R_SHOULDER, "rShoulder"),
            (c19::R_ELBOW, "rElbow"),
            (c19::R_WRIST, "rWrist"),
            (c19::R_HIP, "rHip"),
            (c19::R_KNEE, "rKnee"),
            (c19::R_ANKLE, "rAnkle"),
            (c19::L_EYE, "lEye"),
            (c19::L_EAR, "lEar"),
            (c19::R_EYE, "rEye"),
            (c19::R_EAR, "rEar"),
        ];
        for (i, name) in pairs {
            assert_eq!(N[i], name);
        }
        assert_eq!(N_HAND, crate::skeleton::HAND_JOINTS);
    }

    #[test]
    fn face_points_sit_in_front_of_the_head_and_sides_are_right() {
        let s = Subject::sample(2, 0);
        let pose = forward_kinematics(&Dofs::default(), &s);
        let k = keypoints(&pose, &s, &[HandState::default(); 2]);
        // world is -Y up: the nose is above the neck (smaller y) and in front (+x, heading 0)
        assert!(k.body[c19::NOSE].y < k.body[c19::NECK].y - 100.0);
        assert!(k.body[c19::NOSE].x > k.body[c19::NECK].x + 50.0);
        // stage +z (right) is world -z
        assert!(k.body[c19::R_EAR].z < k.body[c19::L_EAR].z);
        assert!(k.body[c19::R_SHOULDER].z < k.body[c19::L_SHOULDER].z);
        assert!(k.body[c19::R_EYE].z < k.body[c19::L_EYE].z);
        // the feet are on the floor y = 0 and the head above it
        assert!(k.body[c19::L_ANKLE].y < 0.0 && k.body[c19::L_ANKLE].y > -120.0);
        // hands hang below the wrists
        assert!(k.hands[0][12].y > k.body[c19::L_WRIST].y + 100.0);
        assert!(k.is_finite());
    }
}
