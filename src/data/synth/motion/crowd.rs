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
//! - **Occlusion.** Everyone's capsules hide everyone
//!   ([`detector::occlusion`](super::super::detector::occlusion)); a keypoint hidden behind *another* person is,
//!   with probability `taken`, reported where that person's same keypoint is (a detector attaches
//!   the limb in front to the person behind), and otherwise missing or noisy as for
//!   self-occlusion.
//! - **Spurious people.** A camera may see a *poster* (probability `poster` per camera and
//!   sequence): a still figure at a fixed place in that image, detected in every frame with a
//!   jitter of a pixel or two; and now and then (`reflection`, per camera and frame) a
//!   *reflection*: a real person's detection mirrored about a vertical line of the image, left and
//!   right exchanged. Neither is consistent with any other camera, so neither is a 3D person.
//! - **Order.** Each camera's detections are shuffled, as OpenPose lists people in no order.
//!   (Everything a camera reports of a frame: [`detector::frame`](super::super::detector::frame).)
//! - **Truth.** `body3DScene` holds one body per person, `id` = the person's index (0 = the
//!   subject), and so does `handRecon3D`.
//! - **Alone** (`alone = true`): each person of each scene is also written as a sequence of their
//!   own (`synth_s03_m0_p2`: person 2 of scene `synth_s03_m0`), the same motion filmed by the same
//!   cameras with nobody else there and nothing spurious: the control that crowding is measured
//!   against. Each person's detections draw from a random stream of their own per camera, so a
//!   person's noise alone and in the crowd is the same until crowding changes what is seen.

use glam::Vec3;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

use crate::data::synth::body::subjects::Subject;
use crate::data::synth::body::tree::BodyPose;
use crate::data::synth::config::SynthConfig;
use crate::data::synth::motion::mocap::Clip;
use crate::data::synth::motion::sequence::{animate, sequence_name, shots, SequenceTruth};
use crate::data::synth::smooth::mix_seed;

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
