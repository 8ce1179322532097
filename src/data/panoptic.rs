//! Loader of a Panoptic Studio sequence folder (and of a dataset root holding several).
//!
//! A sequence folder `<root>/<seq>/` holds:
//! - `calibration_<seq>.json`: `cameras[]` with `name`, `type`, `resolution`, `panel`, `node`,
//!   `K` (3 x 3), `distCoef` (`k1, k2, p1, p2, k3`), `R` (3 x 3), `t` (3 x 1); world units cm,
//!   `x_cam = R X + t`;
//! - `openpose/hd_<name>/<anything>_%012d_keypoints.json`: the 2D detections (see
//!   [`crate::data::openpose`]), one folder per selected camera;
//! - optionally `hdPose3d_stage1_coco19/body3DScene_%08d.json` (`bodies[].joints19`: 19 x
//!   (x, y, z, c) in cm; `c <= 0.1` or an all-zero joint is missing) and
//!   `hdHand3d/handRecon3D_hd%08d.json` (`people[]` with `left_hand`/`right_hand` `landmarks`,
//!   63 numbers in cm, either hand may be absent).
//!
//! Frames are matched by number across cameras and the 3D files; centimetres become millimetres;
//! 2D is undistorted once here. The detections of a frame are matched into people across views
//! ([`crate::associate`]); each person seen by `min_views` cameras is one sample, its truth the 3D
//! body matched to it ([`crate::data::people`]); people get ids stable over the sequence
//! (tracking), and with `people = "one"` only the subject is kept.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use crate::camera::Camera;
use crate::data::frame::{Dataset, Pose3d, Sequence};
use crate::data::openpose::{self, DroppedKeypoints, PersonKeypoints};
use crate::associate::{People, TrackOptions};
use crate::data::people::{frame_people, match_truth, track_people, Found, TruthFile};
use crate::data::subject::SubjectOptions;
use crate::error::{Error, Result};
use crate::keypoint_sets::{KeypointSet, SetRule};
use crate::skeleton::{SkeletonKind, BODY_JOINTS, HAND_JOINTS, LEFT_HAND_OFFSET, RIGHT_HAND_OFFSET};

pub use crate::data::calibration::{read_calibration, CameraKind, CameraSelection};
pub use crate::data::panoptic3d::{read_bodies, read_hands, write_body3d, write_hands3d, Body3d, Hands3d, CM_TO_MM, MIN_CONFIDENCE_3D};

pub use crate::data::load_report::{LoadReport, Skipped};
pub use crate::data::people::TRUTH_MATCH_MM;

/// Which folder layout a dataset path holds (`[data] format`); `Auto` detects it (the
/// `layout` module next door does, and loads whichever it is).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum DataFormat {
    #[default]
    Auto,
    Panoptic,
    Pose2sim,
}

/// Settings of the loader.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LoadOptions {
    pub format: DataFormat,
    /// The detector's keypoint set; `None`: told by the body array's length (25 is BODY_25 in
    /// the Panoptic layout, and must be said in a pose2sim project: BODY_25 or BODY_25B).
    pub keypoints: Option<KeypointSet>,
    pub skeleton: SkeletonKind,
    pub cameras: CameraSelection,
    /// Fewest cameras with a detection of the subject for a frame to be kept.
    pub min_views: usize,
    /// Skip a frame whose files are bad (counted and reported) instead of failing.
    pub skip_bad_frames: bool,
    /// Read the 3D truth when the sequence has it.
    pub truth: bool,
    /// Everyone (`all`), or one subject per sequence (`one`).
    pub people: People,
    pub subject: SubjectOptions,
    pub track: TrackOptions,
    /// Keep the detector's keypoints the skeleton has no joint for (feet, head top...) after the
    /// skeleton's joints in every view, for TRC output ([`crate::data::markers`]); never set
    /// for training. Left out of the serialised options when false, so caches keep their keys.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub markers: bool,
}

impl LoadOptions {
    /// The extra keypoints each view holds after the skeleton's joints (none without `markers`).
    pub fn extras(&self) -> &'static [crate::data::markers::Extra] {
        if self.markers {
            crate::data::markers::extras(self.skeleton)
        } else {
            &[]
        }
    }

    /// Joints per view and pose: the skeleton's, and the extras.
    pub fn pose_len(&self) -> usize {
        self.skeleton.joints() + self.extras().len()
    }
}

impl Default for LoadOptions {
    fn default() -> Self {
        LoadOptions {
            format: DataFormat::Auto,
            keypoints: None,
            skeleton: SkeletonKind::Body,
            cameras: CameraSelection::default(),
            min_views: 2,
            skip_bad_frames: false,
            truth: true,
            people: People::All,
            subject: SubjectOptions::default(),
            track: TrackOptions::default(),
            markers: false,
        }
    }
}

/// Loads every sequence folder under `root` (a folder holding `calibration_<name>.json`), in name
/// order. If `root` is itself a sequence folder, loads just it.
pub fn load_dataset(root: &Path, opts: &LoadOptions) -> Result<(Dataset, LoadReport)> {
    let dirs = sequence_dirs(root)?;
    let mut data = Dataset { skeleton: opts.skeleton, markers: opts.markers, sequences: Vec::new() };
    let mut report = LoadReport::default();
    for dir in dirs {
        let (seq, rep) = load_sequence(&dir, opts)?;
        data.sequences.push(seq);
        report.absorb(rep);
    }
    data.check()?;
    Ok((data, report))
}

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
        return Err(Error::data(root, "calibration_<seq>.json", "no sequence folder here: expected <root>/<seq>/calibration_<seq>.json"));
    }
    Ok(dirs)
}

fn is_sequence_dir(dir: &Path) -> bool {
    seq_name(dir).is_some_and(|n| dir.join(format!("calibration_{n}.json")).is_file())
}

fn seq_name(dir: &Path) -> Option<String> {
    dir.file_name().and_then(|n| n.to_str()).map(str::to_string)
}

/// Loads one sequence folder (see the module docs).
pub fn load_sequence(dir: &Path, opts: &LoadOptions) -> Result<(Sequence, LoadReport)> {
    let name = seq_name(dir).ok_or_else(|| Error::data(dir, "<folder>", "not a folder name"))?;
    let calib_path = dir.join(format!("calibration_{name}.json"));
    if !calib_path.is_file() {
        return Err(Error::data(&calib_path, "cameras", "calibration file is missing"));
    }
    let cameras = read_calibration(&calib_path, &opts.cameras)?;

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
    assemble_sequence(name, cameras, &per_camera, truth, SetRule::new(opts.keypoints, Some(KeypointSet::Body25)), opts)
}

/// Reads and assembles the frames of one sequence, whatever its folder layout: `per_camera[c]`
/// maps frame numbers to camera `c`'s keypoint file; `truth`, when given, is the folders of the
/// Panoptic 3D body and hand files; `rule` decides each file's keypoint set, and the sets of a
/// sequence must be [`KeypointSet::compatible`]. Shared by the Panoptic and pose2sim loaders.
pub fn assemble_sequence(
    name: String,
    cameras: Vec<Camera>,
    per_camera: &[BTreeMap<u32, PathBuf>],
    truth: Option<(PathBuf, PathBuf)>,
    rule: SetRule,
    opts: &LoadOptions,
) -> Result<(Sequence, LoadReport)> {
    let frame_numbers: BTreeSet<u32> = per_camera.iter().flat_map(|m| m.keys().copied()).collect();
    let results: Vec<FrameOutcome> = frame_numbers
        .par_iter()
        .map(|&n| {
            let files: Vec<Option<&PathBuf>> = per_camera.iter().map(|m| m.get(&n)).collect();
            let truth_files = truth.as_ref().map(|(body_dir, hand_dir)| {
                (body_dir.join(format!("body3DScene_{n:08}.json")), hand_dir.join(format!("handRecon3D_hd{n:08}.json")))
            });
            load_frame(n, &cameras, &files, truth_files.as_ref(), rule, opts)
        })
        .collect();

    let mut report = LoadReport { sequences: 1, ..LoadReport::default() };
    let mut found = Vec::new();
    // the first file's set, its camera and frame: every other file must agree with it
    let mut first_set: Option<(KeypointSet, usize, u32)> = None;
    for (n, outcome) in frame_numbers.iter().zip(results) {
        match outcome {
            Err(e) if opts.skip_bad_frames => report.skipped.push(Skipped { sequence: name.clone(), frame: *n, reason: e.to_string() }),
            Err(e) => return Err(e),
            Ok(f) => {
                for (c, set) in f.sets.iter().enumerate().filter_map(|(c, s)| s.map(|s| (c, s))) {
                    let &mut (first, fc, ff) = first_set.get_or_insert((set, c, *n));
                    let widest = report.keypoint_sets.entry(name.clone()).or_insert(set);
                    if set.len() > widest.len() {
                        *widest = set;
                    }
                    if !set.compatible(first) {
                        return Err(Error::data(
                            &per_camera[c][n],
                            "pose_keypoints_2d",
                            format!("{} keypoints, but camera {} frame {ff} is {}: one keypoint set per sequence", set.label(), cameras[fc].name, first.label()),
                        ));
                    }
                }
                for (cam, d) in cameras.iter().zip(&f.dropped) {
                    if *d != DroppedKeypoints::default() {
                        report.dropped_keypoints.entry(cam.name.clone()).or_default().add(*d);
                    }
                }
                report.multi_person_frames += f.multi_person as usize;
                report.rejected_views += f.rejected;
                report.merged_joints += f.merged;
                if f.people.is_empty() {
                    report.too_few_views += 1;
                } else {
                    found.push(f.people);
                }
            }
        }
    }
    let (samples, tracked) = track_people(found, opts.people, &opts.track);
    report.people = tracked.people;
    report.others_dropped = tracked.others_dropped;
    // truth bodies of each frame number, less those matched to a sample kept
    let mut bodies_left: BTreeMap<u32, usize> = BTreeMap::new();
    let mut frames = Vec::with_capacity(samples.len());
    for (f, file) in samples {
        report.views += f.views.len();
        match file {
            TruthFile::NotRead => {}
            TruthFile::Missing => report.truth_missing += 1,
            TruthFile::Bodies(n) => {
                let left = bodies_left.entry(f.frame).or_insert(n);
                if f.truth.is_some() {
                    *left -= 1;
                } else if n > 0 {
                    report.truth_unmatched += 1;
                }
            }
        }
        frames.push(f);
    }
    let unmatched: usize = bodies_left.values().sum();
    if unmatched > 0 {
        report.truth_bodies_unmatched.insert(name.clone(), unmatched);
    }
    report.frames = frames.len();
    Ok((Sequence { name, cameras, frames }, report))
}
struct FrameResult {
    /// The frame's people seen by `min_views` cameras (empty: the frame is dropped).
    people: Vec<Found>,
    multi_person: bool,
    rejected: usize,
    merged: usize,
    /// Per camera slot.
    dropped: Vec<DroppedKeypoints>,
    /// Per camera slot: the file's keypoint set (`None`: no file, or no body in it).
    sets: Vec<Option<KeypointSet>>,
}

type FrameOutcome = Result<FrameResult>;

fn load_frame(n: u32, cameras: &[Camera], files: &[Option<&PathBuf>], truth: Option<&(PathBuf, PathBuf)>, rule: SetRule, opts: &LoadOptions) -> FrameOutcome {
    let mut people: Vec<Vec<PersonKeypoints>> = Vec::with_capacity(cameras.len());
    let mut dropped = vec![DroppedKeypoints::default(); cameras.len()];
    let mut sets = vec![None; cameras.len()];
    for (((cam, file), drop), set) in cameras.iter().zip(files).zip(&mut dropped).zip(&mut sets) {
        people.push(match file {
            Some(p) => {
                let text = std::fs::read_to_string(p).map_err(|e| Error::io(p, e))?;
                let (people, d, s) = openpose::parse_keypoints_with(&text, p, opts.skeleton, cam, rule, opts.extras())?;
                (*drop, *set) = (d, s);
                people
            }
            None => Vec::new(),
        });
    }
    let multi_person = people.iter().any(|p| p.len() > 1);
    let cams: Vec<&Camera> = cameras.iter().collect();
    let (mut found, rejected, merged) = frame_people(n, &cams, &people, opts.min_views, &opts.subject);
    if let (Some((body_file, hand_file)), false) = (truth, found.is_empty()) {
        attach_truth(&mut found, body_file, hand_file, opts)?;
    }
    Ok(FrameResult { people: found, multi_person, rejected, merged, dropped, sets })
}

/// Each person's 3D truth: the body of `body_file` matched to it ([`match_truth`]), with its
/// hands from `hand_file` (matched by `id`) for a skeleton with hands; as long as the loaded
/// poses (the extra markers' slots missing).
fn attach_truth(found: &mut [Found], body_file: &Path, hand_file: &Path, opts: &LoadOptions) -> Result<()> {
    if !body_file.is_file() {
        found.iter_mut().for_each(|f| f.truth_file = TruthFile::Missing);
        return Ok(());
    }
    let bodies = read_bodies(body_file)?;
    let hands = if opts.skeleton.has_hands() && hand_file.is_file() { read_hands(hand_file)? } else { Vec::new() };
    let matched = match_truth(&bodies, &found.iter().map(|f| f.body.as_slice()).collect::<Vec<_>>());
    for (f, m) in found.iter_mut().zip(matched) {
        f.truth_file = if bodies.is_empty() { TruthFile::Missing } else { TruthFile::Bodies(bodies.len()) };
        let Some(b) = m.map(|m| &bodies[m]) else { continue };
        let mut pose = Pose3d::missing(opts.pose_len());
        pose.joints[..BODY_JOINTS].copy_from_slice(&b.pose.joints);
        pose.weight[..BODY_JOINTS].copy_from_slice(&b.pose.weight);
        if let Some(h) = hands.iter().find(|h| h.id.is_some() && h.id == b.id) {
            for (offset, hand) in [(LEFT_HAND_OFFSET, &h.left), (RIGHT_HAND_OFFSET, &h.right)] {
                if let Some(hand) = hand {
                    pose.joints[offset..offset + HAND_JOINTS].copy_from_slice(&hand.joints);
                    pose.weight[offset..offset + HAND_JOINTS].copy_from_slice(&hand.weight);
                }
            }
        }
        f.frame.truth = Some(pose);
        f.frame.truth_id = b.id;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn camera_selection_parses() {
        assert_eq!("hd".parse::<CameraSelection>().unwrap(), CameraSelection::default());
        assert_eq!("00_01, 00_02".parse::<CameraSelection>().unwrap(), CameraSelection::Names(vec!["00_01".into(), "00_02".into()]));
        let toml_hd: LoadOptions = serde_json::from_str(r#"{"cameras": "hd"}"#).unwrap();
        assert_eq!(toml_hd.cameras, CameraSelection::default());
        let named: LoadOptions = serde_json::from_str(r#"{"cameras": ["00_03"]}"#).unwrap();
        assert_eq!(named.cameras, CameraSelection::Names(vec!["00_03".into()]));
    }
}
