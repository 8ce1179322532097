//! The file formats a dataset is read from and written to, one room per format: Panoptic
//! Studio's ([`panoptic`]: sequence folders, calibration, 3D truth), OpenPose's detections
//! ([`openpose`], shared by every layout), pose2sim's ([`pose2sim`]: project discovery, TOML
//! calibration, Config.toml, TRC markers, the batch writer) and Qualisys' calibration
//! ([`qualisys`]). A writer sits next to the reader of the same format: both spell the format's
//! fields, so they change together and their tests round-trip them. Readers return cameras,
//! keypoints and poses; turning them into frames is the loader's (`loader`).
//!
//! [`layout`] says which layout a dataset path holds; [`calibration_file`] reads a calibration
//! file of either format; [`json`] and [`frame_files`] are the readers' shared errors and checks.

use serde::{Deserialize, Serialize};

pub mod calibration_file;
pub mod frame_files;
pub mod json;
pub mod layout;
pub mod openpose;
pub mod panoptic;
pub mod pose2sim;
pub mod qualisys;

/// Which folder layout a dataset path holds (`[data] format`); `Auto` detects it
/// ([`layout::detect`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum DataFormat {
    #[default]
    Auto,
    Panoptic,
    Pose2sim,
}
