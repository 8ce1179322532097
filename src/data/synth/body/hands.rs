//! Hands: 21 OpenPose hand keypoints per hand (0 wrist, thumb 1-4, index 5-8, middle 9-12,
//! ring 13-16, pinky 17-20) built from the wrist and forearm of the body and a few smoothly
//! varying articulation angles (finger curl and spread, forearm roll, wrist flexion).
//!
//! # Hand frame
//! `a` points along the hand (the forearm direction, then bent by the wrist), `n` is the palm
//! normal (out of the palm), `b = side * (a x n)` points to the thumb. With the arm hanging and the
//! elbow's hinge `h = upper arm x forearm` pointing to the subject's right, the neutral palm faces
//! the body's midline, `n = -side * h`, and the thumb points forward.

use glam::Vec3;
use rand::Rng;

use crate::data::synth::smooth::SmoothSignal;

/// Number of keypoints in one hand.
pub const N_HAND: usize = 21;

/// Base of each finger (index, middle, ring, pinky) in the hand frame, mm, scale 1: (along, to
/// the thumb); the fanning angle of the finger, degrees; phalanx lengths, mm.
const FINGERS: [(f32, f32, f32, [f32; 3]); 4] = [
    (88.0, 24.0, 7.0, [40.0, 24.0, 20.0]),
    (92.0, 4.0, 0.0, [45.0, 28.0, 22.0]),
    (86.0, -14.0, -7.0, [42.0, 26.0, 21.0]),
    (78.0, -30.0, -14.0, [33.0, 20.0, 18.0]),
];
/// Thumb base (CMC) in the hand frame (along, to thumb, palm normal), mm; bone lengths, mm.
const THUMB_BASE: [f32; 3] = [20.0, 22.0, 8.0];
const THUMB_BONES: [f32; 3] = [42.0, 32.0, 26.0];

/// Articulation of one hand at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandState {
    /// Curl per digit (thumb, index, middle, ring, pinky): 0 = straight, 1 = fist; a little
    /// below 0 is slight hyperextension.
    pub curl: [f32; 5],
    /// Multiplier of the fingers' fanning angles.
    pub spread: f32,
    /// Forearm roll about the forearm axis, radians, positive = pronation (palm turning back).
    pub pronation: f32,
    /// Wrist flexion (towards the palm, +) and radial deviation (towards the thumb, +), radians.
    pub wrist_flex: f32,
    pub wrist_dev: f32,
}

impl Default for HandState {
    fn default() -> Self {
        HandState { curl: [0.2; 5], spread: 1.0, pronation: 0.0, wrist_flex: 0.0, wrist_dev: 0.0 }
    }
}

/// Smooth random hand articulation over time for one hand.
pub struct HandMotion {
    grip: SmoothSignal,
    digits: Vec<SmoothSignal>,
    spread: SmoothSignal,
    pronation: SmoothSignal,
    flex: SmoothSignal,
    dev: SmoothSignal,
    /// How much the hand moves at all (some people keep their hands relaxed).
    activity: f32,
}

impl HandMotion {
    pub fn new(rng: &mut impl Rng) -> HandMotion {
        HandMotion {
            grip: SmoothSignal::new(rng, 3, 0.05, 0.5),
            digits: (0..5).map(|_| SmoothSignal::new(rng, 2, 0.1, 0.8)).collect(),
            spread: SmoothSignal::new(rng, 2, 0.05, 0.4),
            pronation: SmoothSignal::new(rng, 3, 0.05, 0.5),
            flex: SmoothSignal::new(rng, 2, 0.1, 0.6),
            dev: SmoothSignal::new(rng, 2, 0.1, 0.6),
            activity: rng.gen_range(0.4f32..1.0),
        }
    }

    pub fn state(&self, t: f32) -> HandState {
        let g = self.activity * self.grip.eval01(t);
        let mut curl = [0.0; 5];
        for (k, c) in curl.iter_mut().enumerate() {
            *c = (0.15 + 0.85 * g + 0.25 * self.digits[k].eval(t)).clamp(-0.1, 1.0);
        }
        HandState {
            curl,
            spread: 1.0 + 0.5 * self.spread.eval(t),
            pronation: (70.0f32).to_radians() * self.activity * self.pronation.eval(t),
            wrist_flex: (35.0f32).to_radians() * self.activity * self.flex.eval(t),
            wrist_dev: (15.0f32).to_radians() * self.dev.eval(t),
        }
    }
}

/// Rotates `v` about the unit `axis` by `angle` (Rodrigues).
fn rotate(v: Vec3, axis: Vec3, angle: f32) -> Vec3 {
    let (s, c) = angle.sin_cos();
    v * c + axis.cross(v) * s + axis * axis.dot(v) * (1.0 - c)
}

/// The 21 keypoints of one hand, mm, in the frame of `shoulder`, `elbow`, `wrist` (any frame).
///
/// `side` is +1 for the right hand and -1 for the left; `body_right` is the subject's right
/// direction (used only when the elbow is nearly straight and the arm gives no hinge axis);
/// `scale` is the hand size against the 185 mm model hand.
///
/// # Shapes
/// - returns (21,) points
pub fn hand_keypoints(
    shoulder: Vec3,
    elbow: Vec3,
    wrist: Vec3,
    body_right: Vec3,
    side: f32,
    scale: f32,
    st: &HandState,
) -> [Vec3; N_HAND] {
    let upper = elbow - shoulder;
    let fore = wrist - elbow;
    let d = fore.normalize_or(Vec3::NEG_Y);
    // hinge of the elbow; a straight arm has none, so lean on the body's right axis
    let denom = (upper.length() * fore.length()).max(1e-6);
    let mut h = upper.cross(fore) / denom + body_right.normalize_or(Vec3::Z) * 0.15;
    h -= d * d.dot(h);
    let h = h.normalize_or(d.any_orthonormal_vector());
    let n0 = rotate(-side * h, d, side * st.pronation);
    // wrist flexion turns `a` towards the palm: about `a x n = side * b` by +flex; deviation
    // turns `a` towards the thumb: about `a x b = -side * n` by +dev
    let b0 = side * d.cross(n0);
    let a1 = rotate(d, b0, side * st.wrist_flex);
    let n1 = rotate(n0, b0, side * st.wrist_flex);
    let a = rotate(a1, n1, -side * st.wrist_dev);
    let n = n1;
    let b = side * a.cross(n);

    let mut out = [Vec3::ZERO; N_HAND];
    out[0] = wrist;
    let at =
        |along: f32, thumb: f32, normal: f32| wrist + (a * along + b * thumb + n * normal) * scale;
    // thumb: CMC, then MCP, IP and tip along a direction that curls across the palm
    let base = at(THUMB_BASE[0], THUMB_BASE[1], THUMB_BASE[2]);
    out[1] = base;
    let d0 = (a * 0.55 + b * 0.75 + n * 0.25).normalize();
    let towards = (n - b * 0.5).normalize();
    let mut p = base;
    let mut theta = 0.0f32;
    let thumb_flex = [0.35, 0.7, 1.0];
    for k in 0..3 {
        theta += st.curl[0] * thumb_flex[k];
        let dir = (d0 * theta.cos() + towards * theta.sin()).normalize();
        p += dir * THUMB_BONES[k] * scale;
        out[2 + k] = p;
    }
    // fingers: MCP, PIP, DIP, tip; flexion folds towards the palm normal
    let flex_max = [80.0f32.to_radians(), 100.0f32.to_radians(), 65.0f32.to_radians()];
    for (f, &(along, thumb, fan, bones)) in FINGERS.iter().enumerate() {
        let mcp = at(along, thumb, 0.0);
        let k0 = 5 + 4 * f;
        out[k0] = mcp;
        let d0 = rotate(a, n, -side * (fan * st.spread).to_radians()) * 1.0;
        let d0 = (d0 - n * n.dot(d0)).normalize();
        let mut p = mcp;
        let mut theta = 0.0f32;
        for k in 0..3 {
            theta += st.curl[1 + f] * flex_max[k];
            let dir = d0 * theta.cos() + n * theta.sin();
            p += dir * bones[k] * scale;
            out[k0 + 1 + k] = p;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arm() -> (Vec3, Vec3, Vec3) {
        // right arm hanging, elbow bent 90 degrees forward (+x), body right = +z, Y up
        (
            Vec3::new(0.0, 1400.0, 180.0),
            Vec3::new(0.0, 1125.0, 180.0),
            Vec3::new(260.0, 1125.0, 180.0),
        )
    }

    #[test]
    fn neutral_right_hand_points_forward_with_thumb_up_and_palm_inwards() {
        let (s, e, w) = arm();
        let st = HandState { curl: [0.0; 5], ..HandState::default() };
        let k = hand_keypoints(s, e, w, Vec3::Z, 1.0, 1.0, &st);
        // middle finger tip straight ahead of the wrist, ~ 92 + 95 mm
        let tip = k[12] - w;
        assert!(tip.x > 170.0 && tip.y.abs() < 10.0 && tip.z.abs() < 15.0, "{tip:?}");
        // thumb tip above the index base (forearm horizontal, palm facing the midline -z)
        assert!(k[4].y > k[5].y + 20.0, "thumb {:?} index {:?}", k[4], k[5]);
        // a fist brings the finger tips back towards the palm
        let fist = HandState { curl: [1.0; 5], ..HandState::default() };
        let kf = hand_keypoints(s, e, w, Vec3::Z, 1.0, 1.0, &fist);
        assert!((kf[12] - w).length() < 0.6 * (k[12] - w).length());
        // and curls towards the palm side (-z for this hand)
        assert!(kf[12].z < w.z - 20.0, "fist tip {:?}", kf[12]);
    }

    #[test]
    fn left_hand_is_the_mirror_image_of_the_right() {
        let (s, e, w) = arm();
        let m = |p: Vec3| Vec3::new(p.x, p.y, -p.z);
        let st = HandState {
            curl: [0.4, 0.3, 0.5, 0.6, 0.2],
            pronation: 0.4,
            wrist_flex: 0.2,
            wrist_dev: 0.1,
            spread: 1.2,
        };
        let r = hand_keypoints(s, e, w, Vec3::Z, 1.0, 1.0, &st);
        let l = hand_keypoints(m(s), m(e), m(w), Vec3::Z, -1.0, 1.0, &st);
        for k in 0..N_HAND {
            assert!((m(r[k]) - l[k]).length() < 1e-3, "keypoint {k}: {:?} vs {:?}", m(r[k]), l[k]);
        }
    }

    #[test]
    fn straight_arm_still_gives_a_finite_hand() {
        let k = hand_keypoints(
            Vec3::new(0.0, 1400.0, 0.0),
            Vec3::new(0.0, 1125.0, 0.0),
            Vec3::new(0.0, 866.0, 0.0),
            Vec3::Z,
            1.0,
            0.9,
            &HandState::default(),
        );
        assert!(k.iter().all(|p| p.is_finite()));
        assert!(k[12].y < 866.0 - 100.0);
    }
}
