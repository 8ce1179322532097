//! The `random` rig's cameras, drawn as real ones are set up by hand: per camera an image size in
//! either orientation, a lens from wide to long, a distance, a height, a downward tilt from eye
//! level and a roll, all from a [`RingSpec`] whose `height_mm` is set.
//!
//! # Drawing (world frame: -Y up, floor y = 0, mm)
//! Camera `i` of `n` sits at azimuth `a0 + 2 pi (i + u) / n`, `u` in [-0.2, 0.2], and looks at an
//! aim point at height `h_aim` on the vertical axis (jittered 5 cm) from a distance `d`, tilted
//! `tilt` down, rolled `roll`: its centre is `d cos(tilt)` from the axis at height
//! `h = h_aim + d sin(tilt)`. `(size, d, tilt, h_aim, roll)` are drawn uniformly and drawn again
//! until `h` is within `height_mm` and the subject fits the widest lens allowed (below), so
//! distance, height and tilt are drawn jointly: a far camera cannot be steep and 3 m high.
//!
//! The focal length is `U(focal_per_side) x` the image's longer side, lowered to
//! [`fitting_focal`] so that a subject anywhere in the area is seen whole; a placement where
//! even the widest lens (`focal_per_side.0`) would not show it is redrawn, which is what keeps
//! the nearest cameras about 2 m from the aim point although `distance_mm` starts lower.

use glam::DVec3;
use rand::Rng;

use super::RingSpec;
use crate::data::synth::rig::camera::{look_at, RigCamera};

/// Top of the box a subject must fit in (a tall subject's raised hands), mm above the floor.
const FIT_TOP_MM: f64 = 2100.0;
/// Half width of that box beyond the area radius, mm.
const FIT_SIDE_MM: f64 = 400.0;
/// Draws of one camera before the last one is kept even if it does not fit (never reached with
/// the `random` ranges, where about one draw in three is kept).
const MAX_DRAWS: usize = 500;

/// The largest focal length (px) at which a subject anywhere in the area (a box from the floor
/// to [`FIT_TOP_MM`] and `area + FIT_SIDE_MM` to either side) fits a `width x height` image
/// from `distance` to the aim point at height `aim_h`, rolled by `roll` (radians): the box's half
/// extents about the aim point, turned by the roll, over the nearest depth `distance - area`.
pub fn fitting_focal(
    width: u32,
    height: u32,
    distance_mm: f64,
    area_mm: f64,
    aim_h: f64,
    roll: f64,
) -> f64 {
    let up = (FIT_TOP_MM - aim_h).max(aim_h);
    let side = area_mm + FIT_SIDE_MM;
    let near = (distance_mm - area_mm).max(1.0);
    let (s, c) = (roll.sin().abs(), roll.cos().abs());
    let vertical = 0.5 * height as f64 * near / (up * c + side * s);
    let horizontal = 0.5 * width as f64 * near / (up * s + side * c);
    vertical.min(horizontal)
}

/// One placement: image size, distance, tilt (rad), aim height, roll (rad), focal length.
struct Placement {
    size: (u32, u32),
    distance: f64,
    tilt: f64,
    aim_h: f64,
    roll: f64,
    focal: f64,
}

fn draw_placement(spec: &RingSpec, area_mm: f64, rng: &mut impl Rng) -> Placement {
    let span = |rng: &mut dyn rand::RngCore, (a, b): (f64, f64)| {
        if a < b {
            rng.gen_range(a..=b)
        } else {
            a
        }
    };
    let (hmin, hmax) = spec.height_mm.expect("a wide-range spec");
    let (fmin, fmax) = spec.focal_per_side.unwrap_or((0.5, 1.9));
    let mut last = None;
    for _ in 0..MAX_DRAWS {
        let size = spec.sizes[rng.gen_range(0..spec.sizes.len())];
        let distance = span(rng, spec.distance_mm);
        let tilt = span(rng, spec.tilt_deg).to_radians();
        let aim_h = span(rng, spec.aim_height_mm);
        let roll = rng.gen_range(-spec.roll_deg..=spec.roll_deg).to_radians();
        let side = size.0.max(size.1) as f64;
        let fit = fitting_focal(size.0, size.1, distance, area_mm, aim_h, roll);
        let focal = (span(rng, (fmin, fmax)) * side).min(fit);
        let p = Placement { size, distance, tilt, aim_h, roll, focal };
        let h = aim_h + distance * tilt.sin();
        if (hmin..=hmax).contains(&h) && fit >= fmin * side {
            return p;
        }
        last = Some(p);
    }
    last.expect("MAX_DRAWS > 0")
}

/// Camera `i` of `n` of a wide-range ring (module docs), azimuths from `az0`.
pub fn wide_camera(
    i: usize,
    n: usize,
    az0: f64,
    spec: &RingSpec,
    area_mm: f64,
    rng: &mut impl Rng,
) -> RigCamera {
    let p = draw_placement(spec, area_mm, rng);
    let az = az0 + std::f64::consts::TAU * (i as f64 + rng.gen_range(-0.2..0.2)) / n as f64;
    // world: -Y up, so a height h is y = -h
    let aim = DVec3::new(rng.gen_range(-50.0..50.0), -p.aim_h, rng.gen_range(-50.0..50.0));
    let d = p.distance;
    let centre = aim
        + DVec3::new(d * p.tilt.cos() * az.cos(), -d * p.tilt.sin(), d * p.tilt.cos() * az.sin());
    let r = look_at(centre, aim, p.roll);
    let k = super::intrinsics(p.focal, p.size.0, p.size.1, rng);
    RigCamera::hd(i, p.size, k, r, centre, spec.distortion(rng))
}
