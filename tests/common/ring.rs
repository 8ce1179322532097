//! A ring of cameras and standing figures, for the tests of choosing and matching people.

use glam::{Mat3, Vec2, Vec3};
use mvlift::camera::Camera;

/// Joints of a figure (COCO-18).
pub const J: usize = 18;

/// `n` cameras on a 3.2 m ring at 1.6 m height, looking at the centre 1 m up (Panoptic's -y up),
/// f = 1500 px, 1920 x 1080, no distortion.
pub fn ring(n: usize) -> Vec<Camera> {
    (0..n)
        .map(|i| {
            let a = i as f32 / n as f32 * std::f32::consts::TAU;
            let c = Vec3::new(3200.0 * a.cos(), -1600.0, 3200.0 * a.sin());
            let z = (Vec3::new(0.0, -1000.0, 0.0) - c).normalize();
            let x = Vec3::Y.cross(z).normalize();
            let y = z.cross(x);
            let r = Mat3::from_cols(x, y, z).transpose();
            let rr = [r.row(0).to_array(), r.row(1).to_array(), r.row(2).to_array()];
            Camera::from_rows(
                format!("00_{i:02}"),
                [[1500.0, 0.0, 960.0], [0.0, 1500.0, 540.0], [0.0, 0.0, 1.0]],
                rr,
                (-(r * c)).to_array(),
                [0.0; 5],
                [1920, 1080],
            )
        })
        .collect()
}

/// A standing figure at `(x, z)` on the floor, 18 joints, world mm.
pub fn person(x: f32, z: f32) -> Vec<Vec3> {
    (0..J)
        .map(|j| {
            Vec3::new(
                x + 20.0 * (j as f32 - 9.0),
                -1700.0 + 95.0 * j as f32,
                z + 7.0 * (j % 3) as f32,
            )
        })
        .collect()
}

/// The pinhole pixels of `body` in `cam` with a deterministic pseudo-noise of about `noise` px
/// (`salt` varies it).
pub fn pixels(cam: &Camera, body: &[Vec3], noise: f32, salt: usize) -> Vec<Vec2> {
    body.iter()
        .enumerate()
        .map(|(j, &p)| {
            cam.project_pinhole(p).unwrap()
                + noise
                    * Vec2::new(((j * 7 + salt) as f32).sin(), ((j * 3 + salt * 5) as f32).cos())
        })
        .collect()
}
