//! The world's up of a sequence, which the page's floor and orbit follow: `--up` when given, else
//! estimated from its 3D poses as `[data] up = "auto"` does ([`estimate_up_of`]: ankles to neck,
//! snapped to an axis), else the cameras' mean up (`R^T (0, -1, 0)`: image rows grow downwards),
//! else +z, said to be assumed.

use glam::Vec3;

use crate::camera::Camera;
use crate::data::batching::up::{estimate_up_of, UpSetting};
use crate::data::frame::Pose3d;
use crate::skeleton::Skeleton;

/// The up of a sequence whose 3D poses are `poses` and whose calibrated cameras are `cameras`,
/// with the words saying where it came from.
pub fn world_up<'a>(
    given: Option<UpSetting>,
    skeleton: &Skeleton,
    poses: impl Iterator<Item = &'a Pose3d>,
    cameras: &[&Camera],
) -> (Vec3, String) {
    if let Some((up, line)) = given.and_then(|g| g.given()) {
        return (up, line);
    }
    if let Some(e) = estimate_up_of(skeleton, poses) {
        return (e.up, e.describe());
    }
    let sum: Vec3 = cameras.iter().map(|c| c.r.transpose() * Vec3::NEG_Y).sum();
    if let Some(mean) = sum.try_normalize() {
        let axis = [Vec3::X, Vec3::Y, Vec3::Z, Vec3::NEG_X, Vec3::NEG_Y, Vec3::NEG_Z]
            .into_iter()
            .find(|a| a.dot(mean) > 20f32.to_radians().cos());
        return (
            axis.unwrap_or(mean),
            format!(
                "world up: the cameras' mean up [{:.2}, {:.2}, {:.2}]{} (too few frames with a Neck and an ankle to estimate it; --up sets it)",
                mean.x,
                mean.y,
                mean.z,
                if axis.is_some() { ", snapped to an axis" } else { "" }
            ),
        );
    }
    (Vec3::Z, "world up: +z assumed (nothing to estimate it from; --up sets it)".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn upright_cameras_give_their_up_when_no_pose_tells() {
        // a camera looking along +x with image rows along -z: the world's up is +z
        // rows of R: the camera's x, y (down) and z (forward) axes in the world
        let r = glam::Mat3::from_cols(Vec3::NEG_Y, Vec3::NEG_Z, Vec3::X).transpose();
        let cam = Camera { r, ..crate::predict::uncalibrated("c") };
        let (up, line) = world_up(None, &Skeleton::coco18(), std::iter::empty(), &[&cam]);
        assert!((up - Vec3::Z).length() < 1e-6, "{up} {line}");
        let (up, _) = world_up(
            Some(UpSetting::Given([0.0, -2.0, 0.0])),
            &Skeleton::coco18(),
            std::iter::empty(),
            &[&cam],
        );
        assert_eq!(up, Vec3::NEG_Y);
    }
}
