//! The camera dome, as plain numbers: 31 HD cameras (1920 x 1080) on a sphere, aimed at the
//! middle of the capture volume, with Panoptic-like intrinsics and lens distortion.
//!
//! # Geometry (world frame: -Y up, floor y = 0, mm)
//! The sphere (radius about 3.2 m) is centred 1 m above the floor on the vertical axis; camera
//! `i` of `n` sits at height `1.0 + 2.2 (i + 0.5) / n` m (so heights span 1.0 to 3.2 m), at
//! azimuth `i * golden angle` (an even spread with no two cameras stacked), each position jittered
//! a few centimetres. Each camera looks at a point within 10 cm of `(0, -1000, 0)` with a roll of
//! at most 2 degrees, so image "down" is world +y as in Panoptic.
//!
//! # Camera model
//! `x_cam = R X + t`, `(x', y') = distort(x/z, y/z)` with OpenCV's `k1, k2, p1, p2, k3`, and
//! `u = K (x', y', 1)`, `K = [[fx, s, cx], [0, fy, cy], [0, 0, 1]]`. Computed in f64 so that the
//! written pixels carry no rounding beyond the file's three decimals.

use glam::{DMat3, DVec2, DVec3};
use rand::Rng;

/// One calibrated camera.
///
/// # Shapes
/// - `k`:    (3, 3) intrinsics, rows
/// - `r`:    (3, 3) world -> camera rotation, rows
/// - `t`:    (3,)   translation, mm
/// - `dist`: (5,)   `[k1, k2, p1, p2, k3]`
#[derive(Debug, Clone, PartialEq)]
pub struct RigCamera {
    pub name: String,
    pub kind: &'static str,
    pub panel: u32,
    pub node: u32,
    pub width: u32,
    pub height: u32,
    pub k: [[f64; 3]; 3],
    pub r: [[f64; 3]; 3],
    pub t: [f64; 3],
    pub dist: [f64; 5],
    /// Largest normalised radius `|(x/z, y/z)|` for which the distortion is still one-to-one and
    /// that can reach the image: beyond it a point is out of view, whatever pixel the polynomial
    /// would fold it back onto.
    pub r_max: f64,
}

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

impl RigCamera {
    /// HD camera `i` (named `00_<i>` like the dome's, so the loader's filters treat it alike) of
    /// a `width x height` image at `centre` with world -> camera rotation `r`, intrinsics `k`
    /// and distortion `dist`.
    pub fn hd(
        i: usize,
        (width, height): (u32, u32),
        k: [[f64; 3]; 3],
        r: DMat3,
        centre: DVec3,
        dist: [f64; 5],
    ) -> RigCamera {
        RigCamera {
            name: format!("00_{i:02}"),
            kind: "hd",
            panel: 0,
            node: i as u32,
            width,
            height,
            k,
            r: r.transpose().to_cols_array_2d(),
            t: (-(r * centre)).to_array(),
            dist,
            r_max: one_to_one_radius(&k, &dist, width as f64, height as f64),
        }
    }

    fn rot(&self) -> DMat3 {
        DMat3::from_cols_array_2d(&self.r).transpose()
    }

    /// Camera centre in the world, mm: `C = -R^T t`.
    pub fn centre(&self) -> DVec3 {
        -(self.rot().transpose() * DVec3::from_array(self.t))
    }

    /// Optical axis (camera +z) in the world.
    pub fn axis(&self) -> DVec3 {
        DVec3::from_array(self.r[2])
    }

    /// World point to camera coordinates, mm.
    pub fn world_to_camera(&self, x: DVec3) -> DVec3 {
        self.rot() * x + DVec3::from_array(self.t)
    }

    /// OpenCV distortion of a normalised image point.
    pub fn distort(&self, p: DVec2) -> DVec2 {
        let [k1, k2, p1, p2, k3] = self.dist;
        let r2 = p.length_squared();
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        DVec2::new(
            p.x * radial + 2.0 * p1 * p.x * p.y + p2 * (r2 + 2.0 * p.x * p.x),
            p.y * radial + p1 * (r2 + 2.0 * p.y * p.y) + 2.0 * p2 * p.x * p.y,
        )
    }

    /// Normalised (distorted) point to pixels through `K`.
    pub fn to_pixels(&self, p: DVec2) -> DVec2 {
        let k = &self.k;
        DVec2::new(k[0][0] * p.x + k[0][1] * p.y + k[0][2], k[1][1] * p.y + k[1][2])
    }

    /// Projects a world point to distorted pixels with its depth (camera z, mm), or `None` when
    /// it is behind the camera (closer than 10 cm) or outside the lens's one-to-one range.
    pub fn project(&self, x: DVec3) -> Option<(DVec2, f64)> {
        let c = self.world_to_camera(x);
        if c.z < 100.0 {
            return None;
        }
        let n = DVec2::new(c.x / c.z, c.y / c.z);
        if n.length() > self.r_max {
            return None;
        }
        Some((self.to_pixels(self.distort(n)), c.z))
    }

    /// True when a pixel lies inside the image.
    pub fn in_image(&self, u: DVec2) -> bool {
        u.x >= 0.0 && u.y >= 0.0 && u.x < self.width as f64 && u.y < self.height as f64
    }

    /// The same camera as mvlift's loader type ([`crate::camera::Camera`], f32, mm), for
    /// triangulating or checking synthetic data without a round trip through the files.
    pub fn to_camera(&self) -> crate::camera::Camera {
        let f = |m: &[[f64; 3]; 3]| m.map(|row| row.map(|v| v as f32));
        crate::camera::Camera::from_rows(
            self.name.clone(),
            f(&self.k),
            f(&self.r),
            self.t.map(|v| v as f32),
            self.dist.map(|v| v as f32),
            [self.width, self.height],
        )
    }

    /// Pixels per mm of a body at depth `z` (mean focal length over z).
    pub fn px_per_mm(&self, z: f64) -> f64 {
        0.5 * (self.k[0][0] + self.k[1][1]) / z
    }
}

/// The radius where the radial polynomial stops growing (`d(r f(r))/dr` falls to 0.2), capped at
/// 1.6 times the normalised radius of the image corners.
pub(super) fn one_to_one_radius(
    k: &[[f64; 3]; 3],
    dist: &[f64; 5],
    width: f64,
    height: f64,
) -> f64 {
    let cx = k[0][2].max(width - k[0][2]) / k[0][0];
    let cy = k[1][2].max(height - k[1][2]) / k[1][1];
    let corner = (cx * cx + cy * cy).sqrt();
    let cap = 1.6 * corner;
    let [k1, k2, _, _, k3] = *dist;
    let mut r = 0.0;
    while r < cap {
        let r2 = r * r;
        let slope = 1.0 + 3.0 * k1 * r2 + 5.0 * k2 * r2 * r2 + 7.0 * k3 * r2 * r2 * r2;
        if slope < 0.2 {
            break;
        }
        r += 0.005;
    }
    r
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

/// World -> camera rotation of a camera at `eye` looking at `target`, image down = world +y
/// (Panoptic's "down"), turned by `roll` about the optical axis.
pub(super) fn look_at(eye: DVec3, target: DVec3, roll: f64) -> DMat3 {
    let z = (target - eye).normalize();
    let down = DVec3::Y;
    // right-handed camera: x = y cross z, with y as close to "down" as possible
    let x = down.cross(z).normalize();
    let y = z.cross(x);
    let (s, c) = roll.sin_cos();
    let (x, y) = (x * c + y * s, y * c - x * s);
    // rows of R are the camera axes in world coordinates
    DMat3::from_cols(x, y, z).transpose()
}

#[cfg(test)]
mod tests {
    use super::*;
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
