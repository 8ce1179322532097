//! The OpenPose folder `predict` reads: either one sub-folder per camera in the Panoptic layout
//! (`DIR/hd_00_03/*_%012d_keypoints.json`, the camera named by the folder), or a single folder
//! of keypoint files (one camera); or a pose2sim project with its calibration ([`project`]).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use crate::camera::Camera;
use crate::data::calibration::CameraSelection;
use crate::data::openpose::{list_frames, PersonKeypoints};
use crate::data::pose2sim;
use crate::data::pose2sim_calib::read_toml_calibration;
use crate::error::{Error, Result};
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
        self.camera.clone().unwrap_or_else(|| self.dir.file_name().map_or_else(|| "view".into(), |n| n.to_string_lossy().into_owned()))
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
        let set: BTreeSet<u32> = self.cameras.iter().flat_map(|c| c.frames.keys().copied()).collect();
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
    Ok(OpenPoseInput { root: dir.to_path_buf(), single: true, cameras: vec![CameraFolder { camera: camera_of(dir), dir: dir.to_path_buf(), frames }] })
}

/// Whether any detection has a hand keypoint (a body-and-hands skeleton's joints 18..).
pub fn has_hands(people: &[PersonKeypoints]) -> bool {
    people.iter().any(|d| d.vis.iter().skip(LEFT_HAND_OFFSET).any(|&v| v > 0.0))
}

/// The detection a camera without calibration contributes: among those the network can lift
/// (`liftable`: a visible root, and whatever else the input convention needs), the one with the
/// largest summed confidence (the nearest, most complete person).
pub fn most_confident(people: &[PersonKeypoints], liftable: impl Fn(&PersonKeypoints) -> bool) -> Option<usize> {
    people
        .iter()
        .enumerate()
        .filter(|(_, d)| liftable(d))
        .map(|(i, d)| (i, d.vis.iter().sum::<f32>()))
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(i, _)| i)
}

/// The camera folders of a pose2sim project (one trial: a batch is predicted trial by trial),
/// paired with its calibration's cameras as the loader pairs them; also the calibration file.
pub fn project(dir: &Path) -> Result<(OpenPoseInput, Vec<Camera>, PathBuf)> {
    let trials = pose2sim::trial_dirs(dir)?;
    let [trial] = trials.as_slice() else {
        return Err(Error::data(dir, "--data", format!("a batch of {} trials: predict one trial at a time (--data {})", trials.len(), trials[0].display())));
    };
    let calib = pose2sim::calibration_file(trial)?;
    let tables = read_toml_calibration(&calib)?;
    let pairs = pose2sim::pair(&calib, tables, pose2sim::camera_folders(trial)?, trial, &CameraSelection::default())?;
    let mut folders = Vec::with_capacity(pairs.len());
    let mut cameras = Vec::with_capacity(pairs.len());
    for (t, folder) in pairs {
        let frames = pose2sim::list_frames(&folder)?;
        folders.push(CameraFolder { camera: Some(t.camera.name.clone()), dir: folder, frames });
        cameras.push(t.camera);
    }
    if folders.iter().all(|f| f.frames.is_empty()) {
        return Err(Error::data(trial.join("pose"), "<file name>", "no keypoint files in any camera folder"));
    }
    let single = folders.len() == 1;
    Ok((OpenPoseInput { root: trial.clone(), single, cameras: folders }, cameras, calib))
}
