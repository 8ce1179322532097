//! Depth-ordered occlusion: each person is a set of capsules (a segment with a radius: trunk,
//! head, limb segments, hands, feet), and a keypoint is hidden from a camera when the line of
//! sight to the front of the keypoint passes through a capsule that it does not belong to.

use glam::Vec3;

use crate::data::synth::keypoints::{c19, Keypoints};

/// A segment `a`-`b` thickened by `radius`, mm, world frame. `owners` are the coco19 joints the
/// capsule is built on (a joint is never hidden by its own limb).
#[derive(Debug, Clone, Copy)]
pub struct Capsule {
    pub a: Vec3,
    pub b: Vec3,
    pub radius: f32,
    owners: [usize; 2],
    /// Which person (0 = subject, 1 = bystander) the capsule belongs to.
    pub person: u8,
}

const NONE: usize = usize::MAX;

/// Capsules of one person. Radii scale with `scale` (the subject's overall size).
pub fn capsules(k: &Keypoints, scale: f32, person: u8) -> Vec<Capsule> {
    let b = &k.body;
    let cap = |a: Vec3, bb: Vec3, r: f32, o0: usize, o1: usize| Capsule {
        a,
        b: bb,
        radius: r * scale,
        owners: [o0, o1],
        person,
    };
    use c19::*;
    let mut out = vec![
        // trunk: left and right halves from shoulder to hip, and the spine core
        cap(b[L_SHOULDER], b[L_HIP], 85.0, L_SHOULDER, L_HIP),
        cap(b[R_SHOULDER], b[R_HIP], 85.0, R_SHOULDER, R_HIP),
        cap(b[NECK], b[BODY_CENTER], 95.0, NECK, BODY_CENTER),
        // head sphere from the head centre to the crown
        // (owned by nothing: from behind, the head hides the face)
        cap(k.extra[0], k.extra[1], 95.0, NONE, NONE),
        cap(b[L_SHOULDER], b[L_ELBOW], 50.0, L_SHOULDER, L_ELBOW),
        cap(b[L_ELBOW], b[L_WRIST], 40.0, L_ELBOW, L_WRIST),
        cap(b[R_SHOULDER], b[R_ELBOW], 50.0, R_SHOULDER, R_ELBOW),
        cap(b[R_ELBOW], b[R_WRIST], 40.0, R_ELBOW, R_WRIST),
        cap(b[L_HIP], b[L_KNEE], 70.0, L_HIP, L_KNEE),
        cap(b[L_KNEE], b[L_ANKLE], 50.0, L_KNEE, L_ANKLE),
        cap(b[R_HIP], b[R_KNEE], 70.0, R_HIP, R_KNEE),
        cap(b[R_KNEE], b[R_ANKLE], 50.0, R_KNEE, R_ANKLE),
        cap(b[L_ANKLE], k.extra[2], 40.0, L_ANKLE, NONE),
        cap(b[R_ANKLE], k.extra[3], 40.0, R_ANKLE, NONE),
        // palms: wrist to the middle finger's base
        cap(k.hands[0][0], k.hands[0][9], 35.0, L_WRIST, NONE),
        cap(k.hands[1][0], k.hands[1][9], 35.0, R_WRIST, NONE),
    ];
    out.shrink_to_fit();
    out
}

/// Radius of the limb around each coco19 joint, mm at scale 1: the keypoint's visible surface is
/// this much closer to the camera than the joint centre.
pub const JOINT_RADIUS: [f32; 19] = [
    60.0, 20.0, 80.0, 50.0, 40.0, 30.0, 60.0, 50.0, 40.0, 50.0, 40.0, 30.0, 60.0, 50.0, 40.0, 15.0,
    20.0, 15.0, 20.0,
];

/// Closest distance between segments `p0`-`p1` and `q0`-`q1`.
pub fn segment_distance(p0: Vec3, p1: Vec3, q0: Vec3, q1: Vec3) -> f32 {
    let d1 = p1 - p0;
    let d2 = q1 - q0;
    let r = p0 - q0;
    let a = d1.dot(d1);
    let e = d2.dot(d2);
    let f = d2.dot(r);
    let (s, t);
    if a <= 1e-9 && e <= 1e-9 {
        return r.length();
    }
    if a <= 1e-9 {
        s = 0.0;
        t = (f / e).clamp(0.0, 1.0);
    } else {
        let c = d1.dot(r);
        if e <= 1e-9 {
            t = 0.0;
            s = (-c / a).clamp(0.0, 1.0);
        } else {
            let b = d1.dot(d2);
            let denom = a * e - b * b;
            let mut s0 = if denom > 1e-9 { ((b * f - c * e) / denom).clamp(0.0, 1.0) } else { 0.0 };
            let mut t0 = (b * s0 + f) / e;
            if t0 < 0.0 {
                t0 = 0.0;
                s0 = (-c / a).clamp(0.0, 1.0);
            } else if t0 > 1.0 {
                t0 = 1.0;
                s0 = ((b - c) / a).clamp(0.0, 1.0);
            }
            s = s0;
            t = t0;
        }
    }
    ((p0 + d1 * s) - (q0 + d2 * t)).length()
}

/// True when `point` (owned by coco19 joint `owner`, or `usize::MAX` for none) of `person`,
/// whose front surface lies `surface` mm towards the camera, is hidden from `eye` by one of
/// `caps`. A capsule hides the point when the sight line passes within 80 % of its radius
/// (edges of limbs are thin, and detectors see round them).
pub fn occluded(
    eye: Vec3,
    point: Vec3,
    owner: usize,
    person: u8,
    surface: f32,
    caps: &[Capsule],
) -> bool {
    first_occluder(eye, point, owner, person, surface, caps).is_some()
}

/// The capsule hiding `point` (as [`occluded`]), the first in `caps` order; `None` when visible.
pub fn first_occluder(
    eye: Vec3,
    point: Vec3,
    owner: usize,
    person: u8,
    surface: f32,
    caps: &[Capsule],
) -> Option<&Capsule> {
    let to = point - eye;
    let dist = to.length();
    if dist <= surface + 1.0 {
        return None;
    }
    let front = eye + to * ((dist - surface) / dist);
    caps.iter().find(|c| {
        if c.person == person && (c.owners[0] == owner || c.owners[1] == owner) {
            return false;
        }
        segment_distance(eye, front, c.a, c.b) < 0.8 * c.radius
    })
}

/// Whether `point` of `person` (as [`occluded`]) is hidden by *another* person, and by whom.
pub fn hidden_by_other(
    eye: Vec3,
    point: Vec3,
    owner: usize,
    person: u8,
    surface: f32,
    caps: &[Capsule],
) -> Option<u8> {
    let others: Vec<Capsule> = caps.iter().filter(|c| c.person != person).copied().collect();
    first_occluder(eye, point, owner, person, surface, &others).map(|c| c.person)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segment_distance_cases() {
        let d = segment_distance(
            Vec3::ZERO,
            Vec3::X,
            Vec3::new(0.5, 1.0, -1.0),
            Vec3::new(0.5, 1.0, 1.0),
        );
        assert!((d - 1.0).abs() < 1e-6);
        let d = segment_distance(
            Vec3::ZERO,
            Vec3::X,
            Vec3::new(2.0, 0.0, 0.0),
            Vec3::new(3.0, 0.0, 0.0),
        );
        assert!((d - 1.0).abs() < 1e-6);
        let d = segment_distance(
            Vec3::ZERO,
            Vec3::X,
            Vec3::new(0.0, 2.0, 0.0),
            Vec3::new(1.0, 2.0, 0.0),
        );
        assert!((d - 2.0).abs() < 1e-6);
    }

    #[test]
    fn a_pillar_hides_what_is_behind_it_only() {
        let caps = [Capsule {
            a: Vec3::new(0.0, -1000.0, 0.0),
            b: Vec3::new(0.0, 1000.0, 0.0),
            radius: 100.0,
            owners: [NONE, NONE],
            person: 0,
        }];
        let eye = Vec3::new(-3000.0, 0.0, 0.0);
        assert!(occluded(eye, Vec3::new(500.0, 0.0, 0.0), 3, 0, 40.0, &caps));
        assert!(!occluded(eye, Vec3::new(-500.0, 0.0, 0.0), 3, 0, 40.0, &caps));
        assert!(!occluded(eye, Vec3::new(500.0, 0.0, 400.0), 3, 0, 40.0, &caps));
    }
}
