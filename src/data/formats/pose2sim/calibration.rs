//! Where a pose2sim trial's calibration is, found as pose2sim finds it (`triangulate_all` in
//! `Pose2Sim/triangulation.py`): the first folder whose name holds `calib` (any case:
//! `calibration/`, `S00_Calibration/`) in the trial's session folder, and in it the one `*.toml`
//! or, without one, a Qualisys `*.qca.txt` ([`crate::data::formats::qualisys`]). The session is
//! `trial/../..` when it holds a `Config.toml` (pose2sim 0.8), `trial/..` (0.9), else the folder
//! pose2sim was started in. Here: the first of `trial/../..` and `trial/..` (inside the batch, or
//! above a trial given alone) that holds both a `Config.toml` and such a folder; else the nearest
//! folder from the trial up to the batch's top folder that holds one (never above the folder
//! given otherwise: unrelated folders there may hold `calib` in their name).

use std::path::{Path, PathBuf};

use crate::data::formats::pose2sim::config::{binning_factor, CONFIG_FILE};
use crate::data::formats::pose2sim::toml_calib::{read_toml_calibration, TableCamera};
use crate::data::formats::qualisys::read_qca;
use crate::error::{Error, Result};

/// A trial's calibration file.
#[derive(Debug, Clone, PartialEq)]
pub enum CalibrationFile {
    /// pose2sim / anipose TOML.
    Toml(PathBuf),
    /// Qualisys `.qca.txt`, with the binning factor of the session's Config.toml.
    Qualisys { file: PathBuf, binning: f64 },
}

impl CalibrationFile {
    pub fn path(&self) -> &Path {
        match self {
            Self::Toml(p) | Self::Qualisys { file: p, .. } => p,
        }
    }

    /// Its cameras, in the order pose2sim pairs them with the camera folders.
    pub fn read(&self) -> Result<Vec<TableCamera>> {
        match self {
            Self::Toml(p) => read_toml_calibration(p),
            Self::Qualisys { file, binning } => read_qca(file, *binning),
        }
    }

    /// The file and, for Qualisys, how it is read.
    pub fn describe(&self) -> String {
        match self {
            Self::Toml(p) => p.display().to_string(),
            Self::Qualisys { file, binning } => format!("{} (Qualisys, converted as pose2sim's calibration step does, binning factor {binning})", file.display()),
        }
    }
}

/// Whether a folder name marks a calibration folder, as pose2sim tests it (`'calib' in c.lower()`).
pub fn is_calib_name(name: &str) -> bool {
    name.to_lowercase().contains("calib")
}

pub(crate) fn name_of(p: &Path) -> String {
    p.file_name().map_or_else(|| p.display().to_string(), |n| n.to_string_lossy().into_owned())
}

/// The sub-folders of `dir`, sorted; hidden ones (`.git`) left out.
pub(crate) fn sub_dirs(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let path = entry.map_err(|e| Error::io(dir, e))?.path();
        if path.is_dir() && !name_of(&path).starts_with('.') {
            out.push(path);
        }
    }
    out.sort();
    Ok(out)
}

pub(crate) fn calib_dirs(dir: &Path) -> Result<Vec<PathBuf>> {
    Ok(sub_dirs(dir)?.into_iter().filter(|d| is_calib_name(&name_of(d))).collect())
}

/// The session folder of `trial` and its calibration folder (module docs).
fn find_calibration(root: &Path, trial: &Path) -> Result<PathBuf> {
    // a trial given alone may belong to a session above it: climb from its real path
    let alone = trial == root;
    let here = if alone {
        trial.canonicalize().map_err(|e| Error::io(trial, e))?
    } else {
        trial.to_path_buf()
    };
    let inside = |d: &Path| alone || d.starts_with(root);
    // pose2sim: the session is `../..` (0.8) or `..` (0.9) when it holds a Config.toml
    for up in [2, 1] {
        if let Some(d) =
            here.ancestors().nth(up).filter(|d| inside(d) && d.join(CONFIG_FILE).is_file())
        {
            if !calib_dirs(d)?.is_empty() {
                return pick_calib_dir(d);
            }
        }
    }
    // else the nearest folder holding one, as if pose2sim were started there (never above the
    // folder given, where unrelated folders may hold `calib` in their name)
    let searched: Vec<&Path> = trial.ancestors().take_while(|d| d.starts_with(root)).collect();
    for d in &searched {
        if !calib_dirs(d)?.is_empty() {
            return pick_calib_dir(d);
        }
    }
    let places: Vec<String> = searched.iter().map(|d| d.display().to_string()).collect();
    Err(Error::data(
        trial,
        "calibration folder",
        format!(
            "none found: pose2sim takes a folder whose name holds `calib` (calibration/, S00_Calibration/) in the session folder (the trial's, or `..` or `../..` when a Config.toml is there); there is none in {}",
            places.join(", ")
        ),
    ))
}

/// The calibration folder among `session`'s: the only one, or the only one holding a file.
fn pick_calib_dir(session: &Path) -> Result<PathBuf> {
    let mut dirs = calib_dirs(session)?;
    if dirs.len() > 1 {
        let with_file: Vec<PathBuf> = dirs
            .iter()
            .filter(|d| {
                calibration_candidates(d).is_ok_and(|(t, q)| !t.is_empty() || !q.is_empty())
            })
            .cloned()
            .collect();
        if with_file.len() != 1 {
            let names: Vec<String> = dirs.iter().map(|d| name_of(d)).collect();
            return Err(Error::data(session, "calibration folder", format!("{} folders whose name holds `calib` ({}); pose2sim would take any one of them: keep one", dirs.len(), names.join(", "))));
        }
        dirs = with_file;
    }
    Ok(dirs.remove(0))
}

/// The `*.toml` and `*.qca.txt*` files of a calibration folder, sorted.
fn calibration_candidates(dir: &Path) -> Result<(Vec<PathBuf>, Vec<PathBuf>)> {
    let (mut tomls, mut qcas) = (Vec::new(), Vec::new());
    for entry in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let path = entry.map_err(|e| Error::io(dir, e))?.path();
        let name = name_of(&path);
        if !path.is_file() {
            continue;
        }
        if name.ends_with(".toml") {
            tomls.push(path);
        } else if name.contains(".qca.txt") {
            qcas.push(path);
        }
    }
    tomls.sort();
    qcas.sort();
    Ok((tomls, qcas))
}

/// The calibration file of a calibration folder: its one TOML, else its one Qualisys file.
fn calibration_file(dir: &Path) -> Result<CalibrationFile> {
    let (mut tomls, mut qcas) = calibration_candidates(dir)?;
    let names = |v: &[PathBuf]| v.iter().map(|p| name_of(p)).collect::<Vec<_>>().join(", ");
    match (tomls.len(), qcas.len()) {
        (1, _) => Ok(CalibrationFile::Toml(tomls.remove(0))),
        (0, 1) => {
            let session = dir.parent().unwrap_or(dir);
            Ok(CalibrationFile::Qualisys { file: qcas.remove(0), binning: binning_factor(session)? })
        }
        (0, 0) => Err(Error::data(dir, "*.toml", "no calibration file; expected exactly one (pose2sim's Calib_*.toml, or a Qualisys Calib.qca.txt that pose2sim converts)")),
        (0, n) => Err(Error::data(dir, "*.qca.txt", format!("{n} Qualisys files ({}) and no TOML; expected exactly one: move the others away", names(&qcas)))),
        (n, _) => Err(Error::data(dir, "*.toml", format!("{n} calibration files ({}); expected exactly one: move the others away", names(&tomls)))),
    }
}

/// The calibration file of `trial`, in the batch whose top folder is `root` (module docs).
pub fn trial_calibration(root: &Path, trial: &Path) -> Result<CalibrationFile> {
    calibration_file(&find_calibration(root, trial)?)
}
