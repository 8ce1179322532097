//! The frames of one sequence, whatever its folder layout ([`assemble_sequence`], shared by the
//! Panoptic and pose2sim loaders): each frame's detection files read and undistorted, its people
//! found across views ([`crate::loader::people`]), matched to the 3D truth when there is some,
//! and tracked over the sequence.

use rayon::prelude::*;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use crate::camera::Camera;
use crate::data::formats::openpose::{self, DroppedKeypoints, PersonKeypoints};
use crate::data::formats::panoptic::truth3d::{read_bodies, read_hands};
use crate::data::frame::{Pose3d, Sequence};
use crate::error::{Error, Result};
use crate::keypoint_sets::{KeypointSet, SetRule};
use crate::loader::people::{frame_people, match_truth, track_people, Found, TruthFile};
use crate::loader::{LoadOptions, LoadReport, Skipped};
use crate::skeleton::{BODY_JOINTS, HAND_JOINTS, LEFT_HAND_OFFSET, RIGHT_HAND_OFFSET};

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
                (
                    body_dir.join(format!("body3DScene_{n:08}.json")),
                    hand_dir.join(format!("handRecon3D_hd{n:08}.json")),
                )
            });
            load_frame(n, &cameras, &files, truth_files.as_ref(), rule, opts)
        })
        .collect();

    let mut report = LoadReport { sequences: 1, ..LoadReport::default() };
    let mut found = Vec::new();
    // per camera slot: the frames whose file holds someone
    let mut seeing = vec![0usize; cameras.len()];
    // the first file's set, its camera and frame: every other file must agree with it
    let mut first_set: Option<(KeypointSet, usize, u32)> = None;
    for (n, outcome) in frame_numbers.iter().zip(results) {
        match outcome {
            Err(e) if opts.skip_bad_frames => report.skipped.push(Skipped {
                sequence: name.clone(),
                frame: *n,
                reason: e.to_string(),
            }),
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
                for (c, &seen) in f.seen.iter().enumerate() {
                    seeing[c] += seen as usize;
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
    report.notes.extend(unseen_notes(&name, &cameras, per_camera, &seeing, &frames, opts));
    Ok((Sequence { name, cameras, frames }, report))
}

/// One line per camera of sequence `name` that gives no view to any sample (saying whether its
/// files hold no one at all, or people no other camera agreed on), and one when the sequence
/// gives no sample at all.
fn unseen_notes(
    name: &str,
    cameras: &[Camera],
    per_camera: &[BTreeMap<u32, PathBuf>],
    seeing: &[usize],
    frames: &[crate::data::frame::MultiViewFrame],
    opts: &LoadOptions,
) -> Vec<String> {
    let mut notes = Vec::new();
    if frames.is_empty() && !per_camera.iter().all(BTreeMap::is_empty) {
        let frames_seen = per_camera.iter().map(BTreeMap::len).max().unwrap_or(0);
        notes.push(format!(
            "sequence {name}: no one is seen by {} or more cameras in any of its {frames_seen} frames: it gives no sample",
            opts.min_views
        ));
        return notes;
    }
    let mut views = vec![0usize; cameras.len()];
    for v in frames.iter().flat_map(|f| &f.views) {
        views[v.camera] += 1;
    }
    for (c, cam) in cameras.iter().enumerate() {
        let files = per_camera[c].len();
        if views[c] > 0 || files == 0 {
            continue;
        }
        let folder = per_camera[c]
            .values()
            .next()
            .and_then(|p| p.parent())
            .map_or(String::new(), |d| format!(" ({})", d.display()));
        notes.push(if seeing[c] == 0 {
            format!("sequence {name}: camera {}{folder} sees no one in any of its {files} files (every `people` list empty): it gives no view", cam.name)
        } else {
            format!("sequence {name}: camera {}{folder} detects people in {} of its {files} files, but none of them is seen by another camera where its calibration says: it gives no view (check its calibration and its folder's pairing)", cam.name, seeing[c])
        });
    }
    notes
}
struct FrameResult {
    /// The frame's people seen by `min_views` cameras (empty: the frame is dropped).
    people: Vec<Found>,
    multi_person: bool,
    /// Per camera slot: whether its file holds someone.
    seen: Vec<bool>,
    rejected: usize,
    merged: usize,
    /// Per camera slot.
    dropped: Vec<DroppedKeypoints>,
    /// Per camera slot: the file's keypoint set (`None`: no file, or no body in it).
    sets: Vec<Option<KeypointSet>>,
}

type FrameOutcome = Result<FrameResult>;

fn load_frame(
    n: u32,
    cameras: &[Camera],
    files: &[Option<&PathBuf>],
    truth: Option<&(PathBuf, PathBuf)>,
    rule: SetRule,
    opts: &LoadOptions,
) -> FrameOutcome {
    let mut people: Vec<Vec<PersonKeypoints>> = Vec::with_capacity(cameras.len());
    let mut dropped = vec![DroppedKeypoints::default(); cameras.len()];
    let mut sets = vec![None; cameras.len()];
    for (((cam, file), drop), set) in cameras.iter().zip(files).zip(&mut dropped).zip(&mut sets) {
        people.push(match file {
            Some(p) => {
                let text = std::fs::read_to_string(p).map_err(|e| Error::io(p, e))?;
                let read = openpose::ReadOptions {
                    rule,
                    extras: opts.extras(),
                    ..openpose::ReadOptions::new(opts.skeleton, cam)
                };
                let parsed = openpose::parse_keypoints(&text, p, &read)?;
                (*drop, *set) = (parsed.dropped, parsed.set);
                parsed.people
            }
            None => Vec::new(),
        });
    }
    let multi_person = people.iter().any(|p| p.len() > 1);
    let seen = people.iter().map(|p| !p.is_empty()).collect();
    let cams: Vec<&Camera> = cameras.iter().collect();
    let (mut found, rejected, merged) =
        frame_people(n, &cams, &people, opts.min_views, &opts.subject);
    if let (Some((body_file, hand_file)), false) = (truth, found.is_empty()) {
        attach_truth(&mut found, body_file, hand_file, opts)?;
    }
    Ok(FrameResult { people: found, multi_person, seen, rejected, merged, dropped, sets })
}

/// Each person's 3D truth: the body of `body_file` matched to it ([`match_truth`]), with its
/// hands from `hand_file` (matched by `id`) for a skeleton with hands; as long as the loaded
/// poses (the extra markers' slots missing).
fn attach_truth(
    found: &mut [Found],
    body_file: &Path,
    hand_file: &Path,
    opts: &LoadOptions,
) -> Result<()> {
    if !body_file.is_file() {
        found.iter_mut().for_each(|f| f.truth_file = TruthFile::Missing);
        return Ok(());
    }
    let bodies = read_bodies(body_file)?;
    let hands = if opts.skeleton.has_hands() && hand_file.is_file() {
        read_hands(hand_file)?
    } else {
        Vec::new()
    };
    let matched =
        match_truth(&bodies, &found.iter().map(|f| f.body.as_slice()).collect::<Vec<_>>());
    for (f, m) in found.iter_mut().zip(matched) {
        f.truth_file =
            if bodies.is_empty() { TruthFile::Missing } else { TruthFile::Bodies(bodies.len()) };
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
