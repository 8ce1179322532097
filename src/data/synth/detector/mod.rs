//! The 2D detector model: what an OpenPose-like detector reports for one person in one view.
//!
//! 0. **definition**: the detector aims at each joint moved by a fixed offset in the body's frame
//!    ([`definition_bias`]; a detector's "hip" is not a skeleton's hip centre), the same in every
//!    view, so triangulated detections differ from the truth as OpenPose's do from Panoptic's;
//! 1. **visibility**: a keypoint behind the camera, beyond the lens's one-to-one range or outside
//!    the image is missing; one hidden behind a body part (depth-ordered capsules,
//!    [`occlusion`]) is missing with probability `occluded_missing`, else reported with
//!    `occluded_noise` times the error and about half the confidence; any keypoint is dropped
//!    with probability `drop_rate` (`hand_drop_rate` for hands; a whole hand with
//!    `hand_miss_rate`, and always when its wrist is missing);
//! 2. **error**: `e = sigma_j * g * s * n`, `n ~ N(0, I_2)`, `s = exp(tail * N(0, 1))` (a
//!    log-normal scale, for heavy tails), `sigma_j = median_j / 1.119` (1.119 is the median of
//!    `|n| s` at `tail = 0.6`, so `median_j` is the median of this clean error in px), and
//!    `g = 0.5 + 0.5 (f/z) / (f/z)_ref` grows with the person's size in the image (`(f/z)_ref` =
//!    1525 px / 3.2 m, the dome's mean: detectors have a floor from their heatmap resolution, so
//!    error is only half proportional to size);
//! 3. **gross errors**: with probability `gross_rate` a keypoint jumps to another body part's
//!    position or by 25 to 120 px (times `g`) in a random direction; with probability
//!    `swap_rate` per view (three times that when the person faces away from the camera) left and
//!    right are swapped for one limb, both arms, both legs or the whole body;
//! 4. **confidence**: `c = sigmoid(c0_j - 0.55 |e| / sigma_j + confidence_noise * N(0, 1))`, so
//!    it falls with the error; clamped to [0.02, 0.98]. Gross errors get 0.05 to 0.55, except a
//!    fraction `confident_gross` that gets 0.5 to 0.75 (a detector is sometimes confidently wrong);
//! 5. **edge clamping**: with probability `edge_clamp_rate` a reported keypoint has one
//!    coordinate set to exactly 0 (OpenPose clamps to the image edge), the other kept, and a
//!    confidence of 0.6 to 0.7. The loader treats such keypoints as missing.
//!
//! A keypoint that ends up outside the image is missing; a missing keypoint is written `0, 0, 0`.
//! Occlusion, gross errors and swaps add to the clean error, so the `median_j` table is tuned for
//! the *reported* medians to match a real detectors (docs/synthetic.md has the measured figures).

use glam::{DVec2, Vec3};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

pub mod family;
pub mod frame;
pub mod noise;
pub mod occlusion;
mod person;
pub mod stats;

use crate::data::synth::body::hands::N_HAND;
use crate::data::synth::keypoints::{c19, Keypoints};
use crate::data::synth::rig::camera::RigCamera;
use crate::skeleton::{coco19_to_coco18, BODY_JOINTS};
use occlusion::{hidden_by_other, occluded, Capsule, JOINT_RADIUS};
use person::detect_person;

pub use family::{Family, FAMILIES};
pub use noise::NoiseConfig;
pub use stats::DetectorStats;

/// Median of `|n| exp(0.6 z)` for `n ~ N(0, I_2)`, `z ~ N(0, 1)` (by simulation, 4e5 draws).
const MEDIAN_OF_UNIT_ERROR: f32 = 1.119;
/// Reference image scale of the error table: the dome's mean focal length over its radius.
pub const REF_PX_PER_MM: f64 = 1525.0 / 3200.0;

/// One detected person: `(x, y, confidence)` per keypoint, distorted px; `(0, 0, 0)` = missing.
///
/// # Shapes
/// - `body`:  (BODY_JOINTS = 18, 3) COCO-18 order
/// - `hands`: (2, 21, 3) left, right
#[derive(Debug, Clone, PartialEq)]
pub struct RawDetection {
    pub body: [[f32; 3]; BODY_JOINTS],
    pub hands: [[[f32; 3]; N_HAND]; 2],
}

impl RawDetection {
    pub(super) fn empty() -> RawDetection {
        RawDetection { body: [[0.0; 3]; BODY_JOINTS], hands: [[[0.0; 3]; N_HAND]; 2] }
    }

    pub fn body_count(&self) -> usize {
        self.body.iter().filter(|k| k[2] > 0.0).count()
    }
}

/// A person in the scene as the detector sees it: keypoints, capsules and size.
pub struct Person<'a> {
    pub kp: &'a Keypoints,
    pub scale: f32,
    /// 0 = the subject (counted in the statistics), 1 = a bystander.
    pub id: u8,
    /// The detector's offset of each coco19 joint in the body's frame (forward, up, right), mm.
    pub bias: [Vec3; 19],
}

/// The detector's definition offsets for person `person` of a dataset seeded `seed` (see
/// `NoiseConfig::definition_bias_mm`): a per-joint part shared by everybody (mirrored between
/// left and right: a detector has no side preference) plus a per-person part of half the size.
/// Hips are the least well defined joints (x 1.5), the face points the best (x 0.5).
///
/// # Shapes
/// - returns (19,) offsets (forward, up, right), mm
pub fn definition_bias(seed: u64, person: u64, sd_mm: f32) -> [Vec3; 19] {
    use rand::SeedableRng;
    let mut shared =
        rand::rngs::StdRng::seed_from_u64(crate::data::synth::smooth::mix_seed(&[seed, 0xB1A5]));
    let mut own = rand::rngs::StdRng::seed_from_u64(crate::data::synth::smooth::mix_seed(&[
        seed, 0xB1A5, person,
    ]));
    let draw = |rng: &mut rand::rngs::StdRng, sd: f32| {
        Vec3::new(normal(rng) as f32, normal(rng) as f32, normal(rng) as f32) * sd
    };
    // (left, right) pairs of coco19 share their offset with the lateral part mirrored
    let pairs = [
        (c19::L_SHOULDER, c19::R_SHOULDER),
        (c19::L_ELBOW, c19::R_ELBOW),
        (c19::L_WRIST, c19::R_WRIST),
        (c19::L_HIP, c19::R_HIP),
        (c19::L_KNEE, c19::R_KNEE),
        (c19::L_ANKLE, c19::R_ANKLE),
        (c19::L_EYE, c19::R_EYE),
        (c19::L_EAR, c19::R_EAR),
    ];
    let weight = |c: usize| match c {
        c19::L_HIP | c19::R_HIP | c19::BODY_CENTER => 1.5,
        c19::NOSE | c19::L_EYE | c19::R_EYE | c19::L_EAR | c19::R_EAR => 0.5,
        _ => 1.0,
    };
    let mut out = [Vec3::ZERO; 19];
    for c in [c19::NECK, c19::NOSE, c19::BODY_CENTER] {
        out[c] = draw(&mut shared, sd_mm * weight(c));
    }
    for (l, r) in pairs {
        let o = draw(&mut shared, sd_mm * weight(l));
        out[r] = o;
        out[l] = Vec3::new(o.x, o.y, -o.z);
    }
    for (c, o) in out.iter_mut().enumerate() {
        *o += draw(&mut own, 0.5 * sd_mm * weight(c));
    }
    out
}

fn normal(rng: &mut impl Rng) -> f64 {
    StandardNormal.sample(rng)
}

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

/// Left/right pairs in COCO-18 (right, left): shoulders, elbows, wrists, hips, knees, ankles,
/// eyes, ears.
pub(super) const LR_PAIRS: [(usize, usize); 8] =
    [(2, 5), (3, 6), (4, 7), (8, 11), (9, 12), (10, 13), (14, 15), (16, 17)];

/// What one camera films of one frame: everyone in it, the capsules that hide them, the
/// detector's settings.
pub struct View<'a> {
    pub cam: &'a RigCamera,
    pub people: &'a [Person<'a>],
    pub caps: &'a [Capsule],
    pub noise: &'a NoiseConfig,
    /// Probability that a keypoint hidden behind another of `people` is reported where that
    /// person's same keypoint is ([`super::motion::crowd`]; 0 draws nothing, so
    /// scenes without it keep their bytes).
    pub others_taken: f32,
}

/// Detections of every person in one view (the subject first; the caller shuffles), updating
/// `stats` for the subject. Each comes with the id of the person it is of.
pub fn detect_view(
    view: &View,
    rng: &mut impl Rng,
    stats: &mut DetectorStats,
) -> Vec<(RawDetection, u8)> {
    let mut out = Vec::new();
    for person in view.people {
        out.extend(detect_one(view, person, rng, stats).into_iter().map(|d| (d, person.id)));
    }
    out
}

/// What the detector reports of `person` (one of `view.people`) in one view: nothing, the
/// detection, or (the subject only, `split_rate`) two fragments of it.
pub fn detect_one(
    view: &View,
    person: &Person,
    rng: &mut impl Rng,
    stats: &mut DetectorStats,
) -> Vec<RawDetection> {
    let eye = view.cam.centre().as_vec3();
    let Some(det) = detect_person(
        view,
        eye,
        person,
        rng,
        if person.id == 0 { Some(&mut *stats) } else { None },
    ) else {
        return Vec::new();
    };
    if person.id == 0 {
        stats.views += 1;
    } else {
        stats.bystander_views += 1;
    }
    if person.id == 0 && rng.gen::<f32>() < view.noise.split_rate {
        stats.splits += 1;
        split(&det)
    } else {
        vec![det]
    }
}

/// Splits a detection into an upper-body part (face, neck, arms, hands) and a legs part.
fn split(det: &RawDetection) -> Vec<RawDetection> {
    let mut upper = det.clone();
    let mut lower = RawDetection::empty();
    for k in [8, 9, 10, 11, 12, 13] {
        lower.body[k] = det.body[k];
        upper.body[k] = [0.0; 3];
    }
    [upper, lower].into_iter().filter(|d| d.body_count() > 0).collect()
}

fn c19_wrist(hand: usize) -> usize {
    if hand == 0 {
        c19::L_WRIST
    } else {
        c19::R_WRIST
    }
}

fn count_hand_in_image(cam: &RigCamera, hand: &[Vec3; N_HAND], s: &mut DetectorStats) {
    for (k, p) in hand.iter().enumerate() {
        if cam.project(p.as_dvec3()).is_some_and(|(u, _)| cam.in_image(u)) {
            let fam = if k == 0 { Family::HandWrist } else { Family::Fingers };
            s.in_image[fam.index()] += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::COCO18_NAMES;

    #[test]
    fn pairs_follow_the_coco18_names() {
        for (r, l) in LR_PAIRS {
            assert_eq!(COCO18_NAMES[r].strip_prefix('R'), COCO18_NAMES[l].strip_prefix('L'));
        }
    }

    #[test]
    fn definition_offsets_are_shared_mirrored_and_personal() {
        let a = definition_bias(1, 0, 10.0);
        let b = definition_bias(1, 1, 10.0);
        let z = definition_bias(1, 0, 0.0);
        assert!(z.iter().all(|v| *v == Vec3::ZERO));
        // the shared part dominates: two people's offsets agree far better than chance
        let mut same = 0.0;
        let mut size = 0.0;
        for c in 0..19 {
            same += (a[c] - b[c]).length();
            size += a[c].length();
        }
        assert!(same < size, "offsets of two people differ by {same} against a size of {size}");
        // averaged over many people (the personal parts cancel) left and right mirror each other:
        // same forward and up offsets, opposite lateral ones
        let n = 400;
        let mean =
            |c: usize| (0..n).map(|p| definition_bias(1, p, 10.0)[c]).sum::<Vec3>() / n as f32;
        for (l, r) in [
            (c19::L_HIP, c19::R_HIP),
            (c19::L_SHOULDER, c19::R_SHOULDER),
            (c19::L_ANKLE, c19::R_ANKLE),
        ] {
            let (ml, mr) = (mean(l), mean(r));
            // personal sd 5 mm (x 1.5 for hips) over 400 people: the mean is good to ~0.4 mm
            assert!((ml - Vec3::new(mr.x, mr.y, -mr.z)).length() < 2.0, "{ml} vs {mr}");
        }
        assert_eq!(definition_bias(1, 0, 10.0), a);
    }
}
