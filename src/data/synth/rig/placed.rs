//! Hand-placed rigs: cameras at fixed, written-down places, as a person sets them up in a room,
//! for held-out cross-rig test sets.
//!
//! `rolled4` (issue 22): four cameras around a 0.8 m area, every one rolled 14 to 30 degrees
//! about its optical axis (a real 4-camera capture had one at 26 degrees, and lifted it worst),
//! two far (3.9 to 4.2 m) and two near (2.4 to 2.7 m), portrait and landscape, one high in a
//! corner looking 32 degrees down, one at chest height looking level, consumer-lens distortion.
//! The only randomness is a jitter of 2 cm and 1 degree per dataset seed, so that the rig is the
//! same for every sequence and every run.
//!
//! # Geometry (world frame: -Y up, floor y = 0, mm)
//! Camera `i` stands at azimuth `azimuth_deg` (from +x towards +z), its centre `height_mm` above
//! the floor and `distance_mm` from the aim point `(0, -aim_height_mm, 0)` on the vertical axis,
//! which together fix its downward tilt, `asin((height - aim height) / distance)`; it looks at the
//! aim point and is then rolled by `roll_deg`.

use glam::DVec3;
use rand::Rng;

use crate::data::synth::rig::camera::{look_at, RigCamera};

/// One hand-placed camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placed {
    pub azimuth_deg: f64,
    /// From the camera centre to the aim point.
    pub distance_mm: f64,
    pub height_mm: f64,
    pub aim_height_mm: f64,
    pub roll_deg: f64,
    pub size: (u32, u32),
    pub focal_px: f64,
    /// `[k1, k2, p1, p2, k3]`.
    pub dist: [f64; 5],
}

/// Floor radius the subject moves in for `rolled4`, mm.
pub const ROLLED4_AREA_MM: f32 = 800.0;

/// `rolled4`: see the module docs.
pub const ROLLED4: [Placed; 4] = [
    // far, high, portrait, rolled like the real capture's worst camera
    Placed {
        azimuth_deg: 10.0,
        distance_mm: 4000.0,
        height_mm: 2300.0,
        aim_height_mm: 1000.0,
        roll_deg: 26.0,
        size: (1088, 1920),
        focal_px: 1700.0,
        dist: [-0.08, 0.05, 4e-4, -3e-4, 0.0],
    },
    // far, high in a corner, landscape, looking well down
    Placed {
        azimuth_deg: 100.0,
        distance_mm: 4200.0,
        height_mm: 3000.0,
        aim_height_mm: 800.0,
        roll_deg: -18.0,
        size: (1920, 1080),
        focal_px: 1450.0,
        dist: [-0.12, 0.09, -2e-4, 5e-4, -0.01],
    },
    // near, chest height, looking level, landscape, wide
    Placed {
        azimuth_deg: 195.0,
        distance_mm: 2400.0,
        height_mm: 1350.0,
        aim_height_mm: 1300.0,
        roll_deg: 14.0,
        size: (1280, 720),
        focal_px: 720.0,
        dist: [-0.2, 0.1, 1e-3, 0.0, -0.02],
    },
    // near, low, portrait, tipped the other way as far as anyone would
    Placed {
        azimuth_deg: 280.0,
        distance_mm: 2700.0,
        height_mm: 1600.0,
        aim_height_mm: 950.0,
        roll_deg: -30.0,
        size: (1080, 1920),
        focal_px: 1150.0,
        dist: [-0.05, 0.02, 0.0, 2e-4, 0.0],
    },
];

/// The cameras of a hand-placed rig, each jittered 2 cm in position and 1 degree in roll by `rng`.
pub fn placed_rig(cameras: &[Placed], rng: &mut impl Rng) -> Vec<RigCamera> {
    cameras
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let aim = DVec3::new(0.0, -c.aim_height_mm, 0.0);
            let rise = c.height_mm - c.aim_height_mm;
            let along = (c.distance_mm * c.distance_mm - rise * rise).max(0.0).sqrt();
            let az = c.azimuth_deg.to_radians();
            let jitter = DVec3::new(
                rng.gen_range(-20.0..20.0),
                rng.gen_range(-20.0..20.0),
                rng.gen_range(-20.0..20.0),
            );
            let centre = DVec3::new(along * az.cos(), -c.height_mm, along * az.sin()) + jitter;
            let roll = (c.roll_deg + rng.gen_range(-1.0..1.0)).to_radians();
            let r = look_at(centre, aim, roll);
            let (w, h) = (c.size.0 as f64, c.size.1 as f64);
            let k = [
                [c.focal_px, 0.0, w / 2.0 + 6.0],
                [0.0, c.focal_px * 1.002, h / 2.0 - 4.0],
                [0.0, 0.0, 1.0],
            ];
            RigCamera::hd(i, c.size, k, r, centre, c.dist)
        })
        .collect()
}
