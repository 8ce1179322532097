//! Rigs other than the dome: a ring of a few cameras around a small floor area, each at its own
//! distance, height, tilt and roll, drawn from the ranges of a [`RingSpec`].
//!
//! - `studio4`: four portrait cameras (1088 x 1920) like a small real capture;
//! - `webcam`: three VGA webcams (640 x 480) with wide lenses and strong distortion;
//! - `random`: rig randomisation for training, one rig per SEQUENCE drawn from the ranges real
//!   cameras are set up in by hand: portrait or landscape, wide to long lenses, 1.5 to 8 m away,
//!   0.5 to 3 m high, from eye level to 45 degrees down, rolled up to +-30 degrees ([`wide`]);
//! - `rolled4`: four hand-placed cameras, every one rolled 14 to 30 degrees ([`super::placed`]), a
//!   held-out test rig.
//!
//! # Geometry (world frame: -Y up, floor y = 0, mm)
//! Camera `i` of `n` sits at azimuth `a0 + 2 pi (i + u) / n`, `u` in [-0.2, 0.2], so the cameras
//! surround the area (never all on one side). It looks at an aim point at height `h_aim` on the
//! vertical axis (jittered 5 cm), from a distance `d` and a downward tilt `tilt`: its centre is
//! `d cos(tilt)` from the axis at height `h_aim + d sin(tilt)`. Roll turns the image about the
//! optical axis. Intrinsics: `fy = fx (1 +- 0.3 %)`, principal point within 1 % of the image
//! size of its centre, no skew; distortion OpenCV `k1, k2, p1, p2, k3` as the spec says.

use glam::DVec3;
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::data::synth::rig::camera::{look_at, RigCamera};

pub mod wide;

/// Which rig films the subjects (`rig` in a synth config, `[data.synth] rig`, `mvlift synth --rig`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum RigKind {
    /// The Panoptic-like dome ([`super::dome::hd_dome`], `dome` settings): one for the dataset.
    #[default]
    Dome,
    /// Four portrait cameras around a 0.5 m area: one rig for the dataset.
    #[value(name = "studio4")]
    Studio4,
    /// Three wide-angle VGA webcams: one rig for the dataset.
    Webcam,
    /// A new rig for every sequence, from wide ranges.
    Random,
    /// Four hand-placed, strongly rolled cameras: one rig for the dataset (`placed.rs`).
    #[value(name = "rolled4")]
    Rolled4,
}

impl RigKind {
    pub const ALL: [RigKind; 5] =
        [RigKind::Dome, RigKind::Studio4, RigKind::Webcam, RigKind::Random, RigKind::Rolled4];

    /// The name in configs and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            RigKind::Dome => "dome",
            RigKind::Studio4 => "studio4",
            RigKind::Webcam => "webcam",
            RigKind::Random => "random",
            RigKind::Rolled4 => "rolled4",
        }
    }

    /// For serde's `skip_serializing_if`: the dome is left out of a serialised config, so that
    /// dome datasets (manifest, cache key) stay what they were before there were other rigs.
    pub fn is_dome(&self) -> bool {
        *self == RigKind::Dome
    }

    /// The ranges of a ring rig; `None` for the dome and the hand-placed rigs.
    pub fn ring(self) -> Option<RingSpec> {
        match self {
            RigKind::Dome | RigKind::Rolled4 => None,
            RigKind::Studio4 => Some(RingSpec::STUDIO4),
            RigKind::Webcam => Some(RingSpec::WEBCAM),
            RigKind::Random => Some(RingSpec::RANDOM),
        }
    }
}

/// Ranges a ring rig is drawn from (mm, px, degrees). `(a, b)` pairs are uniform ranges.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RingSpec {
    /// Camera count of the rig's presets (`random`: the configured count is kept).
    pub cameras: Option<usize>,
    /// Image sizes `(width, height)` drawn from: once per rig, or per camera.
    pub sizes: &'static [(u32, u32)],
    pub size_per_camera: bool,
    pub focal_px: (f64, f64),
    /// Wide-range rigs ([`wide`]): the focal length over the image's longer side instead, so that
    /// a lens is wide or long whatever the resolution (0.5: 90 degrees across it).
    pub focal_per_side: Option<(f64, f64)>,
    /// Distance from the camera to the aim point.
    pub distance_mm: (f64, f64),
    /// Downward tilt of the optical axis.
    pub tilt_deg: (f64, f64),
    /// Roll about the optical axis, +- this.
    pub roll_deg: f64,
    /// Camera heights above the floor: when set, the rig is drawn by [`wide::wide_camera`]
    /// (distance, tilt and aim height redrawn until the height falls in this range).
    pub height_mm: Option<(f64, f64)>,
    pub aim_height_mm: (f64, f64),
    pub k1: (f64, f64),
    pub k2: (f64, f64),
    /// `k3`, `p1` and `p2`: +- these.
    pub k3: f64,
    pub p: f64,
    /// Floor radius the subject moves in (the config's `area_radius_mm` for this rig).
    pub area_radius_mm: f32,
}

impl RingSpec {
    pub const STUDIO4: RingSpec = RingSpec {
        cameras: Some(4),
        sizes: &[(1088, 1920)],
        size_per_camera: false,
        focal_px: (1600.0, 1800.0),
        focal_per_side: None,
        distance_mm: (2500.0, 4500.0),
        tilt_deg: (15.0, 30.0),
        roll_deg: 4.0,
        height_mm: None,
        aim_height_mm: (850.0, 1050.0),
        k1: (-0.1, 0.1),
        k2: (-0.1, 0.1),
        k3: 0.02,
        p: 1e-3,
        area_radius_mm: 1000.0,
    };

    pub const WEBCAM: RingSpec = RingSpec {
        cameras: Some(3),
        sizes: &[(640, 480)],
        size_per_camera: false,
        focal_px: (500.0, 600.0),
        focal_per_side: None,
        // a 480 px tall image at 550 px focal spans 1.3 m at 1.5 m: a standing person needs
        // about 2.6 m to be seen whole
        distance_mm: (2600.0, 3400.0),
        tilt_deg: (5.0, 20.0),
        roll_deg: 3.0,
        height_mm: None,
        aim_height_mm: (850.0, 1000.0),
        k1: (-0.35, -0.15),
        k2: (0.05, 0.2),
        k3: 0.05,
        p: 2e-3,
        area_radius_mm: 900.0,
    };

    /// Cameras as real ones are set up by hand (issue 22): per camera any of the image sizes in
    /// either orientation, a lens from wide to long (focal 0.5 to 1.9 times the image's longer
    /// side, lowered until the subject fits), 1.5 to 8 m from the aim point, 0.5 to 3 m high, 0 to
    /// 45 degrees down, rolled up to +-30 degrees; the aim point 0.5 to 1.3 m above the floor.
    pub const RANDOM: RingSpec = RingSpec {
        cameras: None,
        sizes: &[
            (640, 480),
            (480, 640),
            (1024, 768),
            (1280, 720),
            (720, 1280),
            (1920, 1080),
            (1080, 1920),
            (1088, 1920),
        ],
        size_per_camera: true,
        focal_px: (300.0, 3700.0),
        focal_per_side: Some((0.5, 1.9)),
        distance_mm: (1500.0, 8000.0),
        tilt_deg: (0.0, 45.0),
        roll_deg: 30.0,
        height_mm: Some((500.0, 3000.0)),
        aim_height_mm: (500.0, 1300.0),
        k1: (-0.3, 0.1),
        k2: (-0.1, 0.2),
        k3: 0.05,
        p: 1e-3,
        area_radius_mm: 700.0,
    };
}

/// A ring rig of `n` cameras (named `00_00`.., HD like the dome's so the loader's filters treat
/// them alike) drawn from `spec` with `area_mm` the area radius.
pub fn ring_rig(n: usize, spec: &RingSpec, area_mm: f64, rng: &mut impl Rng) -> Vec<RigCamera> {
    if spec.height_mm.is_some() {
        let az0 = rng.gen_range(0.0..std::f64::consts::TAU);
        return (0..n).map(|i| wide::wide_camera(i, n, az0, spec, area_mm, rng)).collect();
    }
    let pick = |rng: &mut dyn rand::RngCore| spec.sizes[rng.gen_range(0..spec.sizes.len())];
    let rig_size = pick(rng);
    let az0 = rng.gen_range(0.0..std::f64::consts::TAU);
    let span = |rng: &mut dyn rand::RngCore, (a, b): (f64, f64)| {
        if a < b {
            rng.gen_range(a..=b)
        } else {
            a
        }
    };
    (0..n)
        .map(|i| {
            let (w, h) = if spec.size_per_camera { pick(rng) } else { rig_size };
            let d = span(rng, spec.distance_mm);
            let tilt = span(rng, spec.tilt_deg).to_radians();
            let aim_h = span(rng, spec.aim_height_mm);
            let az = az0 + std::f64::consts::TAU * (i as f64 + rng.gen_range(-0.2..0.2)) / n as f64;
            // world: -Y up, so a height h is y = -h
            let aim = DVec3::new(rng.gen_range(-50.0..50.0), -aim_h, rng.gen_range(-50.0..50.0));
            let centre = aim
                + DVec3::new(d * tilt.cos() * az.cos(), -d * tilt.sin(), d * tilt.cos() * az.sin());
            let roll = rng.gen_range(-spec.roll_deg..=spec.roll_deg).to_radians();
            let r = look_at(centre, aim, roll);
            let f = span(rng, spec.focal_px);
            let k = intrinsics(f, w, h, rng);
            RigCamera::hd(i, (w, h), k, r, centre, spec.distortion(rng))
        })
        .collect()
}

/// `K` of a `w x h` camera of focal length `f`: `fy = fx (1 +- 0.3 %)`, the principal point within
/// 1 % of the image size of its centre, no skew.
pub(super) fn intrinsics(f: f64, w: u32, h: u32, rng: &mut impl Rng) -> [[f64; 3]; 3] {
    let fy = f * (1.0 + rng.gen_range(-0.003..0.003));
    let (wf, hf) = (w as f64, h as f64);
    [
        [f, 0.0, wf / 2.0 + rng.gen_range(-0.01..0.01) * wf],
        [0.0, fy, hf / 2.0 + rng.gen_range(-0.01..0.01) * hf],
        [0.0, 0.0, 1.0],
    ]
}

impl RingSpec {
    /// `[k1, k2, p1, p2, k3]` drawn from the spec's ranges.
    pub(super) fn distortion(&self, rng: &mut impl Rng) -> [f64; 5] {
        let span = |rng: &mut dyn rand::RngCore, (a, b): (f64, f64)| {
            if a < b {
                rng.gen_range(a..=b)
            } else {
                a
            }
        };
        [
            span(rng, self.k1),
            span(rng, self.k2),
            rng.gen_range(-self.p..=self.p),
            rng.gen_range(-self.p..=self.p),
            rng.gen_range(-self.k3..=self.k3),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn ring_cameras_sit_at_their_distance_and_tilt_and_see_the_aim_point() {
        for kind in [RigKind::Studio4, RigKind::Webcam, RigKind::Random] {
            let spec = kind.ring().unwrap();
            let mut rng = rand::rngs::StdRng::seed_from_u64(3);
            for c in ring_rig(6, &spec, spec.area_radius_mm as f64, &mut rng) {
                let aim =
                    DVec3::new(0.0, -0.5 * (spec.aim_height_mm.0 + spec.aim_height_mm.1), 0.0);
                let (u, z) = c.project(aim).expect("aim point visible");
                assert!(c.in_image(u), "{kind:?} {} {u:?}", c.name);
                assert!(
                    z > spec.distance_mm.0 - 300.0 && z < spec.distance_mm.1 + 300.0,
                    "{kind:?} depth {z}"
                );
                // image down is world +y, so a downward tilt is a positive y of the axis
                let down = c.axis().y.asin().to_degrees();
                assert!(
                    down > spec.tilt_deg.0 - 3.0 && down < spec.tilt_deg.1 + 3.0,
                    "{kind:?} tilt {down}"
                );
                let cam = c.to_camera();
                cam.validate(std::path::Path::new("synthetic"), "camera").unwrap();
            }
        }
        assert_eq!(serde_json::to_string(&RigKind::Studio4).unwrap(), "\"studio4\"");
        assert!(wide::fitting_focal(640, 480, 2000.0, 700.0, 900.0, 0.0) < 500.0);
        // a rolled camera fits a taller box across its width: a lower focal length
        assert!(
            wide::fitting_focal(1080, 1920, 4000.0, 700.0, 900.0, 0.5)
                < wide::fitting_focal(1080, 1920, 4000.0, 700.0, 900.0, 0.0)
        );
    }
}
