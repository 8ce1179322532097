//! The motion programs of [`Motion::dofs`], one function each: the idle motion every frame starts
//! from, then the program's joint angles at time `t` (s). Walk and Turn also move the root,
//! carried from frame to frame in [`Root`].

use glam::Vec2;

use super::{deg, gait, limits, wrap_angle, Dofs, Motion};
use crate::data::synth::smooth::smoothstep;

/// The root's state carried over frames: position on the floor (mm), heading, the next
/// waypoint and the gait's phase (radians).
pub(super) struct Root {
    pub pos: Vec2,
    pub heading: f32,
    pub waypoint: usize,
    pub phase: f32,
}

impl Motion {
    /// Light idle motion everywhere: breathing sway, head looking around; the root where it is.
    pub(super) fn idle(&self, t: f32, root: &Root) -> Dofs {
        let mut d = Dofs { root_xz: root.pos, heading: root.heading, ..Dofs::default() };
        d.spine = [
            deg(4.0) * self.signals[0].eval(t),
            deg(3.0) * self.signals[1].eval(t),
            deg(6.0) * self.signals[2].eval(t),
        ];
        d.neck = [
            deg(12.0) * self.signals[3].eval(t),
            deg(8.0) * self.signals[4].eval(t),
            deg(30.0) * self.signals[5].eval(t),
        ];
        for s in 0..2 {
            d.shoulder[s] = [
                deg(8.0) * self.signals[6 + s].eval(t),
                deg(8.0) + deg(6.0) * self.signals[8 + s].eval(t),
                0.0,
            ];
            d.elbow[s] = deg(15.0) + deg(10.0) * self.signals[10 + s].eval01(t);
            d.knee[s] = deg(3.0) + deg(4.0) * self.signals[12 + s].eval01(t);
        }
        d
    }

    /// Walking from waypoint to waypoint, turning at most 100 degrees/s, one step of `dt`.
    pub(super) fn walk(&self, d: &mut Dofs, root: &mut Root, dt: f32) {
        let speed = 700.0 + 600.0 * self.params[0]; // mm/s
        let target = self.waypoints[root.waypoint % self.waypoints.len()];
        let to = target - root.pos;
        if to.length() < 250.0 {
            root.waypoint += 1;
        }
        // heading psi faces (cos psi, -sin psi) on (x, z)
        let want = (-to.y).atan2(to.x);
        let err = wrap_angle(want - root.heading);
        let max_turn = deg(100.0) * dt;
        root.heading += err.clamp(-max_turn, max_turn);
        // slow down in sharp turns
        let v = speed * (1.0 - 0.6 * (err.abs() / std::f32::consts::PI));
        root.pos += Vec2::new(root.heading.cos(), -root.heading.sin()) * v * dt;
        // stride frequency grows with speed (about 0.9 Hz at 1.2 m/s)
        root.phase += std::f32::consts::TAU * (0.55 + v / 3500.0) * dt;
        gait(d, root.phase, v / 1300.0);
        d.root_xz = root.pos;
        d.heading = root.heading;
    }

    /// Turning on the spot by 90 to 270 degrees over 2 to 4 s, stepping.
    pub(super) fn turn(&self, d: &mut Dofs, t: f32, root: &mut Root, dt: f32) {
        let total =
            (if self.params[0] < 0.5 { -1.0 } else { 1.0 }) * deg(90.0 + 180.0 * self.params[1]);
        let dur = 2.0 + 2.0 * self.params[2];
        d.heading = self.start_heading + total * smoothstep(t / dur);
        root.phase += std::f32::consts::TAU * 1.0 * dt;
        gait(d, root.phase, 0.25);
    }

    /// Reaching with one arm or both to targets drawn anew every 1.2 to 2 s.
    pub(super) fn reach(&self, d: &mut Dofs, t: f32) {
        // a new target every 1.2 to 2 s, eased in and out
        let hold = 1.2 + 0.8 * self.params[0];
        let k = (t / hold).floor();
        let x = smoothstep((t - k * hold) / (0.6 * hold));
        let both = self.params[1] < 0.3;
        for s in 0..2 {
            // targets cycle through 8 drawn poses; the previous one is eased out
            let i = (k as usize * 2 + s) % 8;
            let prev = ((k as usize + 3) * 2 + s) % 8;
            let active = both || (k as usize + s).is_multiple_of(2);
            let target = |i: usize| -> [f32; 4] {
                let u = self.signals[14 + i].eval01(1.7 * i as f32);
                let v = self.signals[(15 + i) % 24].eval01(2.3 * i as f32);
                [
                    deg(20.0 + 140.0 * u),
                    deg(60.0 * v),
                    deg(40.0 * (u - v)),
                    deg(5.0 + 40.0 * (1.0 - u)),
                ]
            };
            let (a, b) = (target(prev), target(i));
            let w = if active { 1.0 } else { 0.15 };
            let mix = |m: usize| w * (a[m] + (b[m] - a[m]) * x);
            d.shoulder[s] = [mix(0), mix(1), mix(2)];
            d.elbow[s] = mix(3).max(deg(5.0));
        }
        d.pelvis_pitch = deg(25.0) * self.params[2] * self.signals[20].eval01(t);
        d.spine[0] += deg(25.0) * self.signals[21].eval01(t) * self.params[3];
        d.spine[2] += deg(30.0) * self.signals[22].eval(t);
    }

    /// Squats of a drawn period and depth.
    pub(super) fn squat(&self, d: &mut Dofs, t: f32) {
        let period = 2.0 + 1.5 * self.params[0];
        let depth = 0.35 + 0.65 * self.params[1];
        let x = depth * 0.5 * (1.0 - (std::f32::consts::TAU * t / period).cos());
        for s in 0..2 {
            d.hip[s] = [deg(105.0) * x, deg(8.0) + deg(12.0) * x * self.params[2], deg(10.0) * x];
            d.knee[s] = deg(125.0) * x;
            d.ankle[s] = deg(25.0) * x;
            d.shoulder[s][0] += deg(80.0) * x * self.params[3];
            d.elbow[s] = deg(10.0) + deg(30.0) * x * (1.0 - self.params[3]);
        }
        d.pelvis_pitch = deg(35.0) * x;
        d.spine[0] += deg(15.0) * x;
    }

    /// Arms raised forward or sideways, together or in turn.
    pub(super) fn arm_raise(&self, d: &mut Dofs, t: f32) {
        let period = 1.8 + 1.5 * self.params[0];
        let sideways = self.params[1];
        for s in 0..2 {
            let shift = if self.params[2] < 0.5 { 0.0 } else { 0.5 * s as f32 };
            let x = 0.5 * (1.0 - (std::f32::consts::TAU * (t / period + shift)).cos());
            let lift = deg(20.0 + 150.0 * self.params[3]) * x;
            d.shoulder[s] = [lift * (1.0 - sideways), lift * sideways + deg(5.0), d.shoulder[s][2]];
            d.elbow[s] = deg(5.0) + deg(40.0) * self.params[4] * x;
        }
    }

    /// Every joint on its own smooth signal within (most of) its limits.
    pub(super) fn random_smooth(&self, d: &mut Dofs, t: f32) {
        let sig = |k: usize, lim: (f32, f32), frac: f32| -> f32 {
            let (lo, hi) = (deg(lim.0), deg(lim.1));
            let mid = 0.5 * (lo + hi);
            mid + 0.5 * (hi - lo) * frac * self.signals[k].eval(t)
        };
        use limits::*;
        d.pelvis_pitch = sig(0, (-5.0, 30.0), 0.9);
        d.spine = [sig(1, SPINE[0], 0.6), sig(2, SPINE[1], 0.6), sig(3, SPINE[2], 0.6)];
        d.neck = [sig(4, NECK[0], 0.7), sig(5, NECK[1], 0.7), sig(6, NECK[2], 0.7)];
        for s in 0..2 {
            let o = 7 * s;
            d.shoulder[s] = [
                sig(7 + o, SHOULDER[0], 0.9),
                sig(8 + o, SHOULDER[1], 0.9),
                sig(9 + o, SHOULDER[2], 0.8),
            ];
            d.elbow[s] = sig(10 + o, ELBOW, 0.9);
            // legs move less, so the figure still stands
            d.hip[s] = [
                sig(11 + o, (-15.0, 60.0), 0.8),
                sig(12 + o, (-5.0, 25.0), 0.8),
                sig(13 + o, HIP[2], 0.6),
            ];
            d.knee[s] = sig(24 + s, (0.0, 90.0), 0.9);
            d.ankle[s] = sig(26 + s, ANKLE, 0.6);
        }
        d.heading = self.start_heading + deg(90.0) * self.signals[28].eval(0.3 * t);
    }

    /// Standing on one leg, swaying.
    pub(super) fn one_leg(&self, d: &mut Dofs, t: f32) {
        // ease into the pose over 0.6 s, then hold it, swaying
        let x = smoothstep(t / 0.6);
        let lift = if self.params[0] < 0.5 { 0 } else { 1 };
        let sway = |k: usize, a: f32| deg(a) * self.signals[k].eval(t);
        d.hip[lift] = [
            x * (deg(30.0 + 60.0 * self.params[1]) + sway(14, 8.0)),
            x * deg(5.0 + 20.0 * self.params[2]),
            0.0,
        ];
        d.knee[lift] = x * (deg(40.0 + 80.0 * self.params[3]) + sway(15, 10.0));
        d.ankle[lift] = x * deg(15.0);
        d.pelvis_roll = x * (if lift == 0 { -1.0 } else { 1.0 }) * deg(4.0) + sway(16, 2.0);
        d.spine[1] += sway(17, 5.0);
        for s in 0..2 {
            d.shoulder[s] = [
                sway(18 + s, 15.0),
                x * deg(40.0 + 50.0 * self.params[4]) + sway(20 + s, 10.0),
                0.0,
            ];
            d.elbow[s] = deg(10.0) + deg(25.0) * self.params[5];
        }
    }

    /// Both arms raised overhead and held.
    pub(super) fn arms_overhead(&self, d: &mut Dofs, t: f32) {
        let x = smoothstep(t / 0.8);
        for s in 0..2 {
            let flex = deg(150.0 + 20.0 * self.params[0]) + deg(8.0) * self.signals[14 + s].eval(t);
            d.shoulder[s] = [x * flex, deg(8.0) + x * deg(25.0) * self.params[1], 0.0];
            d.elbow[s] = deg(5.0) + x * deg(40.0) * self.params[2];
        }
        d.spine[1] += x * deg(12.0) * self.signals[16].eval(0.5 * t);
        d.spine[0] -= x * deg(8.0) * self.params[3];
    }

    /// Sitting down (or crouching) and holding it.
    pub(super) fn sit(&self, d: &mut Dofs, t: f32) {
        let x = smoothstep(t / 1.0);
        let crouch = self.params[0] >= 0.5;
        let (hip, knee, ankle, pitch) =
            if crouch { (112.0, 135.0, 25.0, 40.0) } else { (95.0, 95.0, 5.0, 5.0) };
        let j = |k: usize| 1.0 + 0.06 * self.signals[14 + k].eval(t);
        for s in 0..2 {
            d.hip[s] = [
                x * deg(hip) * j(s),
                deg(5.0) + x * deg(15.0) * self.params[1],
                x * deg(10.0) * self.params[2],
            ];
            d.knee[s] = x * deg(knee) * j(2 + s);
            d.ankle[s] = x * deg(ankle);
            d.shoulder[s] = [x * deg(20.0 + 40.0 * self.params[3]), d.shoulder[s][1], 0.0];
            d.elbow[s] = deg(20.0) + x * deg(60.0) * self.params[4];
        }
        d.pelvis_pitch = x * deg(pitch);
        d.spine[0] += x * deg(15.0) * self.params[5];
    }
}
