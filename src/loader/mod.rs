//! The loader: a dataset root on disk to frames. Whichever layout the root holds
//! ([`crate::data::formats::layout`]), its sequences are read by their format's loader
//! ([`panoptic`], [`pose2sim`]) and assembled the same way ([`assemble_sequence`]): each frame's
//! detections matched into people across views and tracked ([`people`], by
//! [`crate::associate`]), each person one sample. [`cache`] keeps the parsed and triangulated
//! dataset; [`report`] is what the loader tells the user.
//!
//! This layer sits above `triangulate` and `associate` (both read `data`'s frames and formats),
//! so `data` imports neither.

use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

use crate::associate::hypothesis::SubjectOptions;
use crate::associate::{People, TrackOptions};
use crate::data::formats::layout::{detect, RootLayout};
use crate::data::formats::panoptic::calibration::CameraSelection;
use crate::data::formats::panoptic::sequence_dirs;
use crate::data::formats::pose2sim::layout::discover;
use crate::data::formats::DataFormat;
use crate::data::frame::Dataset;
use crate::error::Result;
use crate::keypoint_sets::KeypointSet;
use crate::skeleton::SkeletonKind;

pub mod assemble;
pub mod cache;
pub mod panoptic;
pub mod people;
pub mod pose2sim;
pub mod report;

pub use assemble::assemble_sequence;
pub use report::{LoadReport, Skipped};

/// Settings of the loader.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LoadOptions {
    pub format: DataFormat,
    /// The detector's keypoint set; `None`: told by the body array's length (25 is BODY_25 in
    /// the Panoptic layout, and must be said in a pose2sim project: BODY_25 or BODY_25B).
    pub keypoints: Option<KeypointSet>,
    pub skeleton: SkeletonKind,
    pub cameras: CameraSelection,
    /// Fewest cameras with a detection of the subject for a frame to be kept.
    pub min_views: usize,
    /// Skip a frame whose files are bad (counted and reported) instead of failing.
    pub skip_bad_frames: bool,
    /// Read the 3D truth when the sequence has it.
    pub truth: bool,
    /// Everyone (`all`), or one subject per sequence (`one`).
    pub people: People,
    pub subject: SubjectOptions,
    pub track: TrackOptions,
    /// Keep the detector's keypoints the skeleton has no joint for (feet, head top...) after the
    /// skeleton's joints in every view, for TRC output ([`crate::data::formats::pose2sim::markers`]); never set
    /// for training. Left out of the serialised options when false, so caches keep their keys.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub markers: bool,
}

impl LoadOptions {
    /// The extra keypoints each view holds after the skeleton's joints (none without `markers`).
    pub fn extras(&self) -> &'static [crate::data::formats::pose2sim::markers::Extra] {
        if self.markers {
            crate::data::formats::pose2sim::markers::extras(self.skeleton)
        } else {
            &[]
        }
    }

    /// Joints per view and pose: the skeleton's, and the extras.
    pub fn pose_len(&self) -> usize {
        self.skeleton.joints() + self.extras().len()
    }
}

impl Default for LoadOptions {
    fn default() -> Self {
        LoadOptions {
            format: DataFormat::Auto,
            keypoints: None,
            skeleton: SkeletonKind::Body,
            cameras: CameraSelection::default(),
            min_views: 2,
            skip_bad_frames: false,
            truth: true,
            people: People::All,
            subject: SubjectOptions::default(),
            track: TrackOptions::default(),
            markers: false,
        }
    }
}

/// Loads the dataset under `root` in whichever layout it holds (`opts.format`).
pub fn load_dataset(root: &Path, opts: &LoadOptions) -> Result<(Dataset, LoadReport)> {
    match detect(root, opts.format)? {
        RootLayout::Panoptic => {
            let (data, mut report) = panoptic::load_dataset(root, opts)?;
            report.layout = format!(
                "Panoptic {} ({} sequence folders with calibration_<seq>.json)",
                root.display(),
                data.sequences.len()
            );
            Ok((data, report))
        }
        RootLayout::Pose2sim => pose2sim::load_project(root, opts),
    }
}

/// The folders and files whose contents make up the dataset (for the cache's key): Panoptic's
/// sequence folders; pose2sim's calibration files, the folders its detections are read from and
/// the Config.toml naming the keypoint set.
pub fn source_paths(root: &Path, format: DataFormat) -> Result<Vec<PathBuf>> {
    match detect(root, format)? {
        RootLayout::Panoptic => sequence_dirs(root),
        RootLayout::Pose2sim => Ok(pose2sim::source_paths(&discover(root)?)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn camera_selection_parses() {
        assert_eq!("hd".parse::<CameraSelection>().unwrap(), CameraSelection::default());
        assert_eq!(
            "00_01, 00_02".parse::<CameraSelection>().unwrap(),
            CameraSelection::Names(vec!["00_01".into(), "00_02".into()])
        );
        let toml_hd: LoadOptions = serde_json::from_str(r#"{"cameras": "hd"}"#).unwrap();
        assert_eq!(toml_hd.cameras, CameraSelection::default());
        let named: LoadOptions = serde_json::from_str(r#"{"cameras": ["00_03"]}"#).unwrap();
        assert_eq!(named.cameras, CameraSelection::Names(vec!["00_03".into()]));
    }
}
