//! The OpenPose folder `predict` reads: either one sub-folder per camera in the Panoptic layout
//! (`DIR/hd_00_03/*_%012d_keypoints.json`, the camera named by the folder), or a single folder
//! of keypoint files (one camera); or a pose2sim project with its calibration ([`project`]),
//! found by the loader's discovery ([`crate::data::formats::pose2sim::layout`]), not by code of its own.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use crate::camera::Camera;
use crate::data::formats::openpose::{list_frames, PersonKeypoints};
use crate::data::formats::panoptic::calibration::CameraSelection;
use crate::data::formats::pose2sim::layout as pose2sim_layout;
use crate::error::{Error, Result};
use crate::keypoint_sets::KeypointSet;
use crate::loader::pose2sim;
use crate::skeleton::LEFT_HAND_OFFSET;

/// One camera's keypoint files.
#[derive(Debug, Clone)]
pub struct CameraFolder {
    /// Camera name: `00_03` for a folder `hd_00_03`; a single folder not named `hd_<camera>` has
    /// none.
    pub camera: Option<String>,
    pub dir: PathBuf,
    /// Frame number -> file.
    pub frames: BTreeMap<u32, PathBuf>,
}

impl CameraFolder {
    /// The name written in the output: the camera, else the folder's name.
    pub fn label(&self) -> String {
        self.camera.clone().unwrap_or_else(|| {
            self.dir.file_name().map_or_else(|| "view".into(), |n| n.to_string_lossy().into_owned())
        })
    }
}

/// How the folder is laid out.
#[derive(Debug, Clone)]
pub struct OpenPoseInput {
    pub root: PathBuf,
    /// True for one folder of keypoint files (no fusion possible).
    pub single: bool,
    /// Sorted by camera name.  // (C)
    pub cameras: Vec<CameraFolder>,
}

impl OpenPoseInput {
    /// Every frame number that some camera has, in order.
    pub fn frame_numbers(&self) -> Vec<u32> {
        let set: BTreeSet<u32> =
            self.cameras.iter().flat_map(|c| c.frames.keys().copied()).collect();
        set.into_iter().collect()
    }

    /// Number of keypoint files.
    pub fn files(&self) -> usize {
        self.cameras.iter().map(|c| c.frames.len()).sum()
    }
}

/// The camera name of a folder called `hd_<camera>`.
fn camera_of(dir: &Path) -> Option<String> {
    let name = dir.file_name()?.to_str()?;
    name.strip_prefix("hd_").filter(|c| !c.is_empty()).map(str::to_string)
}

/// Finds the layout of `dir`: `hd_<camera>` sub-folders holding keypoint files, else keypoint
/// files in `dir` itself. Errors when there are none.
pub fn discover(dir: &Path) -> Result<OpenPoseInput> {
    if !dir.is_dir() {
        return Err(Error::data(dir, "--openpose", "not a folder: expected OpenPose output (hd_<camera>/*_keypoints.json, or a folder of *_keypoints.json)"));
    }
    let mut cameras = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let path = entry.map_err(|e| Error::io(dir, e))?.path();
        if !path.is_dir() {
            continue;
        }
        if let Some(camera) = camera_of(&path) {
            let frames = list_frames(&path)?;
            if !frames.is_empty() {
                cameras.push(CameraFolder { camera: Some(camera), dir: path, frames });
            }
        }
    }
    if !cameras.is_empty() {
        cameras.sort_by(|a, b| a.camera.cmp(&b.camera));
        return Ok(OpenPoseInput { root: dir.to_path_buf(), single: false, cameras });
    }
    let frames = list_frames(dir)?;
    if frames.is_empty() {
        return Err(Error::data(
            dir,
            "<file name>",
            "no OpenPose keypoint files (`<anything>_%012d_keypoints.json`) here nor in hd_<camera> sub-folders",
        ));
    }
    Ok(OpenPoseInput {
        root: dir.to_path_buf(),
        single: true,
        cameras: vec![CameraFolder { camera: camera_of(dir), dir: dir.to_path_buf(), frames }],
    })
}

/// Whether any detection has a hand keypoint (a body-and-hands skeleton's joints 18..).
pub fn has_hands(people: &[PersonKeypoints]) -> bool {
    people.iter().any(|d| d.vis.iter().skip(LEFT_HAND_OFFSET).any(|&v| v > 0.0))
}

/// The detection a camera without calibration contributes: among those the network can lift
/// (`liftable`: a visible root, and whatever else the input convention needs), the one with the
/// largest summed confidence (the nearest, most complete person).
pub fn most_confident(
    people: &[PersonKeypoints],
    liftable: impl Fn(&PersonKeypoints) -> bool,
) -> Option<usize> {
    people
        .iter()
        .enumerate()
        .filter(|(_, d)| liftable(d))
        .map(|(i, d)| (i, d.vis.iter().sum::<f32>()))
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(i, _)| i)
}

/// A pose2sim project, as the loader finds it ([`pose2sim_layout::discover`]).
pub struct Project {
    pub input: OpenPoseInput,
    /// The calibration's camera of each folder of `input`.
    pub cameras: Vec<Camera>,
    pub calibration: PathBuf,
    /// The set its Config.toml names for 25-keypoint files (BODY_25 or BODY_25B).
    pub twenty_five: Option<KeypointSet>,
    /// Its Config.toml's `[pose] pose_model`, said when the files or `--keypoints` contradict it.
    pub pose_model: Option<crate::data::formats::pose2sim::config::FromFile<String>>,
    /// What the discovery skipped or ignored, for the user.
    pub notes: Vec<String>,
}

/// The camera folders of a pose2sim project (one trial: a batch is predicted trial by trial),
/// paired with its calibration's cameras as the loader pairs them, found by the loader's own
/// discovery (the calibration folder, `pose-associated/`, ignored files...).
pub fn project(dir: &Path) -> Result<Project> {
    let found = pose2sim_layout::discover(dir)?;
    let [trial] = found.trials.as_slice() else {
        let list: Vec<String> = found.trials.iter().map(|t| t.dir.display().to_string()).collect();
        return Err(Error::data(
            dir,
            "--data",
            format!(
                "a batch of {} trials: predict one trial at a time (--data {})",
                found.trials.len(),
                list.join(" or --data ")
            ),
        ));
    };
    let calib = trial.calibration.path().to_path_buf();
    let pairs = pose2sim::pair(
        &calib,
        trial.calibration.read()?,
        trial.cameras.clone(),
        &trial.dir,
        &CameraSelection::default(),
    )?;
    let mut folders = Vec::with_capacity(pairs.len());
    let mut cameras = Vec::with_capacity(pairs.len());
    for (t, folder) in pairs {
        folders.push(CameraFolder {
            camera: Some(t.camera.name.clone()),
            dir: folder.dir,
            frames: folder.frames,
        });
        cameras.push(t.camera);
    }
    if folders.iter().all(|f| f.frames.is_empty()) {
        return Err(Error::data(
            &trial.pose_dir,
            "<file name>",
            "no keypoint files in any camera folder",
        ));
    }
    let (twenty_five, note) = pose2sim::config_twenty_five(trial);
    let mut notes = found.notes.clone();
    notes.extend(note);
    let single = folders.len() == 1;
    Ok(Project {
        input: OpenPoseInput { root: trial.dir.clone(), single, cameras: folders },
        cameras,
        calibration: calib,
        twenty_five,
        pose_model: trial.config.pose_model.clone(),
        notes,
    })
}

/// One person of one frame to lift, identified: (frame, person id, views `(camera slot,
/// detection)`); what `predict` lifts and [`super::up`] reads.
pub type Identified = (u32, u32, Vec<(usize, PersonKeypoints)>);
