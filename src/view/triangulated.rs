//! A `mvlift triangulate` output as a scene: its Panoptic `body3DScene` files (read by
//! [`read_bodies`], one body per person with its id) or its TRC files (read by [`read_trc`], one
//! person each: `<seq>_P<id>.trc`, or `<seq>.trc` for one). Neither holds a calibration: with
//! `--calibration FILE` its cameras are drawn and a camera's view projects the 3D.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use rayon::prelude::*;

use crate::camera::Camera;
use crate::data::formats::calibration_file::read_any_calibration;
use crate::data::formats::panoptic::calibration::CameraSelection;
use crate::data::formats::panoptic::truth3d::read_bodies;
use crate::data::frame::Pose3d;
use crate::error::{Error, Result};
use crate::skeleton::{Skeleton, SkeletonKind};
use crate::triangulate::trc::{read_trc, TrcFile};
use crate::view::frames::PANOPTIC_HD_FPS;
use crate::view::kind::BODY3D_DIR;
use crate::view::scene::{Entry, FrameRate, Scene, SceneCamera, SceneSequence};
use crate::view::world::world_up;
use crate::view::ViewOptions;

/// pose2sim's markers that mvlift's COCO-18 body has no joint for, each drawn joined to the
/// joint pose2sim's skeleton trees hang it from (`Pose2Sim/skeletons.py`).
const EXTRA_BONES: [(&str, &str); 17] = [
    ("Hip", "RHip"),
    ("Hip", "LHip"),
    ("Hip", "Neck"),
    ("Head", "Neck"),
    ("Head", "Nose"),
    ("RAnkle", "RBigToe"),
    ("RBigToe", "RSmallToe"),
    ("RAnkle", "RHeel"),
    ("LAnkle", "LBigToe"),
    ("LBigToe", "LSmallToe"),
    ("LAnkle", "LHeel"),
    ("RWrist", "RThumb"),
    ("RWrist", "RIndex"),
    ("RWrist", "RPinky"),
    ("LWrist", "LThumb"),
    ("LWrist", "LIndex"),
    ("LWrist", "LPinky"),
];

/// The cameras of `--calibration`, all calibrated; none without it.
fn cameras(opts: &ViewOptions) -> Result<Vec<SceneCamera>> {
    let Some(path) = &opts.calibration else { return Ok(Vec::new()) };
    let cams = read_any_calibration(path, &CameraSelection::default())?;
    Ok(cams.into_iter().map(|camera| SceneCamera { camera, calibrated: true }).collect())
}

fn sequence(
    name: String,
    fps: FrameRate,
    cams: &[SceneCamera],
    skeleton: &Skeleton,
    entries: Vec<Entry>,
    opts: &ViewOptions,
) -> SceneSequence {
    let calibrated: Vec<&Camera> = cams.iter().map(|c| &c.camera).collect();
    let up = world_up(
        opts.up,
        skeleton,
        entries.iter().filter_map(|e| e.triangulated.as_ref()),
        &calibrated,
    );
    let mut s = SceneSequence { name, fps, cameras: cams.to_vec(), up: Some(up), entries };
    s.sort();
    s
}

/// The frame number of a `body3DScene_%08d.json` file name.
fn body3d_number(path: &Path) -> Option<u32> {
    path.file_name()?.to_str()?.strip_prefix("body3DScene_")?.strip_suffix(".json")?.parse().ok()
}

/// The `body3DScene` files of the sequence folders `dirs`.
pub fn body3d_scene(input: &Path, dirs: &[PathBuf], opts: &ViewOptions) -> Result<Scene> {
    let cams = cameras(opts)?;
    let skeleton = SkeletonKind::Body.skeleton();
    let fps = match opts.fps {
        Some(fps) => FrameRate { fps, from: "--fps".into() },
        None => FrameRate {
            fps: PANOPTIC_HD_FPS,
            from: "assumed: Panoptic's HD rate (body3DScene files carry none; --fps sets it)"
                .into(),
        },
    };
    let mut sequences = Vec::new();
    let mut notes = Vec::new();
    for dir in dirs {
        let body = dir.join(BODY3D_DIR);
        let mut files = Vec::new();
        for e in std::fs::read_dir(&body).map_err(|e| Error::io(&body, e))? {
            let p = e.map_err(|e| Error::io(&body, e))?.path();
            if let Some(n) = body3d_number(&p) {
                files.push((n, p));
            }
        }
        let read: Vec<Vec<Entry>> = files
            .par_iter()
            .map(|(n, p)| {
                Ok(read_bodies(p)?
                    .into_iter()
                    .enumerate()
                    .map(|(i, b)| Entry {
                        frame: *n,
                        person: b.id.and_then(|id| u32::try_from(id).ok()).unwrap_or(i as u32),
                        root: b.pose.has(skeleton.root).then(|| b.pose.joints[skeleton.root]),
                        triangulated: Some(b.pose),
                        ..Entry::default()
                    })
                    .collect())
            })
            .collect::<Result<_>>()?;
        if dir.join("hdHand3d").is_dir() {
            notes.push(format!(
                "{}: the hands (hdHand3d/) are not shown, only the bodies",
                dir.display()
            ));
        }
        let name = dir
            .file_name()
            .map_or_else(|| dir.display().to_string(), |n| n.to_string_lossy().into_owned());
        sequences.push(sequence(
            name,
            fps.clone(),
            &cams,
            &skeleton,
            read.into_iter().flatten().collect(),
            opts,
        ));
    }
    Ok(Scene {
        title: input.display().to_string(),
        kind: "triangulated 3D (body3DScene)".into(),
        skeleton,
        reference: None,
        notes,
        sequences,
    })
}

/// The skeleton of a TRC's markers: bones of COCO-18 and of [`EXTRA_BONES`] between markers it
/// has, rooted at the Neck (else the hip centre, else the first marker).
pub fn trc_skeleton(names: &[String]) -> Skeleton {
    let at = |n: &str| names.iter().position(|m| m == n);
    let body = Skeleton::coco18();
    let named = body.bones.iter().map(|&(a, b)| (body.joints[a].as_str(), body.joints[b].as_str()));
    let bones = named.chain(EXTRA_BONES).filter_map(|(a, b)| Some((at(a)?, at(b)?))).collect();
    Skeleton {
        name: "trc".into(),
        joints: names.to_vec(),
        bones,
        root: at("Neck").or(at("Hip")).unwrap_or(0),
    }
}

/// `<seq>_P<id>.trc` -> (seq, id); `<seq>.trc` -> (seq, 0).
fn trc_person(path: &Path) -> (String, u32) {
    let stem = path.file_stem().map_or_else(String::new, |s| s.to_string_lossy().into_owned());
    if let Some((seq, id)) = stem.rsplit_once("_P") {
        if let Ok(id) = id.parse() {
            return (seq.to_string(), id);
        }
    }
    (stem, 0)
}

/// The TRC files `files`, one person each; all must name the same markers.
pub fn trc_scene(input: &Path, files: &[PathBuf], opts: &ViewOptions) -> Result<Scene> {
    let cams = cameras(opts)?;
    let read: Vec<TrcFile> = files.par_iter().map(|f| read_trc(f)).collect::<Result<_>>()?;
    let names = &read[0].track.names;
    if let Some((f, _)) = files.iter().zip(&read).find(|(_, t)| &t.track.names != names) {
        return Err(Error::data(
            f,
            "markers",
            format!(
                "differ from those of {} ({}): view the files of one keypoint set at a time",
                files[0].display(),
                names.join(", ")
            ),
        ));
    }
    let skeleton = trc_skeleton(names);
    let mut by_seq: BTreeMap<String, (Vec<Entry>, FrameRate)> = BTreeMap::new();
    for (f, t) in files.iter().zip(&read) {
        let (seq, person) = trc_person(f);
        let fps = match opts.fps {
            Some(fps) => FrameRate { fps, from: "--fps".into() },
            None => FrameRate {
                fps: t.rate,
                from: format!("{}'s DataRate", f.file_name().unwrap_or_default().to_string_lossy()),
            },
        };
        let slot = by_seq.entry(seq).or_insert_with(|| (Vec::new(), fps));
        for (frame, markers) in &t.track.frames {
            if markers.iter().all(Option::is_none) {
                continue;
            }
            let pose = Pose3d {
                joints: markers.iter().map(|m| m.unwrap_or_default()).collect(),
                weight: markers.iter().map(|m| if m.is_some() { 1.0 } else { 0.0 }).collect(),
            };
            let root = pose.has(skeleton.root).then(|| pose.joints[skeleton.root]);
            slot.0.push(Entry {
                frame: *frame,
                person,
                root,
                triangulated: Some(pose),
                ..Entry::default()
            });
        }
    }
    let sequences = by_seq
        .into_iter()
        .map(|(name, (entries, fps))| sequence(name, fps, &cams, &skeleton, entries, opts))
        .collect();
    Ok(Scene {
        title: input.display().to_string(),
        kind: "triangulated 3D (TRC)".into(),
        skeleton,
        reference: None,
        notes: Vec::new(),
        sequences,
    })
}
