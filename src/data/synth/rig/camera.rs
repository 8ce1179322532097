//! One calibrated camera of a synthetic rig ([`RigCamera`], as plain numbers) and what every rig
//! builds its cameras with: the look-at rotation, the lens's one-to-one radius.
//!
//! # Camera model
//! `x_cam = R X + t`, `(x', y') = distort(x/z, y/z)` with OpenCV's `k1, k2, p1, p2, k3`, and
//! `u = K (x', y', 1)`, `K = [[fx, s, cx], [0, fy, cy], [0, 0, 1]]`. Computed in f64 so that the
//! written pixels carry no rounding beyond the file's three decimals.

use glam::{DMat3, DVec2, DVec3};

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

    pub(super) fn rot(&self) -> DMat3 {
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
