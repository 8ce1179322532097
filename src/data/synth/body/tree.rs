//! The rig's internal body: the 21-joint tree of the motion-capture clips
//! (`data/mocap/README.md`), shared by both motion sources so that retargeting, face
//! points, hands, occlusion and detection are written once.
//!
//! # Frames
//! Bodies are built in the **stage** frame of the clips: Y up, floor `y = 0`, millimetres. A body
//! at heading 0 faces +x with its right side at +z. The dataset's **world** frame is Panoptic's:
//! -Y up, floor `y = 0`. [`stage_to_world`] is the 180-degree turn about x between them
//! (`(x, y, z) -> (x, -y, -z)`), a proper rotation, so no body is mirrored by it.

use glam::{Quat, Vec3};

/// Number of joints in the body tree.
pub const N_JOINTS: usize = 21;

/// Joint indices, as in the clips.
pub mod j {
    pub const PELVIS: usize = 0;
    pub const CHEST: usize = 1;
    pub const NECK: usize = 2;
    pub const HEAD: usize = 3;
    pub const HEAD_TOP: usize = 4;
    pub const R_HIP: usize = 5;
    pub const R_KNEE: usize = 6;
    pub const R_ANKLE: usize = 7;
    pub const R_HEEL: usize = 8;
    pub const R_TOE: usize = 9;
    pub const L_HIP: usize = 10;
    pub const L_KNEE: usize = 11;
    pub const L_ANKLE: usize = 12;
    pub const L_HEEL: usize = 13;
    pub const L_TOE: usize = 14;
    pub const R_SHOULDER: usize = 15;
    pub const R_ELBOW: usize = 16;
    pub const R_WRIST: usize = 17;
    pub const L_SHOULDER: usize = 18;
    pub const L_ELBOW: usize = 19;
    pub const L_WRIST: usize = 20;
}

/// Joint names in index order, exactly as the clip files spell them.
#[rustfmt::skip]
pub const NAMES: [&str; N_JOINTS] = [
    "pelvis", "chest", "neck", "head", "head_top", "right_hip", "right_knee", "right_ankle",
    "right_heel", "right_toe", "left_hip", "left_knee", "left_ankle", "left_heel", "left_toe",
    "right_shoulder", "right_elbow", "right_wrist", "left_shoulder", "left_elbow", "left_wrist",
];

/// Parent of each joint (`-1` for the root); parents always come first.
#[rustfmt::skip]
pub const PARENTS: [i32; N_JOINTS] = [-1, 0, 1, 2, 3, 0, 5, 6, 7, 7, 0, 10, 11, 12, 12, 1, 15, 16, 1, 18, 19];

/// Left/right joint pairs (right, left), for mirroring.
#[rustfmt::skip]
pub const MIRROR_PAIRS: [(usize, usize); 8] = [
    (j::R_HIP, j::L_HIP),
    (j::R_KNEE, j::L_KNEE),
    (j::R_ANKLE, j::L_ANKLE),
    (j::R_HEEL, j::L_HEEL),
    (j::R_TOE, j::L_TOE),
    (j::R_SHOULDER, j::L_SHOULDER),
    (j::R_ELBOW, j::L_ELBOW),
    (j::R_WRIST, j::L_WRIST),
];

/// Rest-pose offset of each joint from its parent, metres, all rotations at identity (arms
/// hanging, legs straight), in the clips' body frame (+x forward, +y up, +z right). The lengths
/// are the README's bone table; the directions follow the URDF: the spine and head go straight
/// up, hips straight out, legs and arms straight down, shoulders up-and-out from the chest
/// (0.366 m apart, 2 cm above the neck base), heel and toe at the sole's back and front.
#[rustfmt::skip]
pub const REST_OFFSETS_M: [[f32; 3]; N_JOINTS] = [
    [0.0, 0.0, 0.0],         // pelvis (root)
    [0.0, 0.2362, 0.0],      // chest
    [0.0, 0.2239, 0.0],      // neck
    [0.0, 0.1750, 0.0],      // head
    [0.0, 0.1025, 0.0],      // head_top
    [0.0, 0.0, 0.0849],      // right_hip
    [0.0, -0.4215, 0.0],     // right_knee
    [0.0, -0.4099, 0.0],     // right_ankle
    [-0.0435, -0.0500, 0.0], // right_heel
    [0.1335, -0.0500, 0.0],  // right_toe
    [0.0, 0.0, -0.0849],     // left_hip
    [0.0, -0.4215, 0.0],     // left_knee
    [0.0, -0.4099, 0.0],     // left_ankle
    [-0.0435, -0.0500, 0.0], // left_heel
    [0.1335, -0.0500, 0.0],  // left_toe
    [0.0, 0.2447, 0.1830],   // right_shoulder
    [0.0, -0.2748, 0.0],     // right_elbow
    [0.0, -0.2589, 0.0],     // right_wrist
    [0.0, 0.2447, -0.1830],  // left_shoulder
    [0.0, -0.2748, 0.0],     // left_elbow
    [0.0, -0.2589, 0.0],     // left_wrist
];

/// Rest bone lengths, mm: `REST_BONES_MM[i] = |joint i - parent(i)|` (0 for the root).
pub fn rest_bones_mm() -> [f32; N_JOINTS] {
    let mut b = [0.0; N_JOINTS];
    for (i, o) in REST_OFFSETS_M.iter().enumerate() {
        b[i] = Vec3::from_array(*o).length() * 1000.0;
    }
    b
}

/// One body pose in the stage frame.
///
/// # Shapes
/// - `joints`: (21,) points, mm, stage frame (Y up)
/// - `head`:   rotation of the head (neck link) local frame into the stage frame; local +x is
///   where the face looks, +y the crown, +z the subject's right
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyPose {
    pub joints: [Vec3; N_JOINTS],
    pub head: Quat,
}

impl BodyPose {
    /// Rigid motion of the whole body: `p -> rot * p + shift` (the head turns with it).
    pub fn transformed(&self, rot: Quat, shift: Vec3) -> BodyPose {
        let mut out = *self;
        for p in out.joints.iter_mut() {
            *p = rot * *p + shift;
        }
        out.head = (rot * self.head).normalize();
        out
    }

    /// The lowest point of the body (its smallest y), mm.
    pub fn lowest(&self) -> f32 {
        self.joints.iter().map(|p| p.y).fold(f32::INFINITY, f32::min)
    }

    /// Mirror image through the body's sagittal plane (z -> -z), with left and right relabelled
    /// so that the result is again a body whose right side is its right. The head's rotation is
    /// conjugated by the same reflection, `R' = M R M`, which for `M = diag(1, 1, -1)` is the
    /// quaternion `(w, -x, -y, z)`.
    pub fn mirrored(&self) -> BodyPose {
        let mut out = *self;
        for p in out.joints.iter_mut() {
            p.z = -p.z;
        }
        for &(r, l) in MIRROR_PAIRS.iter() {
            out.joints.swap(r, l);
        }
        let q = self.head;
        out.head = Quat::from_xyzw(-q.x, -q.y, q.z, q.w);
        out
    }

    /// True when every coordinate and the head rotation are finite.
    pub fn is_finite(&self) -> bool {
        self.joints.iter().all(|p| p.is_finite()) && self.head.is_finite()
    }
}

/// Stage (Y up, mm) to dataset world (Panoptic: -Y up, mm): a 180-degree turn about x.
pub fn stage_to_world(p: Vec3) -> Vec3 {
    Vec3::new(p.x, -p.y, -p.z)
}

/// Heading of a body in the stage frame: the angle about +y of its forward direction, taken
/// perpendicular to the hip line (left hip -> right hip is the body's +z). Radians; 0 = facing +x.
pub fn heading(pose: &BodyPose) -> f32 {
    let right = pose.joints[j::R_HIP] - pose.joints[j::L_HIP];
    // forward = up x right (for right = +z, up = +y: forward = +x)
    let fwd = Vec3::Y.cross(right);
    // rotation about +y by psi maps +x to (cos psi, 0, -sin psi)
    (-fwd.z).atan2(fwd.x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rest_bones_match_the_clip_readme() {
        let b = rest_bones_mm();
        // README table, metres: chest 0.2362, shoulder 0.3056, heel 0.0663, toe 0.1426
        assert!((b[j::CHEST] - 236.2).abs() < 0.05);
        assert!((b[j::R_SHOULDER] - 305.6).abs() < 0.3, "{}", b[j::R_SHOULDER]);
        assert!((b[j::R_HEEL] - 66.3).abs() < 0.1, "{}", b[j::R_HEEL]);
        assert!((b[j::L_TOE] - 142.6).abs() < 0.1, "{}", b[j::L_TOE]);
        for i in 1..N_JOINTS {
            assert!(PARENTS[i] >= 0 && (PARENTS[i] as usize) < i);
        }
    }

    #[test]
    fn mirroring_twice_is_identity_and_keeps_heading_sign_flipped() {
        let mut joints = [Vec3::ZERO; N_JOINTS];
        for (i, p) in joints.iter_mut().enumerate() {
            *p = Vec3::new(i as f32, (i * i) as f32 * 0.1, (i as f32 - 10.0) * 3.0);
        }
        joints[j::R_HIP] = Vec3::new(0.0, 900.0, 85.0);
        joints[j::L_HIP] = Vec3::new(0.0, 900.0, -85.0);
        let pose = BodyPose { joints, head: Quat::from_rotation_y(0.7) };
        let m = pose.mirrored();
        assert!((heading(&pose)).abs() < 1e-6);
        // still facing +x after mirroring: right hip is again at +z
        assert!(m.joints[j::R_HIP].z > 0.0);
        let mm = m.mirrored();
        for i in 0..N_JOINTS {
            assert!((mm.joints[i] - pose.joints[i]).length() < 1e-6);
        }
        // a head turned left (+y rotation) is turned right in the mirror image
        let fwd = m.head * Vec3::X;
        let fwd0 = pose.head * Vec3::X;
        assert!((fwd.z + fwd0.z).abs() < 1e-6 && (fwd.x - fwd0.x).abs() < 1e-6);
    }

    #[test]
    fn heading_follows_a_turn() {
        let mut joints = [Vec3::ZERO; N_JOINTS];
        joints[j::R_HIP] = Vec3::new(0.0, 0.0, 85.0);
        joints[j::L_HIP] = Vec3::new(0.0, 0.0, -85.0);
        let pose = BodyPose { joints, head: Quat::IDENTITY };
        let turned = pose.transformed(Quat::from_rotation_y(1.1), Vec3::ZERO);
        assert!((heading(&turned) - 1.1).abs() < 1e-5);
    }
}
