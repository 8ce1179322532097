//! Scenes of several people (`SynthConfig::people` = 2 to 4), so that association across views
//! and tracking over frames are tested where the truth is known.
//!
//! - **Motion.** Each person has a body of their own and moves as a lone subject does (shots of
//!   clips and procedural programs, [`super::sequence::shots`]) within `local_mm` of an anchor,
//!   except that one shot flows into the next over half a second ([`blend_cuts`]) instead of
//!   jumping, as people do who are followed over frames;
//!   the anchors sit evenly on a circle of radius `ring_mm` that turns at `orbit_deg_s` (either
//!   way), so people walk around each other and, seen from the cameras, pass in front of each
//!   other. With the defaults, two pelvises stay at least ~0.5 m apart (4 people: anchors
//!   `sqrt(2) ring_mm` = 1.27 m apart, each at most ~0.44 m from its anchor).
//! - **Occlusion.** Everyone's capsules hide everyone ([`super::occlusion`]); a keypoint hidden
//!   behind *another* person is, with probability `taken`, reported where that person's same
//!   keypoint is (a detector attaches the limb in front to the person behind), and otherwise
//!   missing or noisy as for self-occlusion.
//! - **Spurious people.** A camera may see a *poster* (probability `poster` per camera and
//!   sequence): a still figure at a fixed place in that image, detected in every frame with a
//!   jitter of a pixel or two; and now and then (`reflection`, per camera and frame) a
//!   *reflection*: a real person's detection mirrored about a vertical line of the image, left and
//!   right exchanged. Neither is consistent with any other camera, so neither is a 3D person.
//! - **Order.** Each camera's detections are shuffled, as OpenPose lists people in no order.
//! - **Truth.** `body3DScene` holds one body per person, `id` = the person's index (0 = the
//!   subject), and so does `handRecon3D`.
//! - **Alone** (`alone = true`): each person of each scene is also written as a sequence of their
//!   own (`synth_s03_m0_p2`: person 2 of scene `synth_s03_m0`), the same motion filmed by the same
//!   cameras with nobody else there and nothing spurious: the control that crowding is measured
//!   against. Each person's detections draw from a random stream of their own per camera, so a
//!   person's noise alone and in the crowd is the same until crowding changes what is seen.

use glam::{DVec2, Vec3};
use rand::rngs::StdRng;
use rand::{seq::SliceRandom, Rng, SeedableRng};

use super::body::BodyPose;
use super::config::SynthConfig;
use super::detector::{definition_bias, detect_one, DetectorStats, Person, RawDetection, LR_PAIRS};
use super::keypoints::Keypoints;
use super::mocap::Clip;
use super::occlusion::capsules;
use super::rig::RigCamera;
use super::sequence::{animate, sequence_name, shots, SequenceTruth};
use super::smooth::mix_seed;
use super::subjects::Subject;
use crate::skeleton::{coco19_to_coco18, BODY_JOINTS};

/// Whom a detection is of.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Label {
    /// Person `k` of the scene (0 = the subject; a lone scene's bystander is 1).
    Person(u8),
    /// A poster or a reflection.
    Spurious,
}

/// The truth of scene `m` of subject `s` with `cfg.people` people: person 0 is the subject
/// (the same body as in a lone scene), the others in `crowd`.
pub fn build_crowd(cfg: &SynthConfig, clips: &[Clip], s: usize, m: usize) -> SequenceTruth {
    let c = &cfg.crowd;
    let local = SynthConfig { area_radius_mm: c.local_mm, ..cfg.clone() };
    let mut scene = StdRng::seed_from_u64(mix_seed(&[cfg.seed, 0xC20D, s as u64, m as u64]));
    let phase = scene.gen_range(0.0..std::f32::consts::TAU);
    let omega = c.orbit_deg_s.to_radians() * if scene.gen::<bool>() { 1.0 } else { -1.0 };
    let p = cfg.people;
    let anchor = move |k: usize, f: usize| {
        let a = phase + std::f32::consts::TAU * k as f32 / p as f32 + omega * f as f32 / cfg.fps;
        Vec3::new(c.ring_mm * a.cos(), 0.0, c.ring_mm * a.sin())
    };
    let mut people = Vec::with_capacity(p);
    for k in 0..p {
        let mut rng =
            StdRng::seed_from_u64(mix_seed(&[cfg.seed, 0xC20D, s as u64, m as u64, k as u64]));
        let body = if k == 0 {
            Subject::sample(cfg.seed, s)
        } else {
            Subject::sample(cfg.seed ^ 0xC20D, (s * 100 + m) * 10 + k)
        };
        let (mut poses, sources, starts) = shots(&local, clips, &body, &mut rng);
        blend_cuts(&mut poses, &starts, (BLEND_S * cfg.fps).round() as usize);
        let kp = animate(&poses, &body, cfg.fps, &mut rng, |f| anchor(k, f));
        people.push((body, poses, sources, kp));
    }
    let mut rest = people.into_iter();
    let (subject, poses, sources, subject_kp) = rest.next().expect("a scene has a person");
    SequenceTruth {
        name: sequence_name(s, m),
        subject,
        poses,
        sources,
        subject_kp,
        bystander: None,
        bystander_kp: Vec::new(),
        crowd: rest.map(|(b, _, _, kp)| (b, kp)).collect(),
    }
}

/// How long the move from one shot into the next takes, s.
const BLEND_S: f32 = 0.5;

/// Joins a person's shots without a jump: over the first `window` frames of every shot after the
/// first, the pose moves from where the last shot ended to the new shot's own (joints linearly,
/// the head's rotation by slerp, weight `(t + 1) / (window + 1)` for the new shot at frame `t`).
/// A lone subject may jump between shots (single frames are all a lifter sees); people who
/// are tracked over frames may not: a jump would end their track.
pub fn blend_cuts(poses: &mut [BodyPose], starts: &[usize], window: usize) {
    for &i in starts.iter().filter(|&&i| i > 0) {
        let from = poses[i - 1];
        let end = starts.iter().copied().find(|&j| j > i).unwrap_or(poses.len());
        let w = window.min(end - i);
        for t in 0..w {
            let a = (t + 1) as f32 / (w + 1) as f32;
            let to = &mut poses[i + t];
            for (p, q) in to.joints.iter_mut().zip(&from.joints) {
                *p = q.lerp(*p, a);
            }
            to.head = from.head.slerp(to.head, a);
        }
    }
}

/// Person `k`'s keypoints in frame `f`.
fn keypoints_of(truth: &SequenceTruth, k: usize, f: usize) -> (&Keypoints, f32) {
    if k == 0 {
        (&truth.subject_kp[f], truth.subject.scale)
    } else {
        let (b, kp) = &truth.crowd[k - 1];
        (&kp[f], b.scale)
    }
}

/// The detections of frame `f` of a crowd scene in every HD camera, labelled, shuffled per
/// camera; `present` are the people filmed (all of them, or one for [`super::config::CrowdConfig::alone`],
/// which also leaves the spurious people out).
///
/// # Shapes
/// - returns (cameras, detections)
#[allow(clippy::too_many_arguments)]
pub fn crowd_detections_of(
    cfg: &SynthConfig,
    hd: &[RigCamera],
    truth: &SequenceTruth,
    present: &[usize],
    s: usize,
    m: usize,
    f: usize,
    stats: &mut DetectorStats,
) -> Vec<Vec<(RawDetection, Label)>> {
    let sd = cfg.noise.definition_bias_mm;
    let people: Vec<Person> = present
        .iter()
        .map(|&k| {
            let (kp, scale) = keypoints_of(truth, k, f);
            let bias = if k == 0 {
                definition_bias(cfg.seed, s as u64, sd)
            } else {
                definition_bias(cfg.seed, 2_000_000 + ((s * 100 + m) * 10 + k) as u64, sd)
            };
            Person { kp, scale, id: k as u8, bias }
        })
        .collect();
    let caps: Vec<_> = people.iter().flat_map(|p| capsules(p.kp, p.scale, p.id)).collect();
    let spurious = present.len() == cfg.people;
    hd.iter()
        .enumerate()
        .map(|(ci, cam)| {
            let mut dets = Vec::new();
            for person in &people {
                let mut rng = StdRng::seed_from_u64(mix_seed(&[
                    cfg.seed,
                    0xC0DE7,
                    s as u64,
                    m as u64,
                    f as u64,
                    person.id as u64,
                    ci as u64,
                ]));
                let found = detect_one(
                    cam,
                    person,
                    &people,
                    &caps,
                    &cfg.noise,
                    cfg.crowd.taken,
                    &mut rng,
                    stats,
                );
                dets.extend(found.into_iter().map(|d| (d, Label::Person(person.id))));
            }
            let mut rng = StdRng::seed_from_u64(mix_seed(&[
                cfg.seed, 0x5B0, s as u64, m as u64, f as u64, ci as u64,
            ]));
            if spurious {
                if let Some(p) = poster(cfg, cam, truth, s, m, ci, &mut rng) {
                    dets.push((p, Label::Spurious));
                }
                if !dets.is_empty() && rng.gen::<f32>() < cfg.crowd.reflection {
                    let of = rng.gen_range(0..dets.len());
                    let r = reflection(&dets[of].0, cam, &mut rng);
                    if r.body_count() >= 2 {
                        dets.push((r, Label::Spurious));
                    }
                }
            }
            dets.shuffle(&mut rng);
            dets
        })
        .collect()
}

/// [`crowd_detections_of`] everyone.
pub fn crowd_detections(
    cfg: &SynthConfig,
    hd: &[RigCamera],
    truth: &SequenceTruth,
    s: usize,
    m: usize,
    f: usize,
    stats: &mut DetectorStats,
) -> Vec<Vec<(RawDetection, Label)>> {
    let everyone: Vec<usize> = (0..cfg.people).collect();
    crowd_detections_of(cfg, hd, truth, &everyone, s, m, f, stats)
}

/// Camera `ci`'s poster in this frame, if it has one: the subject's first pose as this camera
/// would see it, moved to another part of the image and shrunk, still, with fixed confidences,
/// jittered by ~1.5 px a frame.
fn poster(
    cfg: &SynthConfig,
    cam: &RigCamera,
    truth: &SequenceTruth,
    s: usize,
    m: usize,
    ci: usize,
    jitter: &mut StdRng,
) -> Option<RawDetection> {
    let mut rng =
        StdRng::seed_from_u64(mix_seed(&[cfg.seed, 0x9057, s as u64, m as u64, ci as u64]));
    if rng.gen::<f32>() >= cfg.crowd.poster {
        return None;
    }
    let size = DVec2::new(cam.width as f64, cam.height as f64);
    let at = DVec2::new(rng.gen_range(0.15..0.85), rng.gen_range(0.3..0.7)) * size;
    let scale = rng.gen_range(0.4..0.8);
    let kp = &truth.subject_kp[0];
    let px: Vec<Option<DVec2>> = coco19_to_coco18()
        .iter()
        .map(|&c| cam.project(kp.body[c].as_dvec3()).map(|(u, _)| u))
        .collect();
    let seen: Vec<DVec2> = px.iter().flatten().copied().collect();
    if seen.len() < 6 {
        return None;
    }
    let centre = seen.iter().copied().sum::<DVec2>() / seen.len() as f64;
    let mut det = RawDetection::empty();
    for (k, u) in px.iter().enumerate() {
        let Some(u) = u else { continue };
        let c = rng.gen_range(0.4f32..0.9);
        let p = at
            + (*u - centre) * scale
            + DVec2::new(jitter.gen_range(-1.5..1.5), jitter.gen_range(-1.5..1.5));
        if cam.in_image(p) {
            det.body[k] = [p.x as f32, p.y as f32, c];
        }
    }
    (det.body_count() >= 2).then_some(det)
}

/// `det` as a mirror beside it would show it: mirrored about a vertical line of the image, left
/// and right exchanged, a little less confident; joints leaving the image are dropped. The
/// hands are left out (a reflection's hands are too small to detect).
fn reflection(det: &RawDetection, cam: &RigCamera, rng: &mut StdRng) -> RawDetection {
    let x0 = rng.gen_range(0.25..0.75) * cam.width as f64;
    let mut out = RawDetection::empty();
    for k in 0..BODY_JOINTS {
        let [x, y, c] = det.body[k];
        if c <= 0.0 {
            continue;
        }
        let p = DVec2::new(2.0 * x0 - x as f64, y as f64);
        if cam.in_image(p) {
            out.body[k] = [p.x as f32, p.y as f32, 0.9 * c];
        }
    }
    for (r, l) in LR_PAIRS {
        out.body.swap(r, l);
    }
    out
}
