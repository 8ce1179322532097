//! Loader of pose2sim projects (and of batches of them), with no conversion step.
//!
//! A **project** `<root>/` holds:
//! - `calibration/<one file>.toml`: the cameras ([`crate::data::pose2sim_calib`]);
//! - `pose/<camera>_json/<anything><frame number>.json`: OpenPose-format detections, one file per
//!   frame (pose2sim writes `cam01.0004.json`); the frame number is the last group of digits.
//!
//! Camera folders are paired with calibration tables the way pose2sim pairs them: sorted folder
//! names to sorted table names, one to one (a count mismatch is an error); the pairing is in the
//! load report. A **batch** is a folder whose sub-folders are trials (`Trial_1/pose/...`) sharing
//! the batch's `calibration/` (a trial with its own `calibration/` uses that); each trial is one
//! sequence, named by its folder. The frames are then assembled exactly as for Panoptic
//! ([`crate::data::panoptic::assemble_sequence`]); there is no 3D truth.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::data::calibration::CameraSelection;
use crate::data::frame::Dataset;
use crate::data::panoptic::{assemble_sequence, LoadOptions, LoadReport};
use crate::data::pose2sim_calib::{read_toml_calibration, TableCamera};
use crate::error::{Error, Result};
use crate::keypoint_sets::SetRule;

/// Whether `dir` is one pose2sim project: `calibration/` and `pose/` side by side.
pub fn is_project(dir: &Path) -> bool {
    dir.join("calibration").is_dir() && dir.join("pose").is_dir()
}

/// The trial folders under `root`: `root` itself if it is a project, else its sorted sub-folders
/// holding `pose/` and a calibration (their own `calibration/`, or `root`'s: a batch).
pub fn trial_dirs(root: &Path) -> Result<Vec<PathBuf>> {
    if is_project(root) {
        return Ok(vec![root.to_path_buf()]);
    }
    let mut trials = Vec::new();
    let shared = root.join("calibration").is_dir();
    for entry in std::fs::read_dir(root).map_err(|e| Error::io(root, e))? {
        let path = entry.map_err(|e| Error::io(root, e))?.path();
        if path.join("pose").is_dir() && (shared || path.join("calibration").is_dir()) {
            trials.push(path);
        }
    }
    trials.sort();
    if trials.is_empty() {
        return Err(Error::data(root, "calibration/, pose/", "not a pose2sim project (calibration/ and pose/ here) nor a batch (trials <trial>/pose/ below, with calibration/ here or in each trial)"));
    }
    Ok(trials)
}

/// The one calibration file a trial uses: its own `calibration/*.toml`, else its batch's.
pub fn calibration_file(trial: &Path) -> Result<PathBuf> {
    let own = trial.join("calibration");
    let dir = if own.is_dir() { own } else { trial.parent().map(|p| p.join("calibration")).unwrap_or(own) };
    let mut tomls = Vec::new();
    for entry in std::fs::read_dir(&dir).map_err(|e| Error::io(&dir, e))? {
        let path = entry.map_err(|e| Error::io(&dir, e))?.path();
        if path.is_file() && path.extension().is_some_and(|x| x == "toml") {
            tomls.push(path);
        }
    }
    tomls.sort();
    match tomls.len() {
        1 => Ok(tomls.remove(0)),
        0 => Err(Error::data(&dir, "*.toml", "no calibration file; expected exactly one (pose2sim's Calib_*.toml)")),
        _ => {
            let names: Vec<String> = tomls.iter().filter_map(|p| p.file_name()).map(|n| n.to_string_lossy().into_owned()).collect();
            Err(Error::data(&dir, "*.toml", format!("{} calibration files ({}); expected exactly one: move the others away", names.len(), names.join(", "))))
        }
    }
}

/// Frame number of a pose2sim keypoint file name: the last group of digits before `.json`
/// (`cam01.0004.json` -> 4, `cam01_000000000004_keypoints.json` -> 4). `None` for files that
/// are not `.json`; `Some(Err)` for a `.json` name without a frame number.
pub fn frame_number(file_name: &str) -> Option<std::result::Result<u32, String>> {
    let stem = file_name.strip_suffix(".json")?;
    let end = stem.rfind(|c: char| c.is_ascii_digit()).map(|i| i + 1);
    let Some(end) = end else { return Some(Err("no digits".into())) };
    let start = stem[..end].rfind(|c: char| !c.is_ascii_digit()).map_or(0, |i| i + 1);
    Some(stem[start..end].parse::<u32>().map_err(|e| format!("`{}`: {e}", &stem[start..end])))
}

/// The keypoint files of one camera folder by frame number; errors name the file whose frame
/// number does not parse, or the two files claiming one frame.
pub fn list_frames(dir: &Path) -> Result<BTreeMap<u32, PathBuf>> {
    let mut out = BTreeMap::new();
    for entry in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let entry = entry.map_err(|e| Error::io(dir, e))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        match frame_number(&name) {
            None => continue,
            Some(Err(why)) => {
                return Err(Error::data(entry.path(), "<file name>", format!("no frame number ({why}): expected <anything><frame number>.json, e.g. cam01.0004.json")))
            }
            Some(Ok(n)) => {
                crate::data::frame_files::require_regular(&entry.path())?;
                if let Some(prev) = out.insert(n, entry.path()) {
                    return Err(Error::data(dir, "<file name>", format!("two files for frame {n}: {} and {name}", prev.display())));
                }
            }
        }
    }
    Ok(out)
}

/// The camera folders of a trial's `pose/`, sorted by name.
pub fn camera_folders(trial: &Path) -> Result<Vec<PathBuf>> {
    let pose = trial.join("pose");
    let mut dirs = Vec::new();
    for entry in std::fs::read_dir(&pose).map_err(|e| Error::io(&pose, e))? {
        let path = entry.map_err(|e| Error::io(&pose, e))?.path();
        if path.is_dir() {
            dirs.push(path);
        }
    }
    dirs.sort();
    Ok(dirs)
}

/// Pairs sorted camera folders with sorted calibration tables, one to one, and keeps the
/// cameras `select` names (by calibration `name`).
pub fn pair(calib: &Path, tables: Vec<TableCamera>, folders: Vec<PathBuf>, trial: &Path, select: &CameraSelection) -> Result<Vec<(TableCamera, PathBuf)>> {
    let folder_name = |p: &PathBuf| p.file_name().map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    if tables.len() != folders.len() {
        let t: Vec<String> = tables.iter().map(|t| format!("[{}]", t.table)).collect();
        let f: Vec<String> = folders.iter().map(folder_name).collect();
        return Err(Error::data(
            trial.join("pose"),
            "<camera folders>",
            format!("{} camera folders ({}) but {} has {} camera tables ({}); pose2sim pairs them one to one", f.len(), f.join(", "), calib.display(), t.len(), t.join(", ")),
        ));
    }
    let pairs: Vec<(TableCamera, PathBuf)> = tables.into_iter().zip(folders).collect();
    let CameraSelection::Names(names) = select else { return Ok(pairs) };
    for n in names {
        if !pairs.iter().any(|(t, _)| &t.camera.name == n) {
            return Err(Error::data(calib, "cameras", format!("no camera named `{n}`")));
        }
    }
    Ok(pairs.into_iter().filter(|(t, _)| names.contains(&t.camera.name)).collect())
}

/// Loads a pose2sim project or batch (see the module docs).
pub fn load_project(root: &Path, opts: &LoadOptions) -> Result<(Dataset, LoadReport)> {
    let trials = trial_dirs(root)?;
    let mut data = Dataset { skeleton: opts.skeleton, sequences: Vec::new() };
    let mut report = LoadReport::default();
    for trial in &trials {
        let calib = calibration_file(trial)?;
        let tables = read_toml_calibration(&calib)?;
        let pairs = pair(&calib, tables, camera_folders(trial)?, trial, &opts.cameras)?;
        let mut cameras = Vec::with_capacity(pairs.len());
        let mut per_camera = Vec::with_capacity(pairs.len());
        let mut pairing = Vec::with_capacity(pairs.len());
        for (t, folder) in pairs {
            per_camera.push(list_frames(&folder)?);
            pairing.push(format!("{} -> [{}] {}", folder.file_name().unwrap_or_default().to_string_lossy(), t.table, t.camera.name));
            cameras.push(t.camera);
        }
        let name = trial.file_name().map_or_else(|| "trial".to_string(), |n| n.to_string_lossy().into_owned());
        // 25 keypoints are BODY_25 or BODY_25B here: pose2sim users run both
        let rule = SetRule::new(opts.keypoints, None);
        let (seq, mut rep) = assemble_sequence(name, cameras, &per_camera, None, rule, opts)?;
        rep.pairing = pairing;
        data.sequences.push(seq);
        report.absorb(rep);
    }
    report.layout = if trials.len() == 1 && trials[0] == root {
        format!("pose2sim project {} (calibration/ and pose/)", root.display())
    } else {
        let shared = trials.iter().filter(|t| !t.join("calibration").is_dir()).count();
        format!("pose2sim batch {} ({} trials, {shared} of them on the batch's calibration/)", root.display(), trials.len())
    };
    data.check()?;
    Ok((data, report))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_number_is_the_last_group_of_digits() {
        assert_eq!(frame_number("cam01.0004.json"), Some(Ok(4)));
        assert_eq!(frame_number("cam01_000000000012_keypoints.json"), Some(Ok(12)));
        assert_eq!(frame_number("17.json"), Some(Ok(17)));
        assert_eq!(frame_number("cam01.0004.txt"), None);
        assert!(matches!(frame_number("camera.json"), Some(Err(_))));
        assert!(matches!(frame_number("cam01.99999999999.json"), Some(Err(_))), "does not fit u32");
    }
}
