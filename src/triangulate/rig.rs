//! A calibration's rig, checked before anything is triangulated from it: cameras that all stand
//! at one place (translations all zero, or copied from one camera) have no parallax, so nothing
//! can be triangulated and the only symptom would be "no one is seen by two views"; an image size
//! whose width and height are swapped (a portrait size on a landscape camera) makes the
//! keypoints beyond the wrong width read as off the image.

use std::path::Path;

use glam::Vec3;

use crate::camera::Camera;
use crate::error::{Error, Result};

/// Camera centres closer together than this (mm) are one place: a real rig's cameras stand
/// metres apart, a stereo pair's baseline is 50 mm or more.
pub const MIN_SPREAD_MM: f32 = 10.0;

/// An error when the calibration `path` puts every one of its two or more `cameras` within
/// [`MIN_SPREAD_MM`] of one place.
pub fn check_spread(cameras: &[Camera], path: &Path) -> Result<()> {
    if cameras.len() < 2 {
        return Ok(());
    }
    let centres: Vec<Vec3> = cameras.iter().map(Camera::center).collect();
    let mean = centres.iter().copied().sum::<Vec3>() / centres.len() as f32;
    let spread = centres.iter().map(|c| c.distance(mean)).fold(0.0f32, f32::max);
    if spread >= MIN_SPREAD_MM {
        return Ok(());
    }
    Err(Error::data(
        path,
        "cameras",
        format!(
            "all {} cameras stand at one place (every centre -R^T t within {spread:.1} mm of [{:.0}, {:.0}, {:.0}] mm): views from one place have no parallax, so no joint can be triangulated; the translations are wrong (all zero, or one camera's copied to all): calibrate the rig again, or fix each camera's translation",
            cameras.len(),
            mean.x,
            mean.y,
            mean.z
        ),
    ))
}

/// One line per camera of `path` whose image size looks swapped: its principal point is far from
/// the centre of the size given but at the centre of the size turned (a portrait `[1080, 1920]`
/// on a camera whose principal point is `(960, 540)`).
pub fn size_notes(cameras: &[Camera], path: &Path) -> Vec<String> {
    cameras
        .iter()
        .filter_map(|c| {
            let [w, h] = c.resolution.map(|v| v as f32);
            if w <= 0.0 || h <= 0.0 || w == h {
                return None;
            }
            let (cx, cy) = (c.k.z_axis.x, c.k.z_axis.y);
            let off = |w: f32, h: f32| ((cx - w / 2.0).abs() / w).max((cy - h / 2.0).abs() / h);
            // a principal point a quarter of the image or more from the centre, and within a
            // tenth of it once the size is turned
            (off(w, h) >= 0.25 && off(h, w) <= 0.1).then(|| {
                format!(
                    "{}: camera {}: size [{w}, {h}] ({}), but its principal point ({cx:.0}, {cy:.0}) is at the centre of a [{h}, {w}] image: are width and height swapped? keypoints beyond x = {w} or y = {h} are read as off the image",
                    path.display(),
                    c.name,
                    if w < h { "portrait" } else { "landscape" }
                )
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera(name: &str, centre: Vec3, size: [u32; 2]) -> Camera {
        let k = [[1000.0, 0.0, 960.0], [0.0, 1000.0, 540.0], [0.0, 0.0, 1.0]];
        let r = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        // centre = -R^T t with R = I
        Camera::from_rows(name, k, r, (-centre).to_array(), [0.0; 5], size)
    }

    #[test]
    fn cameras_at_one_place_are_refused_and_a_turned_size_is_questioned() {
        let p = Path::new("calib.toml");
        let apart = [
            camera("a", Vec3::ZERO, [1920, 1080]),
            camera("b", Vec3::new(2000.0, 0.0, 0.0), [1920, 1080]),
        ];
        assert!(check_spread(&apart, p).is_ok());
        assert!(size_notes(&apart, p).is_empty());
        let together = [
            camera("a", Vec3::new(5.0, 0.0, 0.0), [1920, 1080]),
            camera("b", Vec3::ZERO, [1920, 1080]),
        ];
        let e = check_spread(&together, p).unwrap_err().to_string();
        assert!(
            e.contains("calib.toml") && e.contains("one place") && e.contains("translation"),
            "{e}"
        );
        assert!(check_spread(&together[..1], p).is_ok(), "one camera is no rig");
        let turned = [camera("c", Vec3::ZERO, [1080, 1920])];
        let notes = size_notes(&turned, p);
        assert!(
            notes.len() == 1 && notes[0].contains("camera c") && notes[0].contains("swapped"),
            "{notes:?}"
        );
    }
}
