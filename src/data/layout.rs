//! Which folder layout a dataset path holds, and loading whichever it is.
//!
//! `format = "auto"` (the default) tries, in order: a Panoptic root or sequence folder
//! (`calibration_<seq>.json`), then a pose2sim project or batch, found as pose2sim finds them
//! ([`crate::data::pose2sim_layout`]). The load report says which it found; when neither
//! matches, the error says what is missing (the pose2sim discovery's own error as soon as the
//! folder holds anything of pose2sim's: a `pose/`, a calibration folder, a `Config.toml`).

use std::path::{Path, PathBuf};

use crate::data::frame::Dataset;
use crate::data::panoptic::{self, DataFormat, LoadOptions, LoadReport};
use crate::data::{pose2sim, pose2sim_layout};
use crate::error::{Error, Result};

/// The layout found under a dataset path.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    Panoptic,
    Pose2sim,
}

/// The layout of `root` under `format`; an error says what was expected when nothing matches.
pub fn detect(root: &Path, format: DataFormat) -> Result<Layout> {
    let panoptic = || panoptic::sequence_dirs(root).map(|_| Layout::Panoptic);
    let pose2sim = || pose2sim_layout::discover(root).map(|_| Layout::Pose2sim);
    match format {
        DataFormat::Panoptic => panoptic(),
        DataFormat::Pose2sim => pose2sim(),
        DataFormat::Auto => panoptic().or_else(|_| match pose2sim() {
            Err(e) if pose2sim_layout::looks_like(root) => Err(e),
            r => r.map_err(|_| {
                Error::data(
                    root,
                    "data.format",
                    "no known layout here: expected a Panoptic root (<seq>/calibration_<seq>.json) or sequence folder, a pose2sim project (a calibration folder and pose/<camera>_json/) or a batch of them (trials <trial>/pose/ at any depth, a calibration folder above them)",
                )
            }),
        }),
    }
}

/// Loads the dataset under `root` in whichever layout it holds (`opts.format`).
pub fn load_dataset(root: &Path, opts: &LoadOptions) -> Result<(Dataset, LoadReport)> {
    match detect(root, opts.format)? {
        Layout::Panoptic => {
            let (data, mut report) = panoptic::load_dataset(root, opts)?;
            report.layout = format!("Panoptic {} ({} sequence folders with calibration_<seq>.json)", root.display(), data.sequences.len());
            Ok((data, report))
        }
        Layout::Pose2sim => pose2sim::load_project(root, opts),
    }
}

/// The folders and files whose contents make up the dataset (for the cache's key): Panoptic's
/// sequence folders; pose2sim's calibration files, the folders its detections are read from and
/// the Config.toml naming the keypoint set.
pub fn source_paths(root: &Path, format: DataFormat) -> Result<Vec<PathBuf>> {
    match detect(root, format)? {
        Layout::Panoptic => panoptic::sequence_dirs(root),
        Layout::Pose2sim => Ok(pose2sim::source_paths(&pose2sim_layout::discover(root)?)),
    }
}
