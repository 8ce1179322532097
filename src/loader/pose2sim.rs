//! Loader of pose2sim projects (and of batches of them), with no conversion step.
//!
//! The project or batch is found by [`crate::data::formats::pose2sim::layout::discover`], as pose2sim
//! finds it: trials at any depth, the calibration folder (any folder whose name holds `calib`,
//! a TOML or a Qualisys `.qca.txt`), `pose-associated/`, `pose-sync/` or `pose/`, the camera
//! folders and their frames (`cam01.0004.json`, `Static_cam_01.00000.json`: the frame number is
//! the last group of digits; other files are ignored and counted). Camera folders are paired
//! with calibration tables the way pose2sim pairs them: folders by the last number in their
//! name, tables in the file's order, one to one (a count mismatch is an error); the pairing is in
//! the load report. Each trial is one sequence; the frames are then assembled exactly as for
//! Panoptic ([`crate::loader::assemble_sequence`]); there is no 3D truth. With 25
//! keypoints per person (BODY_25 or BODY_25B) and no `keypoints` given, the trial's Config.toml
//! `[pose] pose_model` says which.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::data::formats::panoptic::calibration::CameraSelection;
use crate::data::formats::pose2sim::config::FromFile;
use crate::data::formats::pose2sim::layout::{
    discover, CalibrationFile, CameraDir, Discovery, Trial,
};
use crate::data::formats::pose2sim::toml_calib::TableCamera;
use crate::data::frame::Dataset;
use crate::error::{Error, Result};
use crate::keypoint_sets::{KeypointSet, SetRule};
use crate::loader::{assemble_sequence, LoadOptions, LoadReport};

/// Pairs the camera folders (in pose2sim's order) with the calibration's tables (in the file's
/// order), one to one, and keeps the cameras `select` names (by calibration `name`).
pub fn pair(
    calib: &Path,
    tables: Vec<TableCamera>,
    folders: Vec<CameraDir>,
    trial: &Path,
    select: &CameraSelection,
) -> Result<Vec<(TableCamera, CameraDir)>> {
    if tables.len() != folders.len() {
        let t: Vec<String> = tables.iter().map(|t| format!("[{}]", t.table)).collect();
        let f: Vec<&str> = folders.iter().map(|c| c.name.as_str()).collect();
        return Err(Error::data(
            trial.join("pose"),
            "<camera folders>",
            format!("{} camera folders ({}) but {} has {} camera tables ({}); pose2sim pairs them one to one", f.len(), f.join(", "), calib.display(), t.len(), t.join(", ")),
        ));
    }
    let pairs: Vec<(TableCamera, CameraDir)> = tables.into_iter().zip(folders).collect();
    let CameraSelection::Names(names) = select else { return Ok(pairs) };
    for n in names {
        if !pairs.iter().any(|(t, _)| &t.camera.name == n) {
            return Err(Error::data(calib, "cameras", format!("no camera named `{n}`")));
        }
    }
    Ok(pairs.into_iter().filter(|(t, _)| names.contains(&t.camera.name)).collect())
}

/// The set a trial's Config.toml names for 25-keypoint files (BODY_25 or BODY_25B), and a note
/// when it names a set mvlift does not read.
pub fn config_twenty_five(trial: &Trial) -> (Option<KeypointSet>, Option<String>) {
    let Some(model) = &trial.config.pose_model else { return (None, None) };
    match KeypointSet::from_name(&model.value) {
        Ok(set) => ((set.len() == 25).then_some(set), None),
        Err(_) => (None, Some(format!("{}: [pose] pose_model = '{}' is not a keypoint set mvlift reads; the files' length decides", model.file.display(), model.value))),
    }
}

/// What a trial's Config.toml `[pose] pose_model` contradicts, one line each: the keypoint set
/// given (`--keypoints`, `[data] keypoints`), which is the one used, or the files, whose length
/// decided (`read`: the widest set read from them; HALPE_26 named on files of 18 keypoints).
pub fn pose_model_notes(
    model: Option<&FromFile<String>>,
    given: Option<KeypointSet>,
    read: Option<KeypointSet>,
) -> Vec<String> {
    let Some(model) = model else { return Vec::new() };
    let Ok(named) = KeypointSet::from_name(&model.value) else { return Vec::new() };
    let said = format!("{}: [pose] pose_model = '{}'", model.file.display(), model.value);
    match (given, read) {
        (Some(g), _) if g != named => vec![format!(
            "{said} ({} keypoints) differs from the keypoint set given, {} ({} keypoints): the files were read as {}",
            named.len(),
            g.label(),
            g.len(),
            g.label()
        )],
        (None, Some(r)) if r.len() != named.len() => vec![format!(
            "{said} names {} keypoints a person, but the files hold {}: they were read by their length, as {}; correct pose_model (or the detections) if that is wrong",
            named.len(),
            r.len(),
            r.label()
        )],
        _ => Vec::new(),
    }
}

/// The calibration files and detection folders the dataset is made of, for the cache's key (and
/// the Config.toml files read).
pub fn source_paths(found: &Discovery) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for t in &found.trials {
        let mut paths = vec![t.calibration.path().to_path_buf(), t.pose_dir.clone()];
        if let Some(m) = &t.config.pose_model {
            paths.push(m.file.clone());
        }
        // a Qualisys file's binning factor comes from its session's Config.toml
        if let (CalibrationFile::Qualisys { file, .. }, Some(session)) =
            (&t.calibration, t.calibration.path().parent().and_then(Path::parent))
        {
            let config = session.join(crate::data::formats::pose2sim::config::CONFIG_FILE);
            if config.is_file() && file.is_file() {
                paths.push(config);
            }
        }
        for p in paths {
            if !out.contains(&p) {
                out.push(p);
            }
        }
    }
    out
}

/// Loads a pose2sim project or batch (see the module docs).
pub fn load_project(root: &Path, opts: &LoadOptions) -> Result<(Dataset, LoadReport)> {
    let found = discover(root)?;
    let mut data =
        Dataset { skeleton: opts.skeleton, markers: opts.markers, sequences: Vec::new() };
    let mut report = LoadReport::default();
    let mut notes = found.notes.clone();
    for trial in &found.trials {
        let calib = trial.calibration.path();
        let pairs = pair(
            calib,
            trial.calibration.read()?,
            trial.cameras.clone(),
            &trial.dir,
            &opts.cameras,
        )?;
        let mut cameras = Vec::with_capacity(pairs.len());
        let mut per_camera: Vec<BTreeMap<u32, PathBuf>> = Vec::with_capacity(pairs.len());
        let mut pairing = Vec::with_capacity(pairs.len());
        for (t, folder) in pairs {
            pairing.push(format!("{} -> [{}] {}", folder.name, t.table, t.camera.name));
            per_camera.push(folder.frames);
            cameras.push(t.camera);
        }
        crate::triangulate::rig::check_spread(&cameras, calib)?;
        notes.extend(crate::triangulate::rig::size_notes(&cameras, calib));
        let (twenty_five, note) = config_twenty_five(trial);
        notes.extend(note);
        let (seq, mut rep) = assemble_sequence(
            trial.name.clone(),
            cameras,
            &per_camera,
            None,
            SetRule::new(opts.keypoints, twenty_five),
            opts,
        )?;
        notes.extend(pose_model_notes(
            trial.config.pose_model.as_ref(),
            opts.keypoints,
            rep.keypoint_sets.get(&trial.name).copied(),
        ));
        rep.pairing = pairing;
        data.sequences.push(seq);
        report.absorb(rep);
    }
    let mut calibs: Vec<String> = Vec::new();
    for t in &found.trials {
        let c = t.calibration.describe();
        if !calibs.contains(&c) {
            calibs.push(c);
        }
    }
    let read_from: Vec<String> = found
        .trials
        .iter()
        .filter_map(|t| t.pose_dir.file_name())
        .map(|n| n.to_string_lossy().into_owned())
        .filter(|n| n != "pose")
        .collect();
    let from = if read_from.is_empty() {
        String::new()
    } else {
        format!("; detections from {} of them in pose-associated/ or pose-sync/", read_from.len())
    };
    report.layout = if found.project {
        format!("pose2sim project {} (calibration {}{from})", root.display(), calibs.join(", "))
    } else {
        format!(
            "pose2sim batch {} ({} trials; calibration {}{from})",
            root.display(),
            found.trials.len(),
            calibs.join(", ")
        )
    };
    // the discovery's and the calibrations' first, then each trial's own (from assembling it)
    notes.append(&mut report.notes);
    report.notes = notes;
    report.ignored_files = found.ignored_files;
    data.check()?;
    Ok((data, report))
}
