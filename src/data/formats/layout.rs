//! Which folder layout a dataset path holds.
//!
//! `format = "auto"` (the default) tries, in order: a Panoptic root or sequence folder
//! (`calibration_<seq>.json`), then a pose2sim project or batch, found as pose2sim finds them
//! ([`crate::data::formats::pose2sim::layout`]). The load report says which it found; when neither
//! matches, the error says what is missing (the pose2sim discovery's own error as soon as the
//! folder holds anything of pose2sim's: a `pose/`, a calibration folder, a `Config.toml`).
//! Loading whichever it is: `loader::load_dataset`.

use std::path::Path;

use crate::data::formats::pose2sim::layout as pose2sim_layout;
use crate::data::formats::{panoptic, DataFormat};
use crate::error::{Error, Result};

/// The layout found under a dataset path (a root's layout; not the network's parameter
/// `model::Layout`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RootLayout {
    Panoptic,
    Pose2sim,
}

/// The layout of `root` under `format`; an error says what was expected when nothing matches.
pub fn detect(root: &Path, format: DataFormat) -> Result<RootLayout> {
    crate::data::formats::frame_files::check_root(root, "--data")?;
    let panoptic = || panoptic::sequence_dirs(root).map(|_| RootLayout::Panoptic);
    let pose2sim = || pose2sim_layout::discover(root).map(|_| RootLayout::Pose2sim);
    match format {
        DataFormat::Panoptic => panoptic(),
        DataFormat::Pose2sim => pose2sim(),
        DataFormat::Auto => panoptic().or_else(|_| match pose2sim() {
            Err(e) if pose2sim_layout::looks_like(root) => Err(e),
            r => r.map_err(|_| {
                let empty = std::fs::read_dir(root).is_ok_and(|mut d| d.next().is_none());
                let here = if empty { "is an empty folder" } else { "no known layout here" };
                Error::data(
                    root,
                    "data.format",
                    format!("{here}: expected a Panoptic root (<seq>/calibration_<seq>.json) or sequence folder, a pose2sim project (a calibration folder and pose/<camera>_json/) or a batch of them (trials <trial>/pose/ at any depth, a calibration folder above them)"),
                )
            }),
        }),
    }
}
