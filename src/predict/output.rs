//! What `mvlift predict` writes: one JSON file, frames -> per-camera lifts (and the fused world
//! pose with a calibration), with counts of what was skipped and why. Written atomically, so a
//! failed run never leaves a file that looks complete.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::files::atomic::write_atomically;
use crate::skeleton::SkeletonKind;

/// The `format` field of the file.
pub const FORMAT: &str = "mvlift-predict/1";

/// The whole output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Prediction {
    pub format: String,
    pub checkpoint: String,
    pub openpose: String,
    /// The calibration used, if any (then the 2D was undistorted and views fused).
    pub calibration: Option<String>,
    pub skeleton: SkeletonKind,
    /// Joint names in the order of every pose.  // (J)
    pub joint_names: Vec<String>,
    /// Index of the root joint (Neck): every `pose_camera` is 0 there.
    pub root: usize,
    /// Cameras (or the single folder) read, in order.
    pub cameras: Vec<String>,
    pub frames: Vec<FramePrediction>,
    pub skipped: Vec<SkippedFrame>,
    pub counts: Counts,
    pub notes: Vec<String>,
}

/// One person's results in one frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FramePrediction {
    pub frame: u32,
    /// The person's id, stable over the frames (0 with `people = one` or without a calibration);
    /// a frame number with several people has one entry per person, in id order.
    #[serde(default)]
    pub person: u32,
    /// Every lifted view.
    pub views: Vec<ViewPrediction>,
    /// The triangulated root, world mm (with a calibration and two views seeing the root).
    pub root_world: Option<[f32; 3]>,
    /// `mean_i R_i^T X_i + root`, world mm, (J, 3).
    pub fused_world: Option<Vec<[f32; 3]>>,
}

/// One camera's lift.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ViewPrediction {
    pub camera: String,
    /// Root-relative 3D in this camera's frame, mm, (J, 3).
    pub pose_camera: Vec<[f32; 3]>,
    /// 2D joints that were visible (the others were input as missing).
    pub visible_joints: usize,
    /// The 2D that was lifted: undistorted pixels and confidence, (J, 3), confidence 0 for a
    /// missing joint (`mvlift view` draws it in the camera's view). Empty in files written
    /// before mvlift recorded it.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub keypoints: Vec<[f32; 3]>,
}

/// A frame left out of `frames`, and why.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SkippedFrame {
    pub frame: u32,
    pub reason: String,
}

/// Tallies of a run.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Counts {
    /// Keypoint files read.
    pub files: usize,
    /// Frame numbers seen in any camera.
    pub frames_seen: usize,
    /// Entries written (a person of a frame with at least one view lifted).
    pub frames_written: usize,
    /// Distinct people written.
    #[serde(default)]
    pub people: usize,
    /// Frames with a fused world pose.
    pub frames_fused: usize,
    /// Frames skipped because no view had the subject's root (Neck) visible (for `pose_scale`
    /// input: visible and with a measurable pose size).
    pub skipped_no_root: usize,
    /// Frames skipped because no one was agreed on by two calibrated views.
    pub skipped_no_subject: usize,
    /// Written frames without a fused pose (the root was not triangulated).
    pub not_fused: usize,
    /// Views lifted in total.
    pub views_lifted: usize,
    /// Files holding more than one person.
    pub multi_person_files: usize,
}

impl Prediction {
    /// Writes the prediction as JSON (compact: a frame of 31 cameras would take hundreds of
    /// lines pretty-printed), atomically (temp file, then rename).
    pub fn write(&self, path: &Path) -> Result<()> {
        let text = serde_json::to_string(self)
            .map_err(|e| Error::data(path, "prediction", format!("cannot serialise: {e}")))?
            + "\n";
        write_atomically(path, |w| w.write_all(text.as_bytes()).map_err(|e| Error::io(path, e)))
    }

    /// Reads a file written by [`Prediction::write`].
    pub fn read(path: &Path) -> Result<Prediction> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let p: Prediction = serde_json::from_str(&text)
            .map_err(|e| Error::data(path, "prediction", format!("malformed: {e}")))?;
        if p.format != FORMAT {
            return Err(Error::data(
                path,
                "format",
                format!("`{}`, expected `{FORMAT}`", p.format),
            ));
        }
        Ok(p)
    }
}
