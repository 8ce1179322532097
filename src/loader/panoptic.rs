//! Loader of a Panoptic Studio sequence folder (and of a dataset root holding several); the
//! layout is [`crate::data::formats::panoptic`]'s.
//!
//! Frames are matched by number across cameras and the 3D files; centimetres become millimetres;
//! 2D is undistorted once here. The detections of a frame are matched into people across views
//! ([`crate::associate`]); each person seen by `min_views` cameras is one sample, its truth the 3D
//! body matched to it ([`crate::loader::people`]); people get ids stable over the sequence
//! (tracking), and with `people = "one"` only the subject is kept.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::data::formats::openpose;
use crate::data::formats::panoptic::calibration::read_calibration;
use crate::data::formats::panoptic::{seq_name, sequence_dirs};
use crate::data::frame::{Dataset, Sequence};
use crate::error::{Error, Result};
use crate::keypoint_sets::{KeypointSet, SetRule};
use crate::loader::{assemble_sequence, LoadOptions, LoadReport};

/// Loads every sequence folder under `root` (a folder holding `calibration_<name>.json`), in name
/// order. If `root` is itself a sequence folder, loads just it.
pub fn load_dataset(root: &Path, opts: &LoadOptions) -> Result<(Dataset, LoadReport)> {
    let dirs = sequence_dirs(root)?;
    let mut data =
        Dataset { skeleton: opts.skeleton, markers: opts.markers, sequences: Vec::new() };
    let mut report = LoadReport::default();
    for dir in dirs {
        let (seq, rep) = load_sequence(&dir, opts)?;
        data.sequences.push(seq);
        report.absorb(rep);
    }
    data.check()?;
    Ok((data, report))
}

/// Loads one sequence folder (see the module docs).
pub fn load_sequence(dir: &Path, opts: &LoadOptions) -> Result<(Sequence, LoadReport)> {
    let name = seq_name(dir).ok_or_else(|| Error::data(dir, "<folder>", "not a folder name"))?;
    let calib_path = dir.join(format!("calibration_{name}.json"));
    if !calib_path.is_file() {
        return Err(Error::data(&calib_path, "cameras", "calibration file is missing"));
    }
    let cameras = read_calibration(&calib_path, &opts.cameras)?;
    crate::triangulate::rig::check_spread(&cameras, &calib_path)?;
    let size_notes = crate::triangulate::rig::size_notes(&cameras, &calib_path);

    // per camera: frame number -> keypoints file
    let mut per_camera: Vec<BTreeMap<u32, PathBuf>> = Vec::with_capacity(cameras.len());
    for cam in &cameras {
        let folder = dir.join("openpose").join(openpose::folder_name(&cam.name));
        if !folder.is_dir() {
            return Err(Error::data(
                &folder,
                format!("cameras[name = {}]", cam.name),
                "camera has no detections folder; run OpenPose on its HD video into it, or select cameras by name",
            ));
        }
        per_camera.push(openpose::list_frames(&folder)?);
    }
    let body_dir = dir.join("hdPose3d_stage1_coco19");
    let truth = (opts.truth && body_dir.is_dir()).then(|| (body_dir, dir.join("hdHand3d")));
    let (seq, mut report) = assemble_sequence(
        name,
        cameras,
        &per_camera,
        truth,
        SetRule::new(opts.keypoints, Some(KeypointSet::Body25)),
        opts,
    )?;
    report.notes.extend(size_notes);
    Ok((seq, report))
}
