//! The Panoptic Studio layout: a dataset root holding sequence folders `<root>/<seq>/`, each with
//! its calibration, OpenPose detections and optional 3D truth. Each sequence folder holds:
//! - `calibration_<seq>.json`: `cameras[]` with `name`, `type`, `resolution`, `panel`, `node`,
//!   `K` (3 x 3), `distCoef` (`k1, k2, p1, p2, k3`), `R` (3 x 3), `t` (3 x 1); world units cm,
//!   `x_cam = R X + t`;
//! - `openpose/hd_<name>/<anything>_%012d_keypoints.json`: the 2D detections (see
//!   [`crate::data::formats::openpose`]), one folder per selected camera;
//! - optionally `hdPose3d_stage1_coco19/body3DScene_%08d.json` (`bodies[].joints19`: 19 x
//!   (x, y, z, c) in cm; `c <= 0.1` or an all-zero joint is missing) and
//!   `hdHand3d/handRecon3D_hd%08d.json` (`people[]` with `left_hand`/`right_hand` `landmarks`,
//!   63 numbers in cm, either hand may be absent).
//!
//! Here: which folders are sequences ([`sequence_dirs`]); the calibration reader
//! ([`calibration`]); the 3D truth's reader and writer ([`truth3d`]). Loading a sequence into
//! frames is the loader's (`loader::panoptic`).

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

pub mod calibration;
pub mod truth3d;

/// The sequence folders of a dataset root, sorted; `root` alone if it is a sequence folder.
pub fn sequence_dirs(root: &Path) -> Result<Vec<PathBuf>> {
    if is_sequence_dir(root) {
        return Ok(vec![root.to_path_buf()]);
    }
    let mut dirs = Vec::new();
    for entry in std::fs::read_dir(root).map_err(|e| Error::io(root, e))? {
        let path = entry.map_err(|e| Error::io(root, e))?.path();
        if path.is_dir() && is_sequence_dir(&path) {
            dirs.push(path);
        }
    }
    dirs.sort();
    if dirs.is_empty() {
        return Err(Error::data(
            root,
            "calibration_<seq>.json",
            "no sequence folder here: expected <root>/<seq>/calibration_<seq>.json",
        ));
    }
    Ok(dirs)
}

fn is_sequence_dir(dir: &Path) -> bool {
    seq_name(dir).is_some_and(|n| dir.join(format!("calibration_{n}.json")).is_file())
}

/// A folder's name, which is its sequence's name.
pub fn seq_name(dir: &Path) -> Option<String> {
    dir.file_name().and_then(|n| n.to_str()).map(str::to_string)
}
