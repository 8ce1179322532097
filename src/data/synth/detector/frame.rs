//! Every HD camera's detections of one frame of a scene: the lone subject with their bystander,
//! or the people of a crowd ([`motion::crowd`](super::super::motion::crowd) describes the scene) with the
//! posters and reflections that are nobody. Each camera's detections are shuffled, as OpenPose
//! lists people in no order.

use glam::DVec2;
use rand::rngs::StdRng;
use rand::{seq::SliceRandom, Rng, SeedableRng};

use crate::data::synth::config::SynthConfig;
use crate::data::synth::detector::occlusion::capsules;
use crate::data::synth::detector::{
    definition_bias, detect_one, detect_view, DetectorStats, Person, RawDetection, View, LR_PAIRS,
};
use crate::data::synth::keypoints::Keypoints;
use crate::data::synth::motion::sequence::SequenceTruth;
use crate::data::synth::rig::camera::RigCamera;
use crate::data::synth::smooth::mix_seed;
use crate::skeleton::{coco19_to_coco18, BODY_JOINTS};

/// A scene being filmed: everything a frame's detections depend on besides the frame. The
/// scene's ids (`s`, `m`) seed its random streams.
#[derive(Clone, Copy)]
pub struct Filming<'a> {
    pub cfg: &'a SynthConfig,
    /// The HD cameras: the ones detections are made for.
    pub hd: &'a [RigCamera],
    pub truth: &'a SequenceTruth,
    /// The subject the scene is of.
    pub s: usize,
    /// Which of that subject's scenes it is.
    pub m: usize,
}

/// Whom a detection is of.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Label {
    /// Person `k` of the scene (0 = the subject; a lone scene's bystander is 1).
    Person(u8),
    /// A poster or a reflection.
    Spurious,
}

/// The detections of frame `f` of a scene in every HD camera (people in random order, as
/// OpenPose lists them), updating `stats` with the subject's errors.
///
/// # Shapes
/// - returns (cameras, people) detections
pub fn frame_detections(
    at: &Filming,
    f: usize,
    stats: &mut DetectorStats,
) -> Vec<Vec<RawDetection>> {
    unlabelled(frame_detections_labelled(at, f, stats))
}

/// Detections without their labels, as the files hold them.
pub fn unlabelled(views: Vec<Vec<(RawDetection, Label)>>) -> Vec<Vec<RawDetection>> {
    views.into_iter().map(|v| v.into_iter().map(|(d, _)| d).collect()).collect()
}

/// [`frame_detections`], each detection with whom it is of (what a test of the association
/// compares with; never written to the files).
pub fn frame_detections_labelled(
    at: &Filming,
    f: usize,
    stats: &mut DetectorStats,
) -> Vec<Vec<(RawDetection, Label)>> {
    let Filming { cfg, hd, truth, s, m } = *at;
    if cfg.people > 1 {
        return crowd_detections(at, f, stats);
    }
    let kp = &truth.subject_kp[f];
    let sd = cfg.noise.definition_bias_mm;
    let mut people = vec![Person {
        kp,
        scale: truth.subject.scale,
        id: 0,
        bias: definition_bias(cfg.seed, s as u64, sd),
    }];
    if let (Some(b), Some(bkp)) = (&truth.bystander, truth.bystander_kp.get(f)) {
        let bias = definition_bias(cfg.seed, 1_000_000 + (s * 100 + m) as u64, sd);
        people.push(Person { kp: bkp, scale: b.scale, id: 1, bias });
    }
    let caps: Vec<_> = people.iter().flat_map(|p| capsules(p.kp, p.scale, p.id)).collect();
    // one stream per frame: the same frame gets the same noise however the work is split
    let mut rng = StdRng::seed_from_u64(mix_seed(&[cfg.seed, 0xDE7, s as u64, m as u64, f as u64]));
    hd.iter()
        .map(|cam| {
            let view =
                View { cam, people: &people, caps: &caps, noise: &cfg.noise, others_taken: 0.0 };
            let mut dets: Vec<(RawDetection, Label)> = detect_view(&view, &mut rng, stats)
                .into_iter()
                .map(|(d, id)| (d, Label::Person(id)))
                .collect();
            dets.shuffle(&mut rng);
            dets
        })
        .collect()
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
/// camera; `present` are the people filmed (all of them, or one for
/// [`crate::data::synth::config::CrowdConfig::alone`], which also leaves the spurious people
/// out).
///
/// # Shapes
/// - returns (cameras, detections)
pub fn crowd_detections_of(
    at: &Filming,
    present: &[usize],
    f: usize,
    stats: &mut DetectorStats,
) -> Vec<Vec<(RawDetection, Label)>> {
    let Filming { cfg, hd, truth, s, m } = *at;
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
            let view = View {
                cam,
                people: &people,
                caps: &caps,
                noise: &cfg.noise,
                others_taken: cfg.crowd.taken,
            };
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
                let found = detect_one(&view, person, &mut rng, stats);
                dets.extend(found.into_iter().map(|d| (d, Label::Person(person.id))));
            }
            let mut rng = StdRng::seed_from_u64(mix_seed(&[
                cfg.seed, 0x5B0, s as u64, m as u64, f as u64, ci as u64,
            ]));
            if spurious {
                if let Some(p) = poster(at, cam, ci, &mut rng) {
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
    at: &Filming,
    f: usize,
    stats: &mut DetectorStats,
) -> Vec<Vec<(RawDetection, Label)>> {
    let everyone: Vec<usize> = (0..at.cfg.people).collect();
    crowd_detections_of(at, &everyone, f, stats)
}

/// Camera `ci`'s poster in this frame, if it has one: the subject's first pose as this camera
/// would see it, moved to another part of the image and shrunk, still, with fixed confidences,
/// jittered by ~1.5 px a frame.
fn poster(
    filming: &Filming,
    cam: &RigCamera,
    ci: usize,
    jitter: &mut StdRng,
) -> Option<RawDetection> {
    let Filming { cfg, truth, s, m, .. } = *filming;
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
