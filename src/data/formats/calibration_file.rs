//! A calibration file given by path (`predict --calibration`), in whichever format it is: a
//! Panoptic `calibration_<seq>.json` or a pose2sim / anipose TOML. The content decides, not the
//! name: a JSON document starts with `{`, anything else is read as TOML, and a file that is
//! neither gets an error saying which formats are expected (rather than "malformed JSON" for a
//! TOML file).

use std::path::Path;

use crate::camera::Camera;
use crate::data::formats::panoptic::calibration::{read_calibration, CameraSelection};
use crate::data::formats::pose2sim::toml_calib::read_toml_calibration;
use crate::error::{Error, Result};

/// The formats [`read_any_calibration`] reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CalibrationFormat {
    /// Panoptic `calibration_<seq>.json` (`cameras[]`, translations in cm).
    PanopticJson,
    /// pose2sim / anipose / caliscope TOML (`[cam_01]` tables, translations in metres).
    Pose2simToml,
}

/// Which format the file at `path` holds, from its first non-blank character (and, for TOML,
/// whether it parses as TOML at all).
pub fn detect(path: &Path) -> Result<CalibrationFormat> {
    if path.is_dir() {
        return Err(Error::data(path, "--calibration", "is a folder: give the calibration file itself (a Panoptic calibration_<seq>.json, or a pose2sim / anipose TOML); for a whole pose2sim project give --data PROJECT instead"));
    }
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let first = text.trim_start_matches('\u{feff}').trim_start().chars().next();
    match first {
        Some('{') => Ok(CalibrationFormat::PanopticJson),
        _ if text.parse::<toml::Table>().is_ok() => Ok(CalibrationFormat::Pose2simToml),
        _ => Err(Error::data(
            path,
            "(format)",
            "neither a Panoptic calibration (calibration_<seq>.json, a JSON object with cameras[]) nor a pose2sim / anipose calibration (a TOML file of [cam_01] tables)",
        )),
    }
}

/// The cameras of the calibration file at `path`, read in its own format: a Panoptic file's
/// cameras of `select` (HD by default), or every camera of a TOML file, named by their `name`.
pub fn read_any_calibration(path: &Path, select: &CameraSelection) -> Result<Vec<Camera>> {
    match detect(path)? {
        CalibrationFormat::PanopticJson => read_calibration(path, select),
        CalibrationFormat::Pose2simToml => {
            Ok(read_toml_calibration(path)?.into_iter().map(|t| t.camera).collect())
        }
    }
}
