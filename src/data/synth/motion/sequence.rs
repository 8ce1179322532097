//! One sequence: one subject doing a run of motion, built from shots (stretches of one motion
//! source: a retargeted clip or a procedural program), plus an optional bystander.
//!
//! Shots are independent: a new shot may start anywhere in the area with any heading. The
//! learning problem uses single frames (no temporal cue), so the cut between shots costs nothing,
//! and short shots give many more distinct placements than one long take.

use glam::{Quat, Vec2, Vec3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

use crate::data::synth::body::hands::HandMotion;
use crate::data::synth::body::subjects::Subject;
use crate::data::synth::body::tree::{j, BodyPose};
use crate::data::synth::config::SynthConfig;
use crate::data::synth::keypoints::{keypoints, Keypoints};
use crate::data::synth::motion::mocap::{clip_leg_length, retarget, Clip};
use crate::data::synth::motion::procedural::{
    forward_kinematics, Motion, Program, PROGRAMS, RARE_PROGRAMS,
};
use crate::data::synth::smooth::mix_seed;

/// Where a frame's motion came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    Mocap { clip: usize, mirrored: bool },
    Procedural(Program),
}

/// The truth of one sequence.
///
/// # Shapes
/// - `poses`, `sources`, `subject_kp`: (F,) one per frame
/// - `bystander_kp`: (F,) when there is a bystander, else empty
/// - `crowd`: (P - 1,) the other people of a scene of `P` people, each with (F,) keypoints
pub struct SequenceTruth {
    pub name: String,
    pub subject: Subject,
    pub poses: Vec<BodyPose>,
    pub sources: Vec<Source>,
    pub subject_kp: Vec<Keypoints>,
    pub bystander: Option<Subject>,
    pub bystander_kp: Vec<Keypoints>,
    /// The other people of a crowd scene (`people > 1`, [`super::crowd`]), ids 1, 2, ...
    pub crowd: Vec<(Subject, Vec<Keypoints>)>,
}

/// Name of sequence `m` of subject `s`: `synth_s03_m1`.
pub fn sequence_name(subject: usize, m: usize) -> String {
    format!("synth_s{subject:02}_m{m}")
}

/// Builds the truth of sequence `m` of subject `subject_id`, deterministic from the config's
/// seed alone (each sequence has its own RNG stream, so sequences can be built in parallel).
pub fn build_sequence(
    cfg: &SynthConfig,
    clips: &[Clip],
    subject_id: usize,
    m: usize,
) -> SequenceTruth {
    let mut rng = StdRng::seed_from_u64(mix_seed(&[cfg.seed, 0x5E9, subject_id as u64, m as u64]));
    let subject = Subject::sample(cfg.seed, subject_id);
    let (poses, sources, _) = shots(cfg, clips, &subject, &mut rng);
    let subject_kp = animate(&poses, &subject, cfg.fps, &mut rng, |_| Vec3::ZERO);
    let n = cfg.frames_per_sequence;
    let (bystander, bystander_kp) = if rng.gen::<f32>() < cfg.noise.second_person {
        let b = Subject::sample(cfg.seed ^ 0xB757_A4DE, subject_id * 100 + m);
        let kp = bystander_track(&b, n, cfg, &mut rng);
        (Some(b), kp)
    } else {
        (None, Vec::new())
    };
    SequenceTruth {
        name: sequence_name(subject_id, m),
        subject,
        poses,
        sources,
        subject_kp,
        bystander,
        bystander_kp,
        crowd: Vec::new(),
    }
}

/// One person's motion over a sequence: shots of retargeted clips and procedural programs, cut to
/// `cfg.frames_per_sequence` frames, placed within `cfg.area_radius_mm` of the centre.
///
/// # Shapes
/// - returns (F,) poses, (F,) sources, and the first frame of every shot
pub fn shots(
    cfg: &SynthConfig,
    clips: &[Clip],
    subject: &Subject,
    rng: &mut StdRng,
) -> (Vec<BodyPose>, Vec<Source>, Vec<usize>) {
    let n = cfg.frames_per_sequence;
    let mut poses = Vec::with_capacity(n);
    let mut sources = Vec::with_capacity(n);
    let mut starts = Vec::new();
    let mix = &cfg.motion;
    let p_mocap = if clips.is_empty() { 0.0 } else { mix.mocap / (mix.mocap + mix.procedural) };
    while poses.len() < n {
        let left = n - poses.len();
        let want = ((rng.gen_range(mix.shot_min_s..=mix.shot_max_s) * cfg.fps).ceil() as usize)
            .clamp(1, left);
        // the draw only happens when rare poses are asked for: datasets without keep their bytes
        let rare = mix.rare_poses > 0.0 && rng.gen::<f32>() < mix.rare_poses;
        let (shot, src) = if !rare && rng.gen::<f32>() < p_mocap {
            let c = rng.gen_range(0..clips.len());
            let mirrored = rng.gen::<f32>() < mix.mirror;
            (
                mocap_shot(&clips[c], subject, mirrored, want, cfg, rng),
                Source::Mocap { clip: c, mirrored },
            )
        } else {
            let programs: &[Program] = if rare { &RARE_PROGRAMS } else { &PROGRAMS };
            let prog = programs[rng.gen_range(0..programs.len())];
            (procedural_shot(prog, subject, want, cfg, rng), Source::Procedural(prog))
        };
        starts.push(poses.len());
        sources.extend(std::iter::repeat_n(src, shot.len()));
        poses.extend(shot);
    }
    (poses, sources, starts)
}

/// The keypoints of `poses` with hands that move on their own (two hand motions drawn from
/// `rng`), each frame's body moved by `shift(f)` on the floor (stage frame, mm).
pub fn animate(
    poses: &[BodyPose],
    subject: &Subject,
    fps: f32,
    rng: &mut StdRng,
    shift: impl Fn(usize) -> Vec3,
) -> Vec<Keypoints> {
    let hands = [HandMotion::new(rng), HandMotion::new(rng)];
    poses
        .iter()
        .enumerate()
        .map(|(f, p)| {
            let t = f as f32 / fps;
            let at = shift(f);
            let moved = if at == Vec3::ZERO { *p } else { p.transformed(Quat::IDENTITY, at) };
            keypoints(&moved, subject, &[hands[0].state(t), hands[1].state(t)])
        })
        .collect()
}

/// A stretch of one clip: random start, speed, heading and position, optionally mirrored,
/// retargeted onto `subject`, grounded, and cut where it would leave the area.
fn mocap_shot(
    clip: &Clip,
    subject: &Subject,
    mirrored: bool,
    want: usize,
    cfg: &SynthConfig,
    rng: &mut impl Rng,
) -> Vec<BodyPose> {
    let speed = rng.gen_range(cfg.motion.speed_min..=cfg.motion.speed_max);
    let step = speed / cfg.fps;
    let span = step * want as f32;
    let start = if clip.looped {
        rng.gen_range(0.0..clip.duration())
    } else {
        rng.gen_range(0.0..=(clip.duration() - span).max(0.0))
    };
    let leg = clip_leg_length();
    let mut shot: Vec<BodyPose> = (0..want)
        .map_while(|k| {
            let t = start + k as f32 * step;
            // a clip that does not loop ends the shot at its end
            if !clip.looped && t > clip.duration() + 1e-4 {
                return None;
            }
            let pose = clip.sample(t);
            let pose = if mirrored { pose.mirrored() } else { pose };
            Some(retarget(&pose, subject, leg))
        })
        .collect();
    // ground the shot: the median over frames of the lowest point goes to the floor (per clip,
    // not per frame, so jumps stay jumps)
    let mut lows: Vec<f32> = shot.iter().map(|p| p.lowest()).collect();
    lows.sort_by(f32::total_cmp);
    let ground = lows[lows.len() / 2];
    // anchor the path at its middle frame's pelvis (for curved paths the bounding box's centre
    // may be far from the path), turn it to a random heading, put it somewhere in the middle
    let anchor = shot[shot.len() / 2].joints[j::PELVIS];
    let mid = Vec2::new(anchor.x, anchor.z);
    let heading = Quat::from_rotation_y(rng.gen_range(0.0..std::f32::consts::TAU));
    let r = 0.4 * cfg.area_radius_mm * rng.gen::<f32>().sqrt();
    let a = rng.gen_range(0.0..std::f32::consts::TAU);
    let target = Vec3::new(r * a.cos(), 0.0, r * a.sin());
    let shift = target - heading * Vec3::new(mid.x, ground, mid.y);
    for p in shot.iter_mut() {
        *p = p.transformed(heading, shift);
    }
    keep_inside(shot, 1.1 * cfg.area_radius_mm.max(1.0))
}

/// The longest run of frames whose pelvis stays within `radius` of the centre (never empty).
fn keep_inside(shot: Vec<BodyPose>, radius: f32) -> Vec<BodyPose> {
    let inside =
        |p: &BodyPose| Vec2::new(p.joints[j::PELVIS].x, p.joints[j::PELVIS].z).length() <= radius;
    let (mut best, mut cur_start) = ((0usize, 0usize), None::<usize>);
    for (i, p) in shot.iter().enumerate() {
        match (inside(p), cur_start) {
            (true, None) => cur_start = Some(i),
            (false, Some(s)) => {
                if i - s > best.1 - best.0 {
                    best = (s, i);
                }
                cur_start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = cur_start {
        if shot.len() - s > best.1 - best.0 {
            best = (s, shot.len());
        }
    }
    if best.1 == best.0 {
        // nothing inside (a very wide clip path): keep the frame nearest the centre
        let i = (0..shot.len())
            .min_by(|&a, &b| {
                let d =
                    |p: &BodyPose| Vec2::new(p.joints[j::PELVIS].x, p.joints[j::PELVIS].z).length();
                d(&shot[a]).total_cmp(&d(&shot[b]))
            })
            .unwrap_or(0);
        best = (i, i + 1);
    }
    shot[best.0..best.1].to_vec()
}

fn procedural_shot(
    prog: Program,
    subject: &Subject,
    want: usize,
    cfg: &SynthConfig,
    rng: &mut impl Rng,
) -> Vec<BodyPose> {
    let motion = Motion::new(prog, rng, 0.8 * cfg.area_radius_mm);
    motion.dofs(want, cfg.fps).iter().map(|d| forward_kinematics(d, subject)).collect()
}

/// A bystander standing 3.7 to 5 m from the centre (outside the camera ring), moving on the spot;
/// only the cameras facing that way see them.
fn bystander_track(b: &Subject, n: usize, cfg: &SynthConfig, rng: &mut impl Rng) -> Vec<Keypoints> {
    let prog = [Program::Reach, Program::ArmRaise, Program::RandomSmooth, Program::Turn]
        [rng.gen_range(0..4)];
    let motion = Motion::new(prog, rng, 300.0);
    let r = rng.gen_range(3700.0f32..5000.0);
    let a = rng.gen_range(0.0..std::f32::consts::TAU);
    let at = Vec3::new(r * a.cos(), 0.0, r * a.sin());
    let hands = [HandMotion::new(rng), HandMotion::new(rng)];
    motion
        .dofs(n, cfg.fps)
        .iter()
        .enumerate()
        .map(|(f, d)| {
            let pose = forward_kinematics(d, b).transformed(Quat::IDENTITY, at);
            let t = f as f32 / cfg.fps;
            keypoints(&pose, b, &[hands[0].state(t), hands[1].state(t)])
        })
        .collect()
}
