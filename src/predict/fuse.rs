//! Multi-view fusion at test time: every calibrated view's lift is rotated into the world and
//! the rotated poses are averaged, then placed at the triangulated root:
//!
//! ```text
//! W_fused_j = (1/n) sum_i R_i^T X_ij + r        X_ij: view i's root-relative lift (camera frame, mm)
//!                                              r:    the root triangulated from the views (world, mm)
//! ```
//!
//! This is the mean pose `Wbar` of the paper's multi-view consistency loss, used for inference.

use glam::{Mat3, Vec2, Vec3};

use crate::camera::Camera;
use crate::triangulate::{triangulate_joint_with, TriangulateOptions};

/// The root triangulated from `(camera, undistorted pixel, confidence)` observations; `None`
/// with fewer than two views or a point behind a camera.
pub fn triangulate_root(
    observations: &[(&Camera, Vec2, f32)],
    opts: &TriangulateOptions,
) -> Option<Vec3> {
    triangulate_joint_with(observations, opts).map(|t| t.point)
}

/// `W_fused_j = mean_i R_i^T X_ij + root`, (J, 3) world mm.
///
/// # Shapes
/// - `rotations`: (n) world -> camera rotations `R_i`
/// - `poses`:     (n) slices of (J, 3) root-relative camera-frame poses, mm
pub fn fuse(rotations: &[Mat3], poses: &[&[f32]], root: Vec3) -> Vec<[f32; 3]> {
    assert_eq!(rotations.len(), poses.len(), "one rotation per pose");
    let n = poses.len().max(1) as f32;
    let j = poses.first().map_or(0, |p| p.len() / 3);
    (0..j)
        .map(|k| {
            let sum: Vec3 = rotations
                .iter()
                .zip(poses)
                .map(|(r, p)| r.transpose() * Vec3::new(p[3 * k], p[3 * k + 1], p[3 * k + 2]))
                .sum();
            (sum / n + root).to_array()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fusion_of_consistent_views_recovers_the_world_pose() {
        // A world pose seen from two rotated cameras: each lift is R_i (W - root), exactly.
        let world = [
            Vec3::new(100.0, 2000.0, 300.0),
            Vec3::new(150.0, 1800.0, 320.0),
            Vec3::new(90.0, 1500.0, 250.0),
        ];
        let root = world[0];
        let rots =
            [Mat3::from_rotation_y(0.7), Mat3::from_rotation_x(-0.4) * Mat3::from_rotation_z(1.1)];
        let lifts: Vec<Vec<f32>> = rots
            .iter()
            .map(|r| world.iter().flat_map(|w| (*r * (*w - root)).to_array()).collect())
            .collect();
        let refs: Vec<&[f32]> = lifts.iter().map(|l| l.as_slice()).collect();
        let fused = fuse(&rots, &refs, root);
        for (f, w) in fused.iter().zip(&world) {
            assert!((Vec3::from(*f) - *w).length() < 1e-2, "{f:?} vs {w:?}");
        }
    }

    #[test]
    fn fusion_averages_disagreeing_views() {
        let rots = [Mat3::IDENTITY, Mat3::IDENTITY];
        let a = [0.0, 0.0, 0.0, 10.0, 0.0, 0.0];
        let b = [0.0, 0.0, 0.0, 30.0, 0.0, 0.0];
        let fused = fuse(&rots, &[&a, &b], Vec3::new(1.0, 2.0, 3.0));
        assert_eq!(fused, vec![[1.0, 2.0, 3.0], [21.0, 2.0, 3.0]]);
    }
}
