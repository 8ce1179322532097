//! Whether a calibration's translations are in the unit its format says (metres for pose2sim,
//! centimetres for Panoptic). A calibration written in millimetres where metres are expected
//! makes a rig 1000 times too large: the cameras kilometres apart and the people triangulated
//! kilometres from them, each a kilometre tall. The triangulation itself still works (every angle
//! is the same), so without this check the only trace was "29 implausible bones".
//!
//! The check triangulates a sample of each sequence's frames (up to [`SAMPLE_FRAMES`], before the
//! plausibility step, which would drop the oversized bones) and measures
//! - the **people's size**: the median over bones and frames of a bone's length over a typical
//!   adult's (`0.55 x` the skeleton's plausibility bound, `COCO18_BONE_MAX_MM`), `s`;
//! - their **distance to the cameras**: the median, over frames and cameras, of the distance from
//!   a camera's centre to the centroid of the triangulated joints, `d`;
//! - the cameras' **distance to each other**: the median over pairs of centres (for the message).
//!
//! The unit is wrong when the people are more than 5 times human size or less than a fifth of it
//! (`s > 5` or `s < 0.2`: people range from a child, `s` about 0.6, to a tall adult, 1.2) *and*
//! the rig rescaled by `1 / s` is a capture rig: the people `d / s` between 0.3 m and 100 m from
//! the cameras. A unit error scales people and distances alike, so both come right together; a
//! calibration that is wrong in another way (a bad rotation) makes bones of any length at
//! distances that no single factor puts right, and is left to the triangulation's own counts.
//! So a unit off by 10 or more is caught (cm read as mm on a 3 m rig: people 10 times human
//! size, 33 m away, 3.3 m once rescaled), and no real rig is refused. The error names the
//! sequence, the numbers, and the unit the translations look like: the format's unit divided by
//! `s` (1000 mm / 1000 is millimetres).

use glam::Vec3;

use crate::camera::Camera;
use crate::data::frame::{Dataset, Sequence};
use crate::error::{Error, Result};
use crate::skeleton::{COCO18_BONES, COCO18_BONE_MAX_MM};

use super::{triangulate_frame, TriangulateOptions};

/// Frames triangulated per sequence for the check.
pub const SAMPLE_FRAMES: usize = 24;
/// A typical adult's bone over its plausibility bound (`skeleton::COCO18_BONE_MAX_MM`'s note).
const TYPICAL_OF_MAX: f32 = 0.55;
/// People this many times human size (or its inverse) are the first sign of a wrong unit.
const SIZE_FACTOR: f32 = 5.0;
/// The capture distances a rescaled rig must fall within, mm.
const NEAR_MM: f32 = 300.0;
const FAR_MM: f32 = 100_000.0;

/// What the sample of one sequence measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigScale {
    /// Median bone length over a typical adult's (1 for people of human size).
    pub people_scale: f32,
    /// Median distance from a camera to the people, mm.
    pub camera_to_people_mm: f32,
    /// Median distance between two cameras, mm.
    pub camera_spacing_mm: f32,
}

impl RigScale {
    /// Whether the people are far from human size and one factor puts both them and their
    /// distance to the cameras right.
    pub fn wrong_unit(&self) -> bool {
        let off = self.people_scale > SIZE_FACTOR || self.people_scale < 1.0 / SIZE_FACTOR;
        let rescaled = self.camera_to_people_mm / self.people_scale;
        off && (NEAR_MM..=FAR_MM).contains(&rescaled)
    }
}

fn median(mut v: Vec<f32>) -> Option<f32> {
    if v.is_empty() {
        return None;
    }
    let mid = v.len() / 2;
    Some(*v.select_nth_unstable_by(mid, |a, b| a.total_cmp(b)).1)
}

/// Measures a sample of `seq`'s frames; `None` when nothing in it could be triangulated.
pub fn measure(seq: &Sequence, joints: usize, opts: &TriangulateOptions) -> Option<RigScale> {
    let step = seq.frames.len().div_ceil(SAMPLE_FRAMES).max(1);
    let centres: Vec<Vec3> = seq.cameras.iter().map(Camera::center).collect();
    let (mut bones, mut dists) = (Vec::new(), Vec::new());
    for f in seq.frames.iter().step_by(step) {
        let pose = triangulate_frame(f, &seq.cameras, joints, opts);
        for (&(a, b), &max) in COCO18_BONES.iter().zip(&COCO18_BONE_MAX_MM) {
            if pose.has(a) && pose.has(b) {
                bones.push((pose.joints[a] - pose.joints[b]).length() / (TYPICAL_OF_MAX * max));
            }
        }
        let present: Vec<Vec3> =
            (0..pose.len()).filter(|&j| pose.has(j)).map(|j| pose.joints[j]).collect();
        if !present.is_empty() {
            let centroid = present.iter().copied().sum::<Vec3>() / present.len() as f32;
            dists.extend(centres.iter().map(|c| (*c - centroid).length()));
        }
    }
    let pairs: Vec<f32> = centres
        .iter()
        .enumerate()
        .flat_map(|(i, a)| centres[i + 1..].iter().map(move |b| (*a - *b).length()))
        .collect();
    Some(RigScale {
        people_scale: median(bones)?,
        camera_to_people_mm: median(dists)?,
        camera_spacing_mm: median(pairs).unwrap_or(0.0),
    })
}

/// The unit a translation written in `unit_mm` units looks like when the rig came out `scale`
/// times too large: `unit_mm / scale`, named when it is near a common one.
fn looks_like(unit_mm: f32, scale: f32) -> String {
    let implied = unit_mm / scale;
    let named = [(1.0, "millimetres"), (10.0, "centimetres"), (25.4, "inches"), (1000.0, "metres")];
    named
        .iter()
        .find(|(mm, _)| (implied / mm).ln().abs() < 1.5f32.ln())
        .map_or_else(|| format!("units of about {implied:.3} mm"), |(_, n)| n.to_string())
}

/// The unit of the translations of the dataset at `root`'s layout, by name and size in mm:
/// Panoptic's centimetres, pose2sim's metres; `None` for a layout this does not know.
pub fn format_unit(
    root: &std::path::Path,
    format: crate::data::formats::DataFormat,
) -> Option<(&'static str, f32)> {
    use crate::data::formats::layout::{detect, RootLayout};
    #[allow(unreachable_patterns)]
    // a layout added later falls back to a message without the unit's name
    match detect(root, format).ok()? {
        RootLayout::Panoptic => {
            Some(("centimetres", crate::data::formats::panoptic::truth3d::CM_TO_MM))
        }
        RootLayout::Pose2sim => {
            Some(("metres", crate::data::formats::pose2sim::toml_calib::M_TO_MM))
        }
        _ => None,
    }
}

/// Fails for the first sequence whose calibration is in another unit than `expected` (its name
/// and its size in mm, e.g. `("metres", 1000.0)`; `None` when the format's unit is not known
/// here: the message then gives the factor only). `root` is the dataset, for the message.
pub fn check_units(
    root: &std::path::Path,
    data: &Dataset,
    expected: Option<(&str, f32)>,
    opts: &TriangulateOptions,
) -> Result<()> {
    for seq in &data.sequences {
        let Some(s) = measure(seq, data.joints(), opts) else { continue };
        if !s.wrong_unit() {
            continue;
        }
        let m = |mm: f32| format!("{:.3} m", mm / 1000.0);
        let unit = match expected {
            Some((name, mm)) => format!(
                "the calibration's translations look like {}, where this format's are in {name}",
                looks_like(mm, s.people_scale)
            ),
            None => format!(
                "the calibration's translations look {:.3} times too {}",
                s.people_scale.max(1.0 / s.people_scale),
                if s.people_scale > 1.0 { "large" } else { "small" }
            ),
        };
        return Err(Error::data(
            root,
            format!("sequence `{}`: calibration", seq.name),
            format!(
                "the people triangulated with it are {:.3} times human size, {} from the cameras, which are {} apart: {unit}; convert the translations (t, or translation) to that unit",
                s.people_scale,
                m(s.camera_to_people_mm),
                m(s.camera_spacing_mm)
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_implied_unit_is_named() {
        assert_eq!(looks_like(1000.0, 1000.0), "millimetres");
        assert_eq!(looks_like(10.0, 10.0), "millimetres");
        assert_eq!(looks_like(10.0, 0.01), "metres");
        assert_eq!(looks_like(1000.0, 100.0), "centimetres");
        assert_eq!(looks_like(1000.0, 7.0), "units of about 142.857 mm");
    }

    #[test]
    fn only_people_and_distances_together_say_the_unit_is_wrong() {
        let rig = |people_scale, d| RigScale {
            people_scale,
            camera_to_people_mm: d,
            camera_spacing_mm: 1.0,
        };
        assert!(rig(1000.0, 3.0e6).wrong_unit(), "mm read as m");
        assert!(rig(10.0, 33_000.0).wrong_unit(), "mm read as cm");
        assert!(rig(0.01, 30.0).wrong_unit(), "m read as cm");
        assert!(!rig(1.0, 3000.0).wrong_unit());
        assert!(
            !rig(8.0, 1000.0).wrong_unit(),
            "huge bones at a human distance: a bad calibration, not a unit"
        );
        assert!(!rig(0.6, 500.0).wrong_unit(), "a child close to the cameras");
    }
}
