//! The camera dome, as plain numbers: 31 HD cameras (1920 x 1080) on a sphere, aimed at the
//! middle of the capture volume, with Panoptic-like intrinsics and lens distortion; and the few
//! VGA cameras its calibration also lists.
//!
//! # Geometry (world frame: -Y up, floor y = 0, mm)
//! The sphere (radius about 3.2 m) is centred 1 m above the floor on the vertical axis; camera
//! `i` of `n` sits at height `1.0 + 2.2 (i + 0.5) / n` m (so heights span 1.0 to 3.2 m), at
//! azimuth `i * golden angle` (an even spread with no two cameras stacked), each position jittered
//! a few centimetres. Each camera looks at a point within 10 cm of `(0, -1000, 0)` with a roll of
//! at most 2 degrees, so image "down" is world +y as in Panoptic.

use glam::DVec3;
use rand::Rng;

use crate::data::synth::rig::camera::{look_at, one_to_one_radius, RigCamera};

/// Dome parameters (mm, px); the defaults are the numbers.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DomeConfig {
    pub radius_mm: f64,
    pub centre_height_mm: f64,
    pub min_height_mm: f64,
    pub max_height_mm: f64,
    pub aim_height_mm: f64,
    pub focal_min_px: f64,
    pub focal_max_px: f64,
}

impl Default for DomeConfig {
    fn default() -> Self {
        DomeConfig {
            radius_mm: 3200.0,
            centre_height_mm: 1000.0,
            min_height_mm: 1000.0,
            max_height_mm: 3200.0,
            aim_height_mm: 1000.0,
            focal_min_px: 1400.0,
            focal_max_px: 1650.0,
        }
    }
}

/// The HD dome of `n` cameras (at most 31, named `00_00`..), drawn from `rng`.
pub fn hd_dome(n: usize, cfg: &DomeConfig, rng: &mut impl Rng) -> Vec<RigCamera> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let az0 = rng.gen_range(0.0..std::f64::consts::TAU);
    (0..n)
        .map(|i| {
            // heights spread evenly over [min, max], jittered a little inside the band
            let span = cfg.max_height_mm - cfg.min_height_mm;
            let h = (cfg.min_height_mm + span * (i as f64 + rng.gen_range(0.3..0.7)) / n as f64)
                .clamp(cfg.min_height_mm, cfg.max_height_mm);
            let radius = cfg.radius_mm + rng.gen_range(-40.0..40.0);
            let dy = (h - cfg.centre_height_mm).clamp(-radius, radius);
            let horiz = (radius * radius - dy * dy).max(0.0).sqrt();
            let az = az0 + golden * i as f64 + rng.gen_range(-0.03..0.03);
            // world: -Y up, so a height h is y = -h
            let centre = DVec3::new(horiz * az.cos(), -h, horiz * az.sin());
            let aim = DVec3::new(
                rng.gen_range(-100.0..100.0),
                -cfg.aim_height_mm + rng.gen_range(-100.0..100.0),
                rng.gen_range(-100.0..100.0),
            );
            let roll = rng.gen_range(-2.0f64..2.0).to_radians();
            let r = look_at(centre, aim, roll);
            let t = -(r * centre);
            let f = rng.gen_range(cfg.focal_min_px..=cfg.focal_max_px);
            let fy = f * (1.0 + rng.gen_range(-0.003..0.003));
            let skew = rng.gen_range(0.5..1.5) * if rng.gen::<bool>() { 1.0 } else { -1.0 };
            let (w, hgt) = (1920.0, 1080.0);
            let k = [
                [f, skew, w / 2.0 + rng.gen_range(-15.0..15.0)],
                [0.0, fy, hgt / 2.0 + rng.gen_range(-12.0..12.0)],
                [0.0, 0.0, 1.0],
            ];
            let dist = [
                rng.gen_range(-0.29..-0.22),
                0.19 + rng.gen_range(-0.03..0.03),
                rng.gen_range(-2e-4..2e-4),
                rng.gen_range(-2e-4..2e-4),
                rng.gen_range(-0.06..0.06),
            ];
            let rows = r.transpose().to_cols_array_2d();
            RigCamera {
                name: format!("00_{i:02}"),
                kind: "hd",
                panel: 0,
                node: i as u32,
                width: 1920,
                height: 1080,
                k,
                r: rows,
                t: t.to_array(),
                dist,
                r_max: one_to_one_radius(&k, &dist, w, hgt),
            }
        })
        .collect()
}

/// A few VGA cameras (640 x 480, panels 1.., node 1) for the calibration file only, so that a
/// loader's `cameras = "hd"` filter has something to filter; no detections are written for them.
pub fn vga_cameras(n: usize, cfg: &DomeConfig, rng: &mut impl Rng) -> Vec<RigCamera> {
    (0..n)
        .map(|i| {
            let az = rng.gen_range(0.0..std::f64::consts::TAU);
            let h = rng.gen_range(cfg.min_height_mm..=cfg.max_height_mm);
            let dy = h - cfg.centre_height_mm;
            let horiz = (cfg.radius_mm.powi(2) - dy * dy).max(0.0).sqrt();
            let centre = DVec3::new(horiz * az.cos(), -h, horiz * az.sin());
            let r = look_at(centre, DVec3::new(0.0, -cfg.aim_height_mm, 0.0), 0.0);
            let t = -(r * centre);
            let k = [[745.0, 0.0, 320.0], [0.0, 745.0, 240.0], [0.0, 0.0, 1.0]];
            let dist = [-0.32, 0.12, 0.0, 0.0, 0.0];
            RigCamera {
                name: format!("{:02}_01", i + 1),
                kind: "vga",
                panel: i as u32 + 1,
                node: 1,
                width: 640,
                height: 480,
                k,
                r: r.transpose().to_cols_array_2d(),
                t: t.to_array(),
                dist,
                r_max: one_to_one_radius(&k, &dist, 640.0, 480.0),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DMat3;
    use rand::SeedableRng;

    #[test]
    fn projection_of_the_aim_point_lands_near_the_image_centre() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(4);
        let cams = hd_dome(31, &DomeConfig::default(), &mut rng);
        for c in &cams {
            let (u, z) = c.project(DVec3::new(0.0, -1000.0, 0.0)).expect("centre visible");
            assert!((u.x - 960.0).abs() < 120.0 && (u.y - 540.0).abs() < 120.0, "{} {u:?}", c.name);
            assert!(z > 3000.0 && z < 3400.0, "{z}");
            // R is a rotation
            let r = c.rot();
            assert!((r * r.transpose() - DMat3::IDENTITY)
                .to_cols_array()
                .iter()
                .all(|v| v.abs() < 1e-12));
            assert!((r.determinant() - 1.0).abs() < 1e-12);
            // image down is world down (+y): a point below the centre projects lower
            let (u2, _) = c.project(DVec3::new(0.0, -500.0, 0.0)).unwrap();
            assert!(u2.y > u.y + 100.0);
            assert!(c.r_max > 0.7, "{} r_max {}", c.name, c.r_max);
            // mvlift's own camera type projects (with distortion) to the same pixel
            let cam = c.to_camera();
            cam.validate(std::path::Path::new("synthetic"), "camera").unwrap();
            let x = DVec3::new(230.0, -1350.0, -410.0);
            let (u, _) = c.project(x).unwrap();
            let v = cam.project(x.as_vec3()).unwrap();
            assert!((u.as_vec2() - v).length() < 1e-2, "{} {u:?} vs {v:?}", c.name);
        }
    }
}
