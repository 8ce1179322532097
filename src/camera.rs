//! A calibrated camera: `x_cam = R X_world + t`, pixels `u = K (x/z, y/z, 1)`, with OpenCV lens
//! distortion `[k1, k2, p1, p2, k3]` applied to the normalised coordinates before `K`, or (for
//! [`Lens::Fisheye`], pose2sim / anipose `fisheye = true`) OpenCV's fisheye model with
//! `dist = [k1, k2, k3, k4, 0]` (see `crate::fisheye`).
//!
//! Distortion (OpenCV), on normalised coordinates `(x, y)` with `r^2 = x^2 + y^2`:
//! ```text
//! radial = 1 + k1 r^2 + k2 r^4 + k3 r^6
//! x_d = x radial + 2 p1 x y + p2 (r^2 + 2 x^2)
//! y_d = y radial + p1 (r^2 + 2 y^2) + 2 p2 x y
//! ```
//! Undistortion inverts this with Newton's method in f64 (the fixed-point iteration OpenCV uses
//! converges slowly at the image corners for `k1` near -0.3, as Panoptic's lenses have).
//!
//! mvlift removes distortion from 2D detections once at load, so everything downstream uses the
//! pinhole model (`project_pinhole`).

use glam::{DVec2, Mat3, Vec2, Vec3};
use serde::{Deserialize, Serialize};
use std::path::Path;

use crate::error::{Error, Result};
use crate::fisheye::{distort_fisheye, undistort_fisheye};

/// Depth (mm) below which a point is treated as at or behind the camera and not projected.
pub const MIN_DEPTH_MM: f32 = 1e-3;

/// Which OpenCV lens model `Camera::dist` belongs to.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Lens {
    /// Radial-tangential (`cv::projectPoints`): `dist = [k1, k2, p1, p2, k3]`.
    #[default]
    Standard,
    /// Fisheye (`cv::fisheye::projectPoints`): `dist = [k1, k2, k3, k4, 0]`.
    Fisheye,
}

/// What a calibration format calls `K`, `R`, `t` and the distortion, for errors.
#[derive(Debug, Clone, Copy)]
pub struct KeyNames {
    pub k: &'static str,
    pub r: &'static str,
    pub t: &'static str,
    pub dist: &'static str,
}

impl KeyNames {
    /// Panoptic's `calibration_<seq>.json`.
    pub const PANOPTIC: KeyNames = KeyNames { k: "K", r: "R", t: "t", dist: "distCoef" };
    /// pose2sim / anipose TOML (`rotation` is a Rodrigues vector turned into `R`).
    pub const POSE2SIM: KeyNames =
        KeyNames { k: "matrix", r: "rotation", t: "translation", dist: "distortions" };
}

/// A pinhole camera with OpenCV distortion. Matrices are glam (column-major storage); use
/// [`Camera::from_rows`] and the `*_rows` accessors to talk in row-major terms.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Camera {
    /// Panoptic name, e.g. `"00_03"` (panel 0, node 3).
    pub name: String,
    /// Intrinsics, (3, 3); skew allowed.
    pub k: Mat3,
    /// World -> camera rotation, (3, 3).
    pub r: Mat3,
    /// World -> camera translation, mm, (3).
    pub t: Vec3,
    /// OpenCV distortion `[k1, k2, p1, p2, k3]`.
    pub dist: [f32; 5],
    /// Image size in pixels `[width, height]`.
    pub resolution: [u32; 2],
    /// The lens model of `dist`; files written before fisheye support read as `Standard`.
    #[serde(default)]
    pub lens: Lens,
}

impl Camera {
    /// Builds a camera from row-major `K` and `R` (the way calibration files and papers write
    /// them), `t` in mm.
    pub fn from_rows(
        name: impl Into<String>,
        k: [[f32; 3]; 3],
        r: [[f32; 3]; 3],
        t: [f32; 3],
        dist: [f32; 5],
        resolution: [u32; 2],
    ) -> Self {
        Camera {
            name: name.into(),
            k: mat_from_rows(k),
            r: mat_from_rows(r),
            t: Vec3::from(t),
            dist,
            resolution,
            lens: Lens::Standard,
        }
    }

    /// The same camera with the fisheye model: `dist` is then `[k1, k2, k3, k4, 0]`.
    pub fn with_fisheye(mut self) -> Self {
        self.lens = Lens::Fisheye;
        self
    }

    /// `K` row-major, (9).
    pub fn k_rows(&self) -> [f32; 9] {
        rows_of(&self.k)
    }

    /// `R` row-major, (9).
    pub fn r_rows(&self) -> [f32; 9] {
        rows_of(&self.r)
    }

    /// Whether projection differs from the pinhole model: any non-zero coefficient, or a fisheye
    /// lens (whose `theta = atan(r)` bends rays even with all `k` zero).
    pub fn has_distortion(&self) -> bool {
        self.lens == Lens::Fisheye || self.dist.iter().any(|&d| d != 0.0)
    }

    /// Lens distortion of normalised coordinates in this camera's model.
    pub fn distort(&self, n: DVec2) -> DVec2 {
        match self.lens {
            Lens::Standard => distort_normalized(n, &self.dist),
            Lens::Fisheye => distort_fisheye(n, &self.fisheye_k()),
        }
    }

    /// Inverse of [`Camera::distort`]; `None` where it does not converge.
    pub fn undistort(&self, nd: DVec2) -> Option<DVec2> {
        match self.lens {
            Lens::Standard => undistort_normalized(nd, &self.dist),
            Lens::Fisheye => undistort_fisheye(nd, &self.fisheye_k()),
        }
    }

    /// `[k1, k2, k3, k4]` of a fisheye lens, f64.
    fn fisheye_k(&self) -> [f64; 4] {
        [self.dist[0], self.dist[1], self.dist[2], self.dist[3]].map(|d| d as f64)
    }

    /// Checks the calibration: every value finite, `R` orthonormal with determinant +1 (to 1e-3,
    /// loose enough for calibration files printed with 6 digits), `K` invertible with positive
    /// focal lengths. `path` and `field` (e.g. `cameras[3]`) name where the camera came from.
    pub fn validate(&self, path: &Path, field: &str) -> Result<()> {
        self.validate_as(path, field, &KeyNames::PANOPTIC)
    }

    /// [`Camera::validate`] with the errors naming `K`, `R`, `t` and the distortion by the keys of
    /// the file they came from (`keys`).
    pub fn validate_as(&self, path: &Path, field: &str, keys: &KeyNames) -> Result<()> {
        let all = self
            .k_rows()
            .into_iter()
            .chain(self.r_rows())
            .chain(self.t.to_array())
            .chain(self.dist);
        if all.clone().any(|v| !v.is_finite()) {
            let which = if self.k_rows().iter().any(|v| !v.is_finite()) {
                keys.k
            } else if self.r_rows().iter().any(|v| !v.is_finite()) {
                keys.r
            } else if self.t.to_array().iter().any(|v| !v.is_finite()) {
                keys.t
            } else {
                keys.dist
            };
            return Err(Error::data(
                path,
                format!("{field}.{which}"),
                "non-finite value (NaN or infinity)",
            ));
        }
        let rtr = self.r.transpose() * self.r;
        let off = (rtr - Mat3::IDENTITY).to_cols_array().iter().fold(0.0f32, |m, v| m.max(v.abs()));
        if off > 1e-3 {
            return Err(Error::data(
                path,
                format!("{field}.{}", keys.r),
                format!("not orthonormal: max |R^T R - I| = {off:.3e} (expected < 1e-3)"),
            ));
        }
        let det_r = self.r.determinant();
        if (det_r - 1.0).abs() > 1e-3 {
            return Err(Error::data(
                path,
                format!("{field}.{}", keys.r),
                format!("determinant is {det_r:.4}, expected +1 (a rotation, not a reflection)"),
            ));
        }
        let det_k = self.k.determinant();
        let (fx, fy) = (self.k.x_axis.x, self.k.y_axis.y);
        if det_k.is_nan() || det_k.abs() <= 1e-6 || fx <= 0.0 || fy <= 0.0 {
            return Err(Error::data(
                path,
                format!("{field}.{}", keys.k),
                format!("not an invertible intrinsic matrix (det {det_k:.3e}, fx {fx}, fy {fy}); expected fx, fy > 0"),
            ));
        }
        let k_row3 = [self.k.x_axis.z, self.k.y_axis.z, self.k.z_axis.z];
        if k_row3[0].abs() > 1e-6 || k_row3[1].abs() > 1e-6 || (k_row3[2] - 1.0).abs() > 1e-6 {
            return Err(Error::data(
                path,
                format!("{field}.{}", keys.k),
                format!("last row is {k_row3:?}, expected [0, 0, 1]"),
            ));
        }
        Ok(())
    }

    /// World point (mm) to camera coordinates (mm): `R X + t`.
    pub fn world_to_camera(&self, x: Vec3) -> Vec3 {
        self.r * x + self.t
    }

    /// Camera centre in world coordinates: `-R^T t`.
    pub fn center(&self) -> Vec3 {
        -(self.r.transpose() * self.t)
    }

    /// Pinhole projection of a world point, pixels; `None` at or behind the camera.
    pub fn project_pinhole(&self, x: Vec3) -> Option<Vec2> {
        let c = self.world_to_camera(x);
        if c.z <= MIN_DEPTH_MM {
            return None;
        }
        Some(self.normalized_to_pixel(Vec2::new(c.x / c.z, c.y / c.z)))
    }

    /// Projection with lens distortion (what a detector sees in the raw image), pixels.
    pub fn project(&self, x: Vec3) -> Option<Vec2> {
        let c = self.world_to_camera(x);
        if c.z <= MIN_DEPTH_MM {
            return None;
        }
        let n = self.distort(DVec2::new((c.x / c.z) as f64, (c.y / c.z) as f64));
        Some(self.normalized_to_pixel(n.as_vec2()))
    }

    /// `K (n, 1)`, dropping the homogeneous 1.
    pub fn normalized_to_pixel(&self, n: Vec2) -> Vec2 {
        let p = self.k * n.extend(1.0);
        Vec2::new(p.x, p.y)
    }

    /// `K^-1 (p, 1)` as normalised coordinates (computed in f64 for accuracy).
    pub fn pixel_to_normalized(&self, p: Vec2) -> DVec2 {
        let k = self.k.as_dmat3();
        let kinv = k.inverse();
        let n = kinv * glam::DVec3::new(p.x as f64, p.y as f64, 1.0);
        DVec2::new(n.x / n.z, n.y / n.z)
    }

    /// Applies lens distortion to a pinhole pixel position (pixels in, pixels out).
    pub fn distort_pixel(&self, p: Vec2) -> Vec2 {
        let n = self.pixel_to_normalized(p);
        let d = self.distort(n);
        self.normalized_to_pixel(d.as_vec2())
    }

    /// Removes lens distortion from a raw detector pixel: the pinhole pixel that distorts to
    /// `p`. `None` if Newton's method does not converge (far outside the lens' valid field).
    pub fn undistort_pixel(&self, p: Vec2) -> Option<Vec2> {
        if !self.has_distortion() {
            return Some(p);
        }
        let nd = self.pixel_to_normalized(p);
        let n = self.undistort(nd)?;
        Some(self.normalized_to_pixel(n.as_vec2()))
    }
}

/// OpenCV distortion of normalised coordinates (see the module docs).
pub fn distort_normalized(n: DVec2, dist: &[f32; 5]) -> DVec2 {
    let [k1, k2, p1, p2, k3] = dist.map(|d| d as f64);
    let (x, y) = (n.x, n.y);
    let r2 = x * x + y * y;
    let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
    DVec2::new(
        x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
        y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
    )
}

/// Inverse of [`distort_normalized`] by Newton's method on the 2 x 2 Jacobian, started at the
/// distorted point. Converges to 1e-12 in a handful of steps inside the image.
pub fn undistort_normalized(nd: DVec2, dist: &[f32; 5]) -> Option<DVec2> {
    let [k1, k2, p1, p2, k3] = dist.map(|d| d as f64);
    let mut n = nd;
    for _ in 0..30 {
        let (x, y) = (n.x, n.y);
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        // d radial / d(r2)
        let dradial = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2);
        let f = distort_normalized(n, dist) - nd;
        if f.length() < 1e-12 {
            return Some(n);
        }
        // Jacobian of distort at (x, y)
        let j00 = radial + 2.0 * x * x * dradial + 2.0 * p1 * y + 6.0 * p2 * x;
        let j01 = 2.0 * x * y * dradial + 2.0 * p1 * x + 2.0 * p2 * y;
        let j10 = 2.0 * x * y * dradial + 2.0 * p1 * x + 2.0 * p2 * y;
        let j11 = radial + 2.0 * y * y * dradial + 6.0 * p1 * y + 2.0 * p2 * x;
        let det = j00 * j11 - j01 * j10;
        if det.is_nan() || det.abs() <= 1e-12 {
            return None;
        }
        let step = DVec2::new((j11 * f.x - j01 * f.y) / det, (-j10 * f.x + j00 * f.y) / det);
        n -= step;
        if !n.is_finite() {
            return None;
        }
    }
    // Accept a slow final approach if the residual is already negligible (1e-9 normalised is
    // about 1e-6 px).
    (distort_normalized(n, dist) - nd).length().lt(&1e-9).then_some(n)
}

/// glam matrix from row-major rows.
pub fn mat_from_rows(m: [[f32; 3]; 3]) -> Mat3 {
    Mat3::from_cols_array(&[
        m[0][0], m[1][0], m[2][0], //
        m[0][1], m[1][1], m[2][1], //
        m[0][2], m[1][2], m[2][2],
    ])
}

/// Row-major entries of a glam matrix, (9).
pub fn rows_of(m: &Mat3) -> [f32; 9] {
    m.transpose().to_cols_array()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn test_camera() -> Camera {
        // A Panoptic-like HD camera: f ~ 1400 px, 1 px skew, strong barrel distortion.
        Camera::from_rows(
            "00_03",
            [[1400.0, 1.0, 950.0], [0.0, 1395.0, 545.0], [0.0, 0.0, 1.0]],
            [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            [10.0, -20.0, 3000.0],
            [-0.27, 0.19, 1e-4, -2e-4, 0.06],
            [1920, 1080],
        )
    }

    #[test]
    fn pinhole_projection_matches_hand_computation() {
        let cam = test_camera();
        // X = (100, 200, 0) -> cam (110, 180, 3000) -> n = (0.0366667, 0.06)
        // u = 1400 * 0.0366667 + 1 * 0.06 + 950 = 1001.39333; v = 1395 * 0.06 + 545 = 628.7
        let p = cam.project_pinhole(Vec3::new(100.0, 200.0, 0.0)).unwrap();
        assert!((p.x - 1_001.393_3).abs() < 1e-3, "{p}");
        assert!((p.y - 628.7).abs() < 1e-3, "{p}");
        assert!(cam.project_pinhole(Vec3::new(0.0, 0.0, -3000.0)).is_none());
    }

    #[test]
    fn distorted_projection_matches_hand_computation() {
        let cam = test_camera();
        // n = (0.0366667, 0.06), r2 = 0.00494444
        // radial = 1 - 0.27 r2 + 0.19 r2^2 + 0.06 r2^3 = 0.998669644
        // xd = x radial + 2 p1 x y + p2 (r2 + 2x^2) = 0.0366179 + 4.4e-7 - 1.5266e-6 = 0.0366168
        // yd = y radial + p1 (r2 + 2y^2) + 2 p2 x y = 0.0599202 + 1.2144e-6 - 8.8e-7 = 0.0599205
        let p = cam.project(Vec3::new(100.0, 200.0, 0.0)).unwrap();
        let (xd, yd) = (0.036_616_8_f32, 0.059_920_5_f32);
        let u = 1400.0 * xd + yd + 950.0;
        let v = 1395.0 * yd + 545.0;
        assert!((p.x - u).abs() < 2e-3, "{p} vs ({u}, {v})");
        assert!((p.y - v).abs() < 2e-3, "{p} vs ({u}, {v})");
    }

    #[test]
    fn undistort_inverts_distort_over_the_image() {
        let cam = test_camera();
        // a grid over the whole image, corners included
        for i in 0..=12 {
            for j in 0..=8 {
                let p = Vec2::new(i as f32 * 160.0, j as f32 * 135.0);
                let d = cam.distort_pixel(p);
                let u = cam.undistort_pixel(d).expect("converges inside the image");
                // f32 pixel arithmetic around 1e3 has ~1e-4 resolution
                assert!((u - p).length() < 2e-3, "{p} -> {d} -> {u}");
            }
        }
    }

    #[test]
    fn fisheye_camera_projects_and_undistorts_with_the_fisheye_model() {
        // X = (900, 1200, 3000) -> n = (0.3, 0.4); the fisheye model gives (0.277030, 0.369373)
        // (hand computation in `fisheye::tests`), so u = 1000 * 0.277030 + 960, v = 1000 * 0.369373 + 540
        let k = [[1000.0, 0.0, 960.0], [0.0, 1000.0, 540.0], [0.0, 0.0, 1.0]];
        let id = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        let cam = Camera::from_rows(
            "fe",
            k,
            id,
            [0.0; 3],
            [-0.02, 0.003, -0.0004, 0.00002, 0.0],
            [1920, 1080],
        )
        .with_fisheye();
        let p = cam.project(Vec3::new(900.0, 1200.0, 3000.0)).unwrap();
        assert!((p.x - 1_237.03).abs() < 2e-3 && (p.y - 909.373).abs() < 2e-3, "{p}");
        let u = cam.undistort_pixel(p).unwrap();
        assert!((u - Vec2::new(1260.0, 940.0)).length() < 2e-3, "{u}");
        // all-zero coefficients still bend rays (theta = atan r): not skipped as "no distortion"
        let zero = Camera { dist: [0.0; 5], ..cam };
        assert!(zero.has_distortion());
        assert!(
            (zero.undistort_pixel(Vec2::new(1960.0, 540.0)).unwrap().x
                - (960.0 + 1000.0 * 1.0f32.tan()))
            .abs()
                < 1e-2
        );
    }

    #[test]
    fn center_is_minus_rt_t() {
        let ang = 0.3f32;
        let r = [[ang.cos(), 0.0, ang.sin()], [0.0, 1.0, 0.0], [-ang.sin(), 0.0, ang.cos()]];
        let cam = Camera::from_rows(
            "c",
            [[1000.0, 0.0, 500.0], [0.0, 1000.0, 500.0], [0.0, 0.0, 1.0]],
            r,
            [1.0, 2.0, 3.0],
            [0.0; 5],
            [1000, 1000],
        );
        let c = cam.center();
        assert!(cam.world_to_camera(c).length() < 1e-5);
        assert_eq!(cam.k_rows(), [1000.0, 0.0, 500.0, 0.0, 1000.0, 500.0, 0.0, 0.0, 1.0]);
        assert_eq!(cam.r_rows()[2], ang.sin());
    }

    #[test]
    fn validation_names_the_field() {
        let p = Path::new("calib.json");
        assert!(test_camera().validate(p, "cameras[0]").is_ok());

        let mut bad = test_camera();
        bad.k = Mat3::ZERO;
        let e = bad.validate(p, "cameras[2]").unwrap_err().to_string();
        assert!(e.contains("calib.json") && e.contains("cameras[2].K"), "{e}");

        let mut bad = test_camera();
        bad.r.x_axis.x = 2.0;
        let e = bad.validate(p, "cameras[1]").unwrap_err().to_string();
        assert!(e.contains("cameras[1].R") && e.contains("orthonormal"), "{e}");

        let mut bad = test_camera();
        bad.r = -Mat3::IDENTITY;
        let e = bad.validate(p, "cameras[1]").unwrap_err().to_string();
        assert!(e.contains("determinant"), "{e}");

        let mut bad = test_camera();
        bad.t.y = f32::NAN;
        let e = bad.validate(p, "cameras[4]").unwrap_err().to_string();
        assert!(e.contains("cameras[4].t") && e.contains("non-finite"), "{e}");

        let mut bad = test_camera();
        bad.dist[1] = f32::INFINITY;
        let e = bad.validate(p, "cameras[5]").unwrap_err().to_string();
        assert!(e.contains("cameras[5].distCoef"), "{e}");
    }
}
