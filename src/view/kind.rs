//! Which kind of input `mvlift view INPUT` was given, told by what it holds (not by its name),
//! and the error, naming every kind there is, for anything else.

use std::path::{Path, PathBuf};

use crate::data::formats::layout::detect;
use crate::data::formats::DataFormat;
use crate::error::{Error, Result};

/// The kinds `mvlift view` reads, for messages.
pub const KINDS: &str = "a `mvlift predict` output (its JSON file), a `mvlift triangulate` output (its folder of <seq>/hdPose3d_stage1_coco19/body3DScene_*.json or of .trc files, one sequence folder of it, or one .trc file), or a run folder of `mvlift train` (config.toml, status.json, checkpoints/best.safetensors); a dataset is given with --data DIR";

/// The folder of a sequence's Panoptic 3D files.
pub const BODY3D_DIR: &str = "hdPose3d_stage1_coco19";

/// What an INPUT is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum InputKind {
    /// A `mvlift predict` JSON file.
    Prediction(PathBuf),
    /// `body3DScene` files: the sequence folders (`<seq>/hdPose3d_stage1_coco19/`) found.
    Body3d(Vec<PathBuf>),
    /// TRC files, one person each.
    Trc(Vec<PathBuf>),
    /// A run folder.
    Run(PathBuf),
}

impl InputKind {
    pub fn describe(&self) -> &'static str {
        match self {
            InputKind::Prediction(_) => "prediction",
            InputKind::Body3d(_) => "triangulated 3D (body3DScene)",
            InputKind::Trc(_) => "triangulated 3D (TRC)",
            InputKind::Run(_) => "run: the test split",
        }
    }
}

fn unknown(path: &Path, what: impl Into<String>) -> Error {
    Error::data(path, "INPUT", format!("{}; mvlift view reads {KINDS}", what.into()))
}

fn is_trc(p: &Path) -> bool {
    p.is_file() && p.extension().is_some_and(|e| e.eq_ignore_ascii_case("trc"))
}

/// The sorted entries of `dir` for which `keep` holds.
fn listed(dir: &Path, keep: impl Fn(&Path) -> bool) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let p = e.map_err(|e| Error::io(dir, e))?.path();
        if keep(&p) {
            out.push(p);
        }
    }
    out.sort();
    Ok(out)
}

/// What `path` holds (module docs).
pub fn detect_input(path: &Path) -> Result<InputKind> {
    if !path.exists() {
        return Err(unknown(path, "does not exist"));
    }
    if path.is_file() {
        if is_trc(path) {
            return Ok(InputKind::Trc(vec![path.to_path_buf()]));
        }
        return prediction_file(path);
    }
    if path.join("status.json").is_file() && path.join("config.toml").is_file() {
        return Ok(InputKind::Run(path.to_path_buf()));
    }
    if detect(path, DataFormat::Auto).is_ok() {
        return Err(Error::data(path, "INPUT", format!("is a dataset: give it as `mvlift view --data {}` (read as `mvlift triangulate --data` reads it)", path.display())));
    }
    if path.file_name().is_some_and(|n| n == BODY3D_DIR) {
        return Ok(InputKind::Body3d(vec![path.parent().unwrap_or(path).to_path_buf()]));
    }
    if path.join(BODY3D_DIR).is_dir() {
        return Ok(InputKind::Body3d(vec![path.to_path_buf()]));
    }
    let sequences = listed(path, |p| p.join(BODY3D_DIR).is_dir())?;
    if !sequences.is_empty() {
        return Ok(InputKind::Body3d(sequences));
    }
    let trcs = listed(path, is_trc)?;
    if !trcs.is_empty() {
        return Ok(InputKind::Trc(trcs));
    }
    Err(unknown(path, "is a folder holding none of these"))
}

/// A JSON file whose `format` is `mvlift predict`'s.
fn prediction_file(path: &Path) -> Result<InputKind> {
    let text = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    // the format field only: the whole file is read (and checked) by Prediction::read
    #[derive(serde::Deserialize)]
    struct Head {
        format: Option<String>,
    }
    match serde_json::from_slice::<Head>(&text) {
        Ok(Head { format: Some(f) }) if f == crate::predict::FORMAT => {
            Ok(InputKind::Prediction(path.to_path_buf()))
        }
        Ok(Head { format: Some(f) }) => {
            Err(unknown(path, format!("is a JSON file of format `{f}`")))
        }
        Ok(Head { format: None }) => Err(unknown(path, "is a JSON file without a `format` field")),
        Err(_) => Err(unknown(path, "is neither JSON nor a .trc file")),
    }
}
