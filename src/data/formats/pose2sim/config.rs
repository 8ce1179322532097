//! The few keys of pose2sim's `Config.toml` files that say how to read a project:
//! `[pose] pose_model` (the detector's keypoint set: BODY_25 or BODY_25B for 25 keypoints),
//! `[project] frame_rate`, `[project] exclude_from_batch` and
//! `[calibration.convert.qualisys] binning_factor`.
//!
//! A batch holds one `Config.toml` per level (session, participant, trial); pose2sim merges them
//! key by key, the deeper level winning (`read_config_files` and `recursive_update` in
//! `Pose2Sim/Pose2Sim.py`). Here every `Config.toml` from the batch's top folder down to the
//! trial is read in that order, the last value of a key kept. A trial given alone also takes its
//! participant's and session's (`..` and `../..`) when both exist, as pose2sim's trial level
//! does. Nothing else of these files is read: mvlift's own settings stay in its config.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// The name of pose2sim's configuration file at every level.
pub const CONFIG_FILE: &str = "Config.toml";

/// A value and the file it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct FromFile<T> {
    pub value: T,
    pub file: PathBuf,
}

/// What a trial's merged Config.toml files say.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TrialConfig {
    /// `[pose] pose_model`, e.g. `BODY_25B`.
    pub pose_model: Option<FromFile<String>>,
    /// `[project] frame_rate` in frames per second (`auto`, which newer pose2sim reads from the
    /// videos, is left out).
    pub frame_rate: Option<FromFile<f64>>,
    /// `[project] exclude_from_batch`: trials a batch run leaves out, by their path below the
    /// session (`'S00_P00_Participant/S00_P00_T00_StaticTrial'`) or their folder name.
    pub exclude_from_batch: Option<FromFile<Vec<String>>>,
}

/// The folders whose Config.toml apply to `trial` under the batch's top folder `root`, from the
/// top down.
fn config_levels(root: &Path, trial: &Path) -> Vec<PathBuf> {
    let mut levels: Vec<PathBuf> =
        trial.ancestors().take_while(|p| p.starts_with(root)).map(Path::to_path_buf).collect();
    if trial == root {
        // pose2sim's trial level: `../../Config.toml` and `../Config.toml`, when both are there
        let abs = trial.canonicalize().unwrap_or_else(|_| trial.to_path_buf());
        let up: Vec<PathBuf> = abs.ancestors().skip(1).take(2).map(Path::to_path_buf).collect();
        if up.len() == 2 && up.iter().all(|d| d.join(CONFIG_FILE).is_file()) {
            levels.extend(up);
        }
    }
    levels.reverse();
    levels
}

/// Reads one Config.toml as a TOML table; an error names the file and the syntax error.
pub fn read_table(file: &Path) -> Result<toml::Table> {
    let text = std::fs::read_to_string(file).map_err(|e| Error::io(file, e))?;
    text.parse().map_err(|e: toml::de::Error| Error::data(file, "(TOML syntax)", e.to_string()))
}

/// The value at `path` (`["pose", "pose_model"]`) of a table, if every step is there.
fn lookup<'a>(t: &'a toml::Table, path: &[&str]) -> Option<&'a toml::Value> {
    let (last, tables) = path.split_last()?;
    let mut at = t;
    for key in tables {
        at = at.get(*key)?.as_table()?;
    }
    at.get(*last)
}

/// The merged keys of every Config.toml applying to `trial` (module docs).
pub fn trial_config(root: &Path, trial: &Path) -> Result<TrialConfig> {
    let mut out = TrialConfig::default();
    for dir in config_levels(root, trial) {
        let file = dir.join(CONFIG_FILE);
        if !file.is_file() {
            continue;
        }
        let t = read_table(&file)?;
        match lookup(&t, &["pose", "pose_model"]) {
            None => {}
            Some(toml::Value::String(s)) => {
                out.pose_model = Some(FromFile { value: s.clone(), file: file.clone() })
            }
            Some(v) => {
                return Err(Error::data(
                    &file,
                    "[pose] pose_model",
                    format!("`{v}` is not a string (e.g. 'BODY_25B')"),
                ))
            }
        }
        match lookup(&t, &["project", "exclude_from_batch"]) {
            None => {}
            Some(toml::Value::Array(a)) => {
                let names: Option<Vec<String>> =
                    a.iter().map(|v| v.as_str().map(str::to_string)).collect();
                let value = names.ok_or_else(|| {
                    Error::data(&file, "[project] exclude_from_batch", "not a list of trial paths")
                })?;
                out.exclude_from_batch = Some(FromFile { value, file: file.clone() });
            }
            Some(v) => {
                return Err(Error::data(
                    &file,
                    "[project] exclude_from_batch",
                    format!("`{v}` is not a list of trial paths"),
                ))
            }
        }
        match lookup(&t, &["project", "frame_rate"]) {
            None | Some(toml::Value::String(_)) => {}
            Some(v) => match v.as_float().or_else(|| v.as_integer().map(|i| i as f64)) {
                Some(f) if f.is_finite() && f > 0.0 => {
                    out.frame_rate = Some(FromFile { value: f, file: file.clone() })
                }
                _ => {
                    return Err(Error::data(
                        &file,
                        "[project] frame_rate",
                        format!("`{v}` is not a positive frame rate"),
                    ))
                }
            },
        }
    }
    Ok(out)
}

impl TrialConfig {
    /// Whether the batch leaves `trial` out: pose2sim compares the list with the trial's path
    /// relative to the folder it runs in (`read_config_files`, session level) or, at the
    /// participant level, with its folder name; here with its path below the folder of the
    /// Config.toml that holds the list, and with its name.
    pub fn excludes(&self, trial: &Path) -> bool {
        let Some(ex) = &self.exclude_from_batch else { return false };
        ex.value.iter().any(|e| names_trial(ex, e, trial))
    }
}

/// Whether the entry `e` of the exclude list `ex` names `trial` (see [`TrialConfig::excludes`]).
fn names_trial(ex: &FromFile<Vec<String>>, e: &str, trial: &Path) -> bool {
    let base = ex.file.parent().unwrap_or(Path::new(""));
    let e = PathBuf::from(e.trim_end_matches('/'));
    trial.strip_prefix(base).is_ok_and(|rel| rel == e) || trial.file_name() == Some(e.as_os_str())
}

/// The entries of the exclude list `ex` that name none of `trials` (a typo, a trial renamed or
/// deleted: it leaves nothing out).
pub fn unmatched_entries<'a>(ex: &'a FromFile<Vec<String>>, trials: &[PathBuf]) -> Vec<&'a str> {
    ex.value
        .iter()
        .filter(|e| !trials.iter().any(|t| names_trial(ex, e, t)))
        .map(String::as_str)
        .collect()
}

/// pose2sim's Qualisys binning factor: `[calibration.convert.qualisys] binning_factor` of the
/// Config.toml in `session` (the folder holding the calibration folder, where pose2sim's
/// calibration step runs), 1 when there is none.
pub fn binning_factor(session: &Path) -> Result<f64> {
    let file = session.join(CONFIG_FILE);
    if !file.is_file() {
        return Ok(1.0);
    }
    let t = read_table(&file)?;
    match lookup(&t, &["calibration", "convert", "qualisys", "binning_factor"]) {
        None => Ok(1.0),
        Some(v) => match v.as_float().or_else(|| v.as_integer().map(|i| i as f64)) {
            Some(b) if b.is_finite() && b > 0.0 => Ok(b),
            _ => Err(Error::data(
                &file,
                "[calibration.convert.qualisys] binning_factor",
                format!("`{v}` is not a positive number"),
            )),
        },
    }
}
