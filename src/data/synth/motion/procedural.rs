//! Procedural motion: joint angles within anatomical limits, driven by a handful of motion
//! programs (walking with turns, turning on the spot, reaching, squatting, arm raises, random
//! smooth trajectories), turned into joint positions by forward kinematics on the subject's own
//! bones. It adds what the 15 clips lack: many arm and torso configurations, crouches at any
//! depth, and poses no clip has.
//!
//! # Angles
//! All in radians, in the parent's frame (+x forward, +y up, +z right at rest). A limb's local
//! rotation is `R_z(flex) R_x(abduction) R_y(twist)`; positive flexion moves a hanging limb
//! forward, positive abduction moves it away from the midline, knee flexion folds the shank
//! backwards, ankle flexion lifts the toes. The spine and neck bend forwards with positive
//! flexion and to the subject's right with positive lateral bend.

use glam::{Quat, Vec2, Vec3};
use rand::Rng;

use crate::data::synth::body::subjects::Subject;
use crate::data::synth::body::tree::{j, BodyPose, N_JOINTS, PARENTS, REST_OFFSETS_M};
use crate::data::synth::smooth::SmoothSignal;

mod programs;

/// Side index: 0 = right (+z), 1 = left (-z).
const SIDES: [f32; 2] = [1.0, -1.0];

/// One frame of joint angles, radians. Index 0 of each pair is the right side.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Dofs {
    /// Pelvis position on the floor plane (x, z), mm, and heading about +y.
    pub root_xz: Vec2,
    pub heading: f32,
    /// Forward lean and sideways roll of the pelvis.
    pub pelvis_pitch: f32,
    pub pelvis_roll: f32,
    /// Spine and neck: (flexion, lateral bend, twist).
    pub spine: [f32; 3],
    pub neck: [f32; 3],
    /// Hips and shoulders: (flexion, abduction, twist) per side.
    pub hip: [[f32; 3]; 2],
    pub shoulder: [[f32; 3]; 2],
    pub knee: [f32; 2],
    pub elbow: [f32; 2],
    pub ankle: [f32; 2],
}

/// Anatomical limits (min, max), degrees, per angle; [`Dofs::clamp_to_limits`] enforces them.
pub mod limits {
    pub const PELVIS_PITCH: (f32, f32) = (-15.0, 45.0);
    pub const PELVIS_ROLL: (f32, f32) = (-12.0, 12.0);
    pub const SPINE: [(f32, f32); 3] = [(-25.0, 60.0), (-25.0, 25.0), (-35.0, 35.0)];
    pub const NECK: [(f32, f32); 3] = [(-40.0, 50.0), (-30.0, 30.0), (-65.0, 65.0)];
    pub const HIP: [(f32, f32); 3] = [(-20.0, 115.0), (-15.0, 45.0), (-35.0, 35.0)];
    pub const SHOULDER: [(f32, f32); 3] = [(-50.0, 170.0), (-10.0, 170.0), (-60.0, 60.0)];
    pub const KNEE: (f32, f32) = (0.0, 140.0);
    pub const ELBOW: (f32, f32) = (0.0, 145.0);
    pub const ANKLE: (f32, f32) = (-40.0, 25.0);
}

fn clamp_deg(v: f32, (lo, hi): (f32, f32)) -> f32 {
    v.clamp(lo.to_radians(), hi.to_radians())
}

fn within_deg(v: f32, (lo, hi): (f32, f32)) -> bool {
    v >= lo.to_radians() - 1e-6 && v <= hi.to_radians() + 1e-6
}

impl Dofs {
    /// Every angle clamped into its limit.
    pub fn clamp_to_limits(mut self) -> Dofs {
        use limits::*;
        self.pelvis_pitch = clamp_deg(self.pelvis_pitch, PELVIS_PITCH);
        self.pelvis_roll = clamp_deg(self.pelvis_roll, PELVIS_ROLL);
        for k in 0..3 {
            self.spine[k] = clamp_deg(self.spine[k], SPINE[k]);
            self.neck[k] = clamp_deg(self.neck[k], NECK[k]);
            for s in 0..2 {
                self.hip[s][k] = clamp_deg(self.hip[s][k], HIP[k]);
                self.shoulder[s][k] = clamp_deg(self.shoulder[s][k], SHOULDER[k]);
            }
        }
        for s in 0..2 {
            self.knee[s] = clamp_deg(self.knee[s], KNEE);
            self.elbow[s] = clamp_deg(self.elbow[s], ELBOW);
            self.ankle[s] = clamp_deg(self.ankle[s], ANKLE);
        }
        self
    }

    /// True when every angle is inside its limit.
    pub fn within_limits(&self) -> bool {
        use limits::*;
        let mut ok = within_deg(self.pelvis_pitch, PELVIS_PITCH)
            && within_deg(self.pelvis_roll, PELVIS_ROLL);
        for k in 0..3 {
            ok &= within_deg(self.spine[k], SPINE[k]) && within_deg(self.neck[k], NECK[k]);
            for s in 0..2 {
                ok &= within_deg(self.hip[s][k], HIP[k])
                    && within_deg(self.shoulder[s][k], SHOULDER[k]);
            }
        }
        for s in 0..2 {
            ok &= within_deg(self.knee[s], KNEE)
                && within_deg(self.elbow[s], ELBOW)
                && within_deg(self.ankle[s], ANKLE);
        }
        ok
    }
}

/// Limb rotation `R_z(flex) R_x(abd) R_y(twist)`, with abduction mirrored for the left side.
fn limb_rot(flex: f32, abd: f32, twist: f32, side: f32) -> Quat {
    Quat::from_rotation_z(flex)
        * Quat::from_rotation_x(-side * abd)
        * Quat::from_rotation_y(side * twist)
}

/// Forward kinematics: joint positions (stage frame, mm) of `subject` in pose `dofs`, placed on
/// the floor (the lowest joint at `y = 0`). The head rotation is the neck joint's world rotation,
/// as in the clips.
pub fn forward_kinematics(dofs: &Dofs, subject: &Subject) -> BodyPose {
    let mut local = [Quat::IDENTITY; N_JOINTS];
    local[j::PELVIS] = Quat::from_rotation_y(dofs.heading)
        * Quat::from_rotation_z(-dofs.pelvis_pitch)
        * Quat::from_rotation_x(dofs.pelvis_roll);
    local[j::CHEST] = Quat::from_rotation_z(-dofs.spine[0])
        * Quat::from_rotation_x(dofs.spine[1])
        * Quat::from_rotation_y(dofs.spine[2]);
    local[j::NECK] = Quat::from_rotation_z(-dofs.neck[0])
        * Quat::from_rotation_x(dofs.neck[1])
        * Quat::from_rotation_y(dofs.neck[2]);
    for (s, &side) in SIDES.iter().enumerate() {
        let (hip, knee, ankle) = if s == 0 {
            (j::R_HIP, j::R_KNEE, j::R_ANKLE)
        } else {
            (j::L_HIP, j::L_KNEE, j::L_ANKLE)
        };
        let (sh, el) =
            if s == 0 { (j::R_SHOULDER, j::R_ELBOW) } else { (j::L_SHOULDER, j::L_ELBOW) };
        let h = dofs.hip[s];
        local[hip] = limb_rot(h[0], h[1], h[2], side);
        local[knee] = Quat::from_rotation_z(-dofs.knee[s]);
        local[ankle] = Quat::from_rotation_z(dofs.ankle[s]);
        let a = dofs.shoulder[s];
        local[sh] = limb_rot(a[0], a[1], a[2], side);
        local[el] = Quat::from_rotation_z(dofs.elbow[s]);
    }
    let rest = crate::data::synth::body::tree::rest_bones_mm();
    let mut world_rot = [Quat::IDENTITY; N_JOINTS];
    let mut joints = [Vec3::ZERO; N_JOINTS];
    for i in 0..N_JOINTS {
        if i == j::PELVIS {
            world_rot[i] = local[i];
            continue;
        }
        let p = PARENTS[i] as usize;
        // offset scaled to the subject's bone: direction from the rest pose, length from bones[]
        let offset = Vec3::from_array(REST_OFFSETS_M[i]) * (subject.bones[i] / rest[i]) * 1000.0;
        joints[i] = joints[p] + world_rot[p] * offset;
        world_rot[i] = (world_rot[p] * local[i]).normalize();
    }
    let mut pose = BodyPose { joints, head: world_rot[j::NECK] };
    let lift = -pose.lowest();
    let shift = Vec3::new(dofs.root_xz.x, lift, dofs.root_xz.y);
    for p in pose.joints.iter_mut() {
        *p += shift;
    }
    pose
}

/// The motion programs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Program {
    /// Walking towards random waypoints within `radius` of the centre, turning on the way.
    Walk,
    /// Stepping on the spot while turning through a large angle.
    Turn,
    /// Reaching with one or both arms to random targets, leaning and twisting the trunk.
    Reach,
    /// Squats of random depth, arms forward for balance.
    Squat,
    /// Raising the arms forwards or sideways, together or in turn.
    ArmRaise,
    /// Every angle on its own smooth random trajectory inside its limits.
    RandomSmooth,
    /// Rare pose: standing on one leg, the other lifted (hip and knee flexed), arms out to balance.
    OneLeg,
    /// Rare pose: both arms overhead, stretching sideways.
    ArmsOverhead,
    /// Rare pose: sitting (on an unseen seat: thighs level, shins upright) or a deep crouch.
    Sit,
}

pub const PROGRAMS: [Program; 6] = [
    Program::Walk,
    Program::Turn,
    Program::Reach,
    Program::Squat,
    Program::ArmRaise,
    Program::RandomSmooth,
];

/// Poses the dome's usual mix sees rarely, drawn for a `motion.rare_poses` fraction of shots.
pub const RARE_PROGRAMS: [Program; 3] = [Program::OneLeg, Program::ArmsOverhead, Program::Sit];

/// A motion program with its random parameters drawn, ready to be sampled at any time.
pub struct Motion {
    program: Program,
    start_xz: Vec2,
    start_heading: f32,
    /// Program-specific smooth signals and numbers.
    signals: Vec<SmoothSignal>,
    params: Vec<f32>,
    /// Waypoints for walking (mm on the floor plane).
    waypoints: Vec<Vec2>,
}

fn deg(v: f32) -> f32 {
    v.to_radians()
}

impl Motion {
    /// Draws a program's parameters; the body starts within `radius` mm of the centre.
    pub fn new(program: Program, rng: &mut impl Rng, radius: f32) -> Motion {
        let r = radius * rng.gen::<f32>().sqrt();
        let a = rng.gen_range(0.0..std::f32::consts::TAU);
        let start_xz = Vec2::new(r * a.cos(), r * a.sin());
        let start_heading = rng.gen_range(-std::f32::consts::PI..std::f32::consts::PI);
        let signals = (0..32).map(|_| SmoothSignal::new(rng, 3, 0.08, 0.6)).collect();
        let params = (0..8).map(|_| rng.gen::<f32>()).collect();
        let waypoints = (0..16)
            .map(|_| {
                let r = radius * rng.gen::<f32>().sqrt();
                let a = rng.gen_range(0.0..std::f32::consts::TAU);
                Vec2::new(r * a.cos(), r * a.sin())
            })
            .collect();
        Motion { program, start_xz, start_heading, signals, params, waypoints }
    }

    pub fn program(&self) -> Program {
        self.program
    }

    /// Joint angles for frames `0..n` at `fps`, clamped to the limits. Programs that move the root
    /// integrate it frame by frame, so this is a whole trajectory rather than a pure function of t.
    /// Each frame: the idle motion every program starts from, then the program's own
    /// ([`programs`]).
    pub fn dofs(&self, n: usize, fps: f32) -> Vec<Dofs> {
        let dt = 1.0 / fps;
        let mut root = programs::Root {
            pos: self.start_xz,
            heading: self.start_heading,
            waypoint: 0,
            phase: 0.0,
        };
        let mut out = Vec::with_capacity(n);
        for f in 0..n {
            let t = f as f32 * dt;
            let mut d = self.idle(t, &root);
            match self.program {
                Program::Walk => self.walk(&mut d, &mut root, dt),
                Program::Turn => self.turn(&mut d, t, &mut root, dt),
                Program::Reach => self.reach(&mut d, t),
                Program::Squat => self.squat(&mut d, t),
                Program::ArmRaise => self.arm_raise(&mut d, t),
                Program::RandomSmooth => self.random_smooth(&mut d, t),
                Program::OneLeg => self.one_leg(&mut d, t),
                Program::ArmsOverhead => self.arms_overhead(&mut d, t),
                Program::Sit => self.sit(&mut d, t),
            }
            out.push(d.clamp_to_limits());
        }
        out
    }
}

/// Gait cycle at `phase` (radians) with `amount` in `[0, 1]` scaling the swing: hips swing
/// opposite each other, the knee folds in swing, the arms swing against the legs.
fn gait(d: &mut Dofs, phase: f32, amount: f32) {
    let a = amount.clamp(0.0, 1.2);
    for s in 0..2 {
        let p = phase + std::f32::consts::PI * s as f32;
        d.hip[s][0] = deg(8.0) * a + deg(24.0) * a * p.sin();
        d.knee[s] = deg(5.0) + deg(55.0) * a * (0.5 + 0.5 * (p + 1.2).sin()).powi(2);
        d.ankle[s] = deg(10.0) * a * (p - 0.6).sin();
        d.shoulder[s][0] = -deg(20.0) * a * p.sin();
        d.elbow[s] = deg(15.0) + deg(15.0) * a * (0.5 + 0.5 * (-p).sin());
    }
    d.pelvis_roll = deg(4.0) * a * phase.sin();
    d.spine[2] = deg(6.0) * a * phase.sin();
}

fn wrap_angle(a: f32) -> f32 {
    let t = std::f32::consts::TAU;
    a - t * ((a + std::f32::consts::PI) / t).floor()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn rest_pose_fk_has_the_subjects_bones_and_stands_on_the_floor() {
        let s = Subject::sample(5, 2);
        let pose = forward_kinematics(&Dofs::default(), &s);
        for i in 1..N_JOINTS {
            let p = PARENTS[i] as usize;
            let len = (pose.joints[i] - pose.joints[p]).length();
            assert!((len - s.bones[i]).abs() < 1e-2, "bone {i}: {len} vs {}", s.bones[i]);
        }
        assert!(pose.lowest().abs() < 1e-3);
        // facing +x at heading 0: the toes are in front of the heels, the right hip at +z
        assert!(pose.joints[j::R_TOE].x > pose.joints[j::R_HEEL].x);
        assert!(pose.joints[j::R_HIP].z > pose.joints[j::L_HIP].z);
        assert!(pose.joints[j::HEAD_TOP].y > 1300.0 * s.scale);
    }

    #[test]
    fn flexion_signs_move_limbs_forward() {
        let s = Subject::sample(5, 0);
        let mut d = Dofs::default();
        d.hip[0][0] = deg(60.0);
        d.shoulder[1][0] = deg(90.0);
        d.knee[0] = deg(90.0);
        let pose = forward_kinematics(&d, &s);
        assert!(pose.joints[j::R_KNEE].x > 200.0, "hip flexion should lift the knee forward");
        assert!(pose.joints[j::R_ANKLE].x < pose.joints[j::R_KNEE].x, "knee folds backwards");
        assert!(pose.joints[j::L_ELBOW].x > 200.0, "shoulder flexion moves the arm forward");
    }

    #[test]
    fn every_program_stays_within_limits_and_near_the_centre() {
        let s = Subject::sample(1, 1);
        let mut rng = rand::rngs::StdRng::seed_from_u64(9);
        for &prog in PROGRAMS.iter().chain(&RARE_PROGRAMS) {
            for _ in 0..3 {
                let m = Motion::new(prog, &mut rng, 800.0);
                for d in m.dofs(150, 30.0) {
                    assert!(d.within_limits(), "{prog:?} out of limits: {d:?}");
                    assert!(d.root_xz.length() < 1400.0, "{prog:?} wandered to {:?}", d.root_xz);
                    let pose = forward_kinematics(&d, &s);
                    assert!(pose.is_finite());
                }
            }
        }
    }

    #[test]
    fn rare_programs_make_the_poses_they_name() {
        let s = Subject::sample(2, 3);
        let mut rng = rand::rngs::StdRng::seed_from_u64(5);
        // heights above the floor (the stage frame is y up), mm
        let up = |p: &BodyPose, k: usize| p.joints[k].y;
        let standing = forward_kinematics(&Dofs::default(), &s);
        for _ in 0..4 {
            // after the ease-in (frame 45 at 30 fps = 1.5 s)
            let one = forward_kinematics(
                &Motion::new(Program::OneLeg, &mut rng, 500.0).dofs(60, 30.0)[45],
                &s,
            );
            let (r, l) = (up(&one, j::R_ANKLE), up(&one, j::L_ANKLE));
            assert!(r.max(l) > r.min(l) + 120.0, "one leg: ankles at {r} and {l} mm");
            let arms = forward_kinematics(
                &Motion::new(Program::ArmsOverhead, &mut rng, 500.0).dofs(60, 30.0)[45],
                &s,
            );
            assert!(
                up(&arms, j::R_WRIST).min(up(&arms, j::L_WRIST)) > up(&arms, j::HEAD_TOP),
                "arms overhead: wrists {} {}, head top {}, shoulder {}",
                up(&arms, j::R_WRIST),
                up(&arms, j::L_WRIST),
                up(&arms, j::HEAD_TOP),
                up(&arms, j::R_SHOULDER)
            );
            let sit = forward_kinematics(
                &Motion::new(Program::Sit, &mut rng, 500.0).dofs(60, 30.0)[45],
                &s,
            );
            assert!(
                up(&sit, j::PELVIS) < 0.75 * up(&standing, j::PELVIS),
                "sitting: pelvis at {} mm",
                up(&sit, j::PELVIS)
            );
        }
    }
}
