//! Where a pose2sim project or batch keeps its trials, calibration and detections, found the way
//! pose2sim finds them. This is the one discovery of every command: the loader
//! (`loader::pose2sim`) and `mvlift predict` both read what [`discover`] returns.
//!
//! - **Trials.** A trial is a folder holding `pose/`: the root itself (a project), or any folder
//!   below it at any depth (a batch: pose2sim 0.8's session / participant / trial, or 0.9's
//!   session / trial). A folder beside the trials without `pose/`, or one holding a `Config.toml`
//!   (pose2sim's mark of a level) with no trial in it, is skipped and said in the notes.
//! - **Calibration**: the session's folder whose name holds `calib`, as pose2sim finds it
//!   ([`crate::data::formats::pose2sim::calibration`]): a TOML, or a Qualisys `.qca.txt` converted as
//!   pose2sim's calibration step does.
//! - **Detections** (same function): the camera folders are `pose/`'s sub-folders whose name
//!   holds `json`, ordered by the last number in their name (`sort_stringlist_by_last_number`);
//!   their files are read from `pose-associated/<camera>/` when that holds every camera folder,
//!   else `pose-sync/<camera>/`, else `pose/<camera>/` (pose2sim 0.9's order; 0.8 has no
//!   `pose-sync/`). A frame is a regular file named `*.json` (pose2sim's `fnmatch '*.json'`);
//!   anything else there (`*.json.old` copies, notes) is ignored and counted.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::data::formats::pose2sim::calibration::{
    calib_dirs, name_of, sub_dirs, trial_calibration,
};
pub use crate::data::formats::pose2sim::calibration::{is_calib_name, CalibrationFile};
use crate::data::formats::pose2sim::config::{
    trial_config, unmatched_entries, FromFile, TrialConfig, CONFIG_FILE,
};
use crate::error::{Error, Result};

/// The folders a trial's detections may be read from, in pose2sim's order of preference.
pub const POSE_DIRS: [&str; 3] = ["pose-associated", "pose-sync", "pose"];

/// How deep below the batch's top folder trials are looked for (pose2sim's deepest is 2).
const MAX_DEPTH: usize = 8;

/// How many file names a note lists before "...".
const SHOWN: usize = 3;

/// One camera's folder of keypoint files.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraDir {
    /// The folder's name under `pose/` (`cam01_json`).
    pub name: String,
    /// The folder read (under `pose-associated/`, `pose-sync/` or `pose/`).
    pub dir: PathBuf,
    /// Frame number -> file.
    pub frames: BTreeMap<u32, PathBuf>,
}

/// One trial: a sequence.
#[derive(Debug, Clone, PartialEq)]
pub struct Trial {
    pub dir: PathBuf,
    /// The sequence's name: the folder's, or its path below the batch when two share a name.
    pub name: String,
    pub calibration: CalibrationFile,
    /// The folder the detections are read from (`pose-associated/`, `pose-sync/` or `pose/`).
    pub pose_dir: PathBuf,
    /// In pose2sim's order (by the last number of the folder name).
    pub cameras: Vec<CameraDir>,
    /// What its Config.toml files say.
    pub config: TrialConfig,
}

/// A pose2sim project (one trial at the root) or batch, as found.
#[derive(Debug, Clone, PartialEq)]
pub struct Discovery {
    pub root: PathBuf,
    /// The root itself is the one trial.
    pub project: bool,
    /// Sorted by path.
    pub trials: Vec<Trial>,
    /// Counted warnings: what was skipped or ignored, and why.
    pub notes: Vec<String>,
    /// Files in camera folders that are not JSON frames.
    pub ignored_files: usize,
}

/// The trial folders under `root` (module docs), and the folders skipped as trials without `pose/`.
fn find_trials(root: &Path) -> Result<(Vec<PathBuf>, Vec<PathBuf>)> {
    if root.join("pose").is_dir() {
        return Ok((vec![root.to_path_buf()], Vec::new()));
    }
    let mut trials = Vec::new();
    let mut levels_without_pose = Vec::new();
    let mut stack = vec![(root.to_path_buf(), 0)];
    while let Some((dir, depth)) = stack.pop() {
        for sub in sub_dirs(&dir)? {
            if is_calib_name(&name_of(&sub)) {
                continue;
            }
            if sub.join("pose").is_dir() {
                trials.push(sub);
            } else if depth + 1 < MAX_DEPTH {
                if sub.join(CONFIG_FILE).is_file() {
                    levels_without_pose.push(sub.clone());
                }
                stack.push((sub, depth + 1));
            }
        }
    }
    trials.sort();
    let holds_trial = |d: &Path| trials.iter().any(|t| t.starts_with(d));
    // a Config.toml level with no trial in it and no deeper level: a trial without pose/
    let mut skipped: Vec<PathBuf> = levels_without_pose
        .iter()
        .filter(|d| {
            !holds_trial(d) && !levels_without_pose.iter().any(|o| o != *d && o.starts_with(d))
        })
        .cloned()
        .collect();
    // and the trials' siblings without pose/ (none of them holding a trial)
    let mut parents: Vec<&Path> = trials.iter().filter_map(|t| t.parent()).collect();
    parents.dedup();
    for p in parents {
        for sib in sub_dirs(p)? {
            if !is_calib_name(&name_of(&sib))
                && !holds_trial(&sib)
                && !skipped.iter().any(|s| sib.starts_with(s) || s.starts_with(&sib))
            {
                skipped.push(sib);
            }
        }
    }
    skipped.sort();
    Ok((trials, skipped))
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

/// pose2sim's order of camera folders: by the last number in the name (then by name; pose2sim
/// cannot read a name without digits, which goes last here).
fn last_number(name: &str) -> Option<u64> {
    let end = name.rfind(|c: char| c.is_ascii_digit())? + 1;
    let start = name[..end].rfind(|c: char| !c.is_ascii_digit()).map_or(0, |i| i + 1);
    name[start..end].parse().ok()
}

/// The camera folder names of a trial (`pose/`'s sub-folders holding `json`), in pose2sim's
/// order, and the folder the frames are read from.
fn camera_names(trial: &Path, notes: &mut Vec<String>) -> Result<(Vec<String>, PathBuf)> {
    let pose = trial.join("pose");
    let (mut names, mut other) = (Vec::new(), Vec::new());
    for d in sub_dirs(&pose)? {
        let n = name_of(&d);
        if n.contains("json") {
            names.push(n);
        } else {
            other.push(n);
        }
    }
    if !other.is_empty() {
        notes.push(format!("{}: {} folders in pose/ without `json` in their name are not camera folders (pose2sim's rule) and were not read: {}", trial.display(), other.len(), other.join(", ")));
    }
    if names.is_empty() {
        return Err(Error::data(&pose, "<camera folders>", "no camera folder: pose2sim reads the sub-folders whose name holds `json` (cam01_json, ...)"));
    }
    names.sort_by(|a, b| {
        last_number(a)
            .unwrap_or(u64::MAX)
            .cmp(&last_number(b).unwrap_or(u64::MAX))
            .then_with(|| a.cmp(b))
    });
    for candidate in &POSE_DIRS[..2] {
        let dir = trial.join(candidate);
        if !dir.is_dir() {
            continue;
        }
        let missing: Vec<&String> = names.iter().filter(|n| !dir.join(n).is_dir()).collect();
        if missing.is_empty() {
            return Ok((names, dir));
        }
        let m: Vec<&str> = missing.iter().map(|s| s.as_str()).collect();
        notes.push(format!("{}: {candidate}/ lacks {}: not read (pose2sim too reads it only with every camera folder of pose/)", trial.display(), m.join(", ")));
    }
    Ok((names, pose))
}

/// The frames of one camera folder, and the names of the files that are not JSON frames.
/// Errors name a `.json` file without a frame number, or two files claiming one frame.
pub fn camera_frames(dir: &Path) -> Result<(BTreeMap<u32, PathBuf>, Vec<String>)> {
    let mut frames = BTreeMap::new();
    let mut ignored = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let entry = entry.map_err(|e| Error::io(dir, e))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        // a regular file (a FIFO or a socket named like a frame would block the reader)
        let regular = entry.path().metadata().is_ok_and(|m| m.is_file());
        match frame_number(&name).filter(|_| regular) {
            None => ignored.push(name),
            Some(Err(why)) => {
                return Err(Error::data(entry.path(), "<file name>", format!("no frame number ({why}): expected <anything><frame number>.json, e.g. cam01.0004.json")))
            }
            Some(Ok(n)) => {
                if let Some(prev) = frames.insert(n, entry.path()) {
                    return Err(Error::data(dir, "<file name>", format!("two files for frame {n}: {} and {name}", prev.display())));
                }
            }
        }
    }
    ignored.sort();
    Ok((frames, ignored))
}

/// The error for a `pose-associated/` (or `pose-sync/`) that holds every camera folder, so is
/// the one read, but no frame in any of them: named as the cause, with what `pose/` holds.
fn empty_preferred(trial: &Path, read: &Path, cameras: &[CameraDir]) -> Result<Error> {
    let mut in_pose = 0;
    for c in cameras {
        let dir = trial.join("pose").join(&c.name);
        if dir.is_dir() {
            in_pose += camera_frames(&dir)?.0.len();
        }
    }
    let name = read.file_name().map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    let what = if in_pose == 0 {
        "and neither do pose/'s: there are no detections yet (run pose2sim's pose estimation)"
            .to_string()
    } else {
        format!("while pose/'s hold {in_pose} frames: rerun the pose2sim step that writes {name}/, or move {name}/ away to read pose/")
    };
    Ok(Error::data(
        read,
        "<camera folders>",
        format!(
            "holds every camera folder of pose/, so its detections are the ones read (pose2sim's order: pose-associated/, pose-sync/, pose/), but none of its camera folders holds a JSON frame, {what}"
        ),
    ))
}

/// One trial's calibration, camera folders and frames.
fn read_trial(root: &Path, dir: PathBuf, out: &mut Discovery) -> Result<Trial> {
    let calibration = trial_calibration(root, &dir)?;
    let (names, pose_dir) = camera_names(&dir, &mut out.notes)?;
    let mut cameras = Vec::with_capacity(names.len());
    let mut ignored = Vec::new();
    for name in names {
        let cam_dir = pose_dir.join(&name);
        let (frames, skipped) = camera_frames(&cam_dir)?;
        if frames.is_empty() {
            out.notes.push(format!(
                "{}: camera folder {} holds no JSON frame: its camera contributes no view",
                dir.display(),
                cam_dir.display()
            ));
        }
        ignored.extend(skipped.into_iter().map(|f| format!("{name}/{f}")));
        cameras.push(CameraDir { name, dir: cam_dir, frames });
    }
    if pose_dir != dir.join("pose") && cameras.iter().all(|c| c.frames.is_empty()) {
        return Err(empty_preferred(&dir, &pose_dir, &cameras)?);
    }
    if !ignored.is_empty() {
        let more = if ignored.len() > SHOWN { ", ..." } else { "" };
        out.notes.push(format!(
            "{}: ignored {} files in the camera folders that are not JSON frames (*.json.old, notes): {}{more}",
            dir.display(),
            ignored.len(),
            ignored[..ignored.len().min(SHOWN)].join(", ")
        ));
        out.ignored_files += ignored.len();
    }
    let config = trial_config(root, &dir)?;
    // `.` or `..` given as the project: its real folder's name
    let name = dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .or_else(|| {
            dir.canonicalize()
                .ok()
                .and_then(|c| c.file_name().map(|n| n.to_string_lossy().into_owned()))
        })
        .unwrap_or_else(|| "trial".into());
    Ok(Trial { name, dir, calibration, pose_dir, cameras, config })
}

/// Whether `root` holds something of a pose2sim project (a `pose/` or a calibration folder or a
/// `Config.toml` here, or a trial below), so that [`discover`]'s error is the one to show.
pub fn looks_like(root: &Path) -> bool {
    let here = root.join("pose").is_dir()
        || root.join(CONFIG_FILE).is_file()
        || calib_dirs(root).is_ok_and(|d| !d.is_empty());
    here || find_trials(root).is_ok_and(|(t, _)| !t.is_empty())
}

/// Finds the pose2sim project or batch under `root` (module docs). An error says what is there
/// and what is missing.
pub fn discover(root: &Path) -> Result<Discovery> {
    crate::data::formats::frame_files::check_root(root, "--data")?;
    let (dirs, skipped) = find_trials(root)?;
    if dirs.is_empty() {
        let why = match calib_dirs(root)?.first() {
            Some(c) => format!("a calibration folder ({}) but no trial: no pose/ folder here or in the folders below (pose2sim's trials hold pose/<camera>_json/)", name_of(c)),
            None => "not a pose2sim project (calibration/ and pose/ here) nor a batch (trials <trial>/pose/ below, with a calibration folder here or in each trial)".into(),
        };
        return Err(Error::data(root, "calibration/, pose/", why));
    }
    let mut out = Discovery {
        root: root.to_path_buf(),
        project: dirs.len() == 1 && dirs[0] == root,
        trials: Vec::new(),
        notes: Vec::new(),
        ignored_files: 0,
    };
    if !skipped.is_empty() {
        let names: Vec<String> = skipped
            .iter()
            .map(|d| d.strip_prefix(root).unwrap_or(d).display().to_string())
            .collect();
        out.notes.push(format!(
            "{} folders beside the trials hold no pose/ and were skipped: {}",
            skipped.len(),
            names.join(", ")
        ));
    }
    let mut excluded = Vec::new();
    let mut lists: Vec<FromFile<Vec<String>>> = Vec::new();
    for dir in dirs.clone() {
        // pose2sim leaves a batch's trials out when a Config.toml above lists them
        let config = trial_config(root, &dir)?;
        if let Some(ex) = config.exclude_from_batch.as_ref().filter(|ex| !lists.contains(ex)) {
            lists.push(ex.clone());
        }
        if dir != root && config.excludes(&dir) {
            excluded.push(dir.strip_prefix(root).unwrap_or(&dir).display().to_string());
            continue;
        }
        let trial = read_trial(root, dir, &mut out)?;
        out.trials.push(trial);
    }
    if !excluded.is_empty() {
        out.notes.push(format!(
            "{} trials left out as the Config.toml's [project] exclude_from_batch lists them: {}",
            excluded.len(),
            excluded.join(", ")
        ));
    }
    for ex in &lists {
        let unmatched = unmatched_entries(ex, &dirs);
        if !unmatched.is_empty() {
            out.notes.push(format!(
                "{}: [project] exclude_from_batch has {} entries naming no trial here, which leave nothing out: {} (the trials are: {})",
                ex.file.display(),
                unmatched.len(),
                unmatched.join(", "),
                dirs.iter().map(|d| d.strip_prefix(root).unwrap_or(d).display().to_string()).collect::<Vec<_>>().join(", ")
            ));
        }
    }
    if out.trials.is_empty() {
        return Err(Error::data(
            root,
            "[project] exclude_from_batch",
            format!("every trial is excluded ({})", excluded.join(", ")),
        ));
    }
    // two trials of one name (P01/T01, P02/T01): named by their path below the batch
    let names: Vec<String> = out.trials.iter().map(|t| t.name.clone()).collect();
    for t in &mut out.trials {
        if names.iter().filter(|n| **n == t.name).count() > 1 {
            let rel = t.dir.strip_prefix(root).unwrap_or(&t.dir);
            t.name = rel
                .components()
                .map(|c| c.as_os_str().to_string_lossy().into_owned())
                .collect::<Vec<_>>()
                .join("_");
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn camera_folders_sort_by_their_last_number() {
        let mut names = vec!["cam10_json", "cam2_json", "cam_01_json", "json"];
        names.sort_by(|a, b| {
            last_number(a)
                .unwrap_or(u64::MAX)
                .cmp(&last_number(b).unwrap_or(u64::MAX))
                .then_with(|| a.cmp(b))
        });
        assert_eq!(names, ["cam_01_json", "cam2_json", "cam10_json", "json"]);
        assert!(
            is_calib_name("S00_Calibration") && is_calib_name("calib") && !is_calib_name("pose")
        );
    }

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
