//! Lifting OpenPose detections with a trained checkpoint (`mvlift predict`).
//!
//! Every view's 2D pose is lifted to a root-relative 3D pose in its camera's frame (mm): alone,
//! or for a model with a `window` from the person's track in that camera around it
//! ([`windows`]; a view without a track is lifted with every neighbour missing, and said so).
//! With a Panoptic calibration the 2D is first undistorted with each camera's lens, the people
//! of each frame are matched across views ([`crate::associate::associate`]) and followed over
//! the frames (ids from [`crate::associate::track`]), and for every person the root is
//! triangulated and the views' lifts are fused in the world frame ([`fuse::fuse`]:
//! `W_fused = mean_i R_i^T X_i + root`); with `people = one` only the subject is kept
//! ([`crate::associate::subject`]'s rule). Without a calibration the 2D is taken as already
//! undistorted, people cannot be matched across views, and per file the most confident person
//! with a visible root is lifted.
//!
//! Frames in which no view has the subject's root visible (or, for `pose_scale` input, no view a
//! measurable pose size) are skipped and counted; so are calibrated frames where no subject is
//! agreed on by two views. Everything is checked before anything is written.

pub mod fuse;
pub mod input;
pub mod lifter;
pub mod output;
mod people;
pub mod up;
mod windows;

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use glam::{Mat3, Vec2};
use rayon::prelude::*;

use crate::associate::hypothesis::SubjectOptions;
use crate::associate::{People, TrackOptions};
use crate::backend_select::BackendArgs;
use crate::camera::Camera;
use crate::data::batching::normalize::InputNorm;
use crate::data::batching::up::UpSetting;
use crate::data::formats::calibration_file::read_any_calibration;
use crate::data::formats::openpose::{
    parse_keypoints, DroppedKeypoints, ParsedKeypoints, PersonKeypoints, ReadOptions,
};
use crate::data::formats::panoptic::calibration::CameraSelection;
use crate::error::{Error, Result};
use crate::keypoint_sets::{KeypointSet, SetRule};
use crate::skeleton::SkeletonKind;
use crate::triangulate::TriangulateOptions;

use input::{discover, has_hands, OpenPoseInput};
use lifter::{Lifter, View2d};
pub use output::{Counts, FramePrediction, Prediction, SkippedFrame, ViewPrediction, FORMAT};
use people::{choose_frames, identify};

/// What to lift and how.
#[derive(Debug, Clone)]
pub struct PredictOptions {
    pub checkpoint: PathBuf,
    /// `hd_<camera>/` sub-folders of keypoint files, or one folder of them.
    pub openpose: PathBuf,
    /// A Panoptic `calibration_<seq>.json`: undistort, triangulate the root, fuse.
    pub calibration: Option<PathBuf>,
    /// A pose2sim project instead of `openpose` and `calibration`: its camera folders, lifted
    /// with its TOML calibration.
    pub project: Option<PathBuf>,
    /// The detections' keypoint set (`None`: each file's length; 25 is BODY_25 in OpenPose
    /// folders and must be said for a pose2sim project).
    pub keypoints: Option<KeypointSet>,
    /// Options not given: the checkpoint's `train.backend` and `train.threads`.
    pub backend: BackendArgs,
    /// Everyone (each with an id over the frames), or one subject.
    pub people: People,
    pub subject: SubjectOptions,
    pub track: TrackOptions,
    pub triangulate: TriangulateOptions,
    /// The world's up for a model with `view_norm` (`--up`); `None`: the checkpoint's `[data] up`.
    pub up: Option<UpSetting>,
    /// Take a given up even far from the way the triangulated people stand (`--trust-up`).
    pub trust_up: bool,
}

impl PredictOptions {
    pub fn new(
        checkpoint: impl Into<PathBuf>,
        openpose: impl Into<PathBuf>,
        calibration: Option<PathBuf>,
    ) -> Self {
        PredictOptions {
            checkpoint: checkpoint.into(),
            openpose: openpose.into(),
            calibration,
            project: None,
            keypoints: None,
            backend: BackendArgs::default(),
            people: People::All,
            subject: SubjectOptions::default(),
            track: TrackOptions::default(),
            triangulate: TriangulateOptions::default(),
            up: None,
            trust_up: false,
        }
    }
}

/// A camera without calibration: identity intrinsics and no distortion, so reading keypoints
/// keeps the pixels as they are.
pub fn uncalibrated(name: &str) -> Camera {
    let i = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    Camera::from_rows(name, i, i, [0.0; 3], [0.0; 5], [0, 0])
}

/// The calibrated camera of every folder of `input`; an error names a camera the detections
/// need but the calibration lacks.
fn calibrated_cameras(input: &OpenPoseInput, path: &Path) -> Result<Vec<Camera>> {
    let all = read_any_calibration(path, &CameraSelection::default())?;
    input
        .cameras
        .iter()
        .map(|f| {
            let Some(name) = &f.camera else {
                return Err(Error::data(&f.dir, "--openpose", "a single folder used with --calibration must be named hd_<camera> (e.g. hd_00_03) so that its camera is known"));
            };
            all.iter().find(|c| &c.name == name).cloned().ok_or_else(|| {
                let have: Vec<&str> = all.iter().map(|c| c.name.as_str()).collect();
                Error::data(
                    path,
                    "cameras",
                    format!("no HD camera named `{name}`, which the detections in {} need (the calibration has: {})", f.dir.display(), have.join(", ")),
                )
            })
        })
        .collect()
}

/// One keypoint file's people in the run's skeleton, its keypoint set decided by `rule`; what
/// reading left out or clamped is added to `counted`.
fn read_people(
    path: &Path,
    skeleton: crate::skeleton::SkeletonKind,
    camera: &Camera,
    rule: SetRule,
    counted: &Mutex<(DroppedKeypoints, Option<KeypointSet>)>,
) -> Result<Vec<PersonKeypoints>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let opts = ReadOptions { rule, ..ReadOptions::new(skeleton, camera) };
    let ParsedKeypoints { people, dropped, set } = parse_keypoints(&text, path, &opts)?;
    let mut c = counted.lock().expect("no panic while counting");
    c.0.add(dropped);
    if let Some(s) = set.filter(|s| c.1.is_none_or(|w| s.len() > w.len())) {
        c.1 = Some(s);
    }
    Ok(people)
}

/// Where the detections come from: the folders of keypoint files, the pose2sim project's cameras
/// (`None` for OpenPose folders), the calibration and the keypoint-set rule.
struct Source {
    input: OpenPoseInput,
    cameras: Option<Vec<Camera>>,
    calibration: Option<PathBuf>,
    rule: SetRule,
    /// A pose2sim project's Config.toml `[pose] pose_model`.
    pose_model: Option<crate::data::formats::pose2sim::config::FromFile<String>>,
    notes: Vec<String>,
}

/// The detections `opts` names: a pose2sim project, or OpenPose folders and a calibration.
fn open_source(opts: &PredictOptions) -> Result<Source> {
    Ok(match &opts.project {
        Some(dir) => {
            let p = input::project(dir)?;
            Source {
                input: p.input,
                cameras: Some(p.cameras),
                calibration: Some(p.calibration),
                rule: SetRule::new(opts.keypoints, p.twenty_five),
                pose_model: p.pose_model,
                notes: p.notes,
            }
        }
        None => Source {
            input: discover(&opts.openpose)?,
            cameras: None,
            calibration: opts.calibration.clone(),
            rule: SetRule::new(opts.keypoints, Some(KeypointSet::Body25)),
            pose_model: None,
            notes: Vec::new(),
        },
    })
}

/// The camera of every folder: the project's, the calibration's, or uncalibrated ones (an error
/// for a model whose input needs intrinsics).
fn cameras_of(
    opts: &PredictOptions,
    src: &mut Source,
    input_norm: InputNorm,
    notes: &mut Vec<String>,
) -> Result<Vec<Camera>> {
    Ok(match (src.cameras.take(), &src.calibration) {
        (Some(cameras), _) => cameras,
        (None, Some(path)) => calibrated_cameras(&src.input, path)?,
        (None, None) if input_norm.needs_intrinsics() => {
            return Err(Error::data(
                &opts.checkpoint,
                "model.input_norm",
                format!("is `{}`: the input needs each camera's intrinsics; give --calibration FILE, or --data PROJECT for a pose2sim project", input_norm.as_str()),
            ));
        }
        (None, None) => {
            notes.push("no calibration: the 2D was used as is (assumed undistorted) and every view lifted alone".into());
            src.input.cameras.iter().map(|f| uncalibrated(&f.label())).collect()
        }
    })
}

/// Every file, frame-major: (frames) x (cameras) x people, read in parallel; what reading left
/// out or clamped goes to `notes`.
fn read_frames(
    src: &Source,
    numbers: &[u32],
    cameras: &[Camera],
    skeleton: SkeletonKind,
    notes: &mut Vec<String>,
) -> Result<Vec<Vec<Vec<PersonKeypoints>>>> {
    let counted = Mutex::new((DroppedKeypoints::default(), None));
    let read: Vec<Result<Vec<Vec<PersonKeypoints>>>> = numbers
        .par_iter()
        .map(|n| {
            src.input
                .cameras
                .iter()
                .zip(cameras)
                .map(|(f, cam)| {
                    f.frames.get(n).map_or(Ok(Vec::new()), |p| {
                        read_people(p, skeleton, cam, src.rule, &counted)
                    })
                })
                .collect()
        })
        .collect();
    let people: Vec<Vec<Vec<PersonKeypoints>>> = read.into_iter().collect::<Result<_>>()?;
    let (dropped, widest) = counted.into_inner().expect("no panic while counting");
    notes.extend(DroppedKeypoints::oddities([&dropped]));
    notes.extend(crate::loader::pose2sim::pose_model_notes(
        src.pose_model.as_ref(),
        src.rule.given(),
        widest,
    ));
    Ok(people)
}

/// Counts the files with several people (said in `notes` when they cannot be matched across
/// views), names a camera whose files hold no one, and refuses detections with no one at all, or
/// without hands for a model with hands.
fn check_people(
    opts: &PredictOptions,
    input: &OpenPoseInput,
    people: &[Vec<Vec<PersonKeypoints>>],
    skeleton: SkeletonKind,
    fuse: bool,
    counts: &mut Counts,
    notes: &mut Vec<String>,
) -> Result<()> {
    counts.multi_person_files = people.iter().flatten().filter(|p| p.len() > 1).count();
    if !fuse && counts.multi_person_files > 0 {
        notes.push(format!("{} files held several people: from each, the most confident person with a visible Neck was lifted", counts.multi_person_files));
    }
    let root = &input.root;
    if people.iter().flatten().all(|p| p.is_empty()) {
        return Err(Error::data(
            root,
            "people",
            format!("no person detected in any of the {} keypoint files", counts.files),
        ));
    }
    for (c, folder) in input.cameras.iter().enumerate() {
        if !folder.frames.is_empty() && people.iter().all(|f| f[c].is_empty()) {
            notes.push(format!("camera {} ({}) sees no one in any of its {} files (every `people` list empty): it gives no view", folder.label(), folder.dir.display(), folder.frames.len()));
        }
    }
    if skeleton.has_hands() && !people.iter().flatten().any(|p| has_hands(p)) {
        return Err(Error::data(
            root,
            "hand_left_keypoints_2d, hand_right_keypoints_2d",
            format!(
                "no hand keypoints in any file: these detections are skeleton `body`, but the checkpoint {} was trained on `{}` (run OpenPose with --hand, or use a `body` checkpoint)",
                opts.checkpoint.display(),
                skeleton.as_str()
            ),
        ));
    }
    Ok(())
}

/// One identified person of one frame, its views' lifts `poses` ((J, 3) each, camera frame):
/// the root triangulated and the views fused in the world frame when `fuse` (counted).
// A private step of [`predict`]'s loop over people, called once with its locals.
#[allow(clippy::too_many_arguments)]
fn person_prediction(
    n: u32,
    person: u32,
    views: &[(usize, PersonKeypoints)],
    poses: &[&[f32]],
    cameras: &[Camera],
    labels: &[String],
    root: usize,
    fuse: bool,
    triangulate: &TriangulateOptions,
    counts: &mut Counts,
) -> FramePrediction {
    let root_world = if fuse {
        let obs: Vec<(&Camera, Vec2, f32)> =
            views.iter().map(|(c, d)| (&cameras[*c], d.joints[root], d.vis[root])).collect();
        fuse::triangulate_root(&obs, triangulate)
    } else {
        None
    };
    let fused_world = root_world.map(|r| {
        let rotations: Vec<Mat3> = views.iter().map(|(c, _)| cameras[*c].r).collect();
        fuse::fuse(&rotations, poses, r)
    });
    if fuse && fused_world.is_none() {
        counts.not_fused += 1;
    }
    counts.frames_fused += fused_world.is_some() as usize;
    counts.views_lifted += views.len();
    FramePrediction {
        frame: n,
        person,
        views: views
            .iter()
            .zip(poses)
            .map(|((c, d), p)| ViewPrediction {
                camera: labels[*c].clone(),
                pose_camera: p.chunks(3).map(|x| [x[0], x[1], x[2]]).collect(),
                visible_joints: d.visible(),
                keypoints: d.joints.iter().zip(&d.vis).map(|(x, &c)| [x.x, x.y, c]).collect(),
            })
            .collect(),
        root_world: root_world.map(|r| r.to_array()),
        fused_world,
    }
}

/// The line saying that a window model lifted views without a track from their own frame alone.
fn untracked_note(
    chosen: &[input::Identified],
    tracks: &[Option<u32>],
    window: usize,
) -> Option<String> {
    let views: usize =
        chosen.iter().zip(tracks).filter(|(_, t)| t.is_none()).map(|(p, _)| p.2.len()).sum();
    (window > 1 && views > 0).then(|| format!("{views} views had no track (people are followed over the frames only when their views are matched with a calibration, two cameras or more): the model, whose window is {window} frames, lifted them from their own frame alone, the other {} frames missing", window - 1))
}

/// Lifts every frame of `opts.openpose` (see the module docs): the detections read, the people
/// of each frame chosen and identified, the world's up found, every view lifted, and each person
/// of each frame fused.
pub fn predict(opts: &PredictOptions) -> Result<Prediction> {
    let mut src = open_source(opts)?;
    let mut lifter = Lifter::open(&opts.checkpoint, &opts.backend, lifter::LIFT_ROWS)?;
    let skeleton_kind = lifter.saved.skeleton;
    let skeleton = skeleton_kind.skeleton();
    let mut notes = lifter.notes.clone();
    notes.append(&mut src.notes);
    let cameras = cameras_of(opts, &mut src, lifter.saved.norm.input, &mut notes)?;
    let (input, calibration) = (&src.input, &src.calibration);
    if let Some(path) = calibration {
        crate::triangulate::rig::check_spread(&cameras, path)?;
        notes.extend(crate::triangulate::rig::size_notes(&cameras, path));
    }
    let fuse = calibration.is_some() && !input.single;
    if calibration.is_some() && input.single {
        notes.push(
            "one camera: its 2D was undistorted with the calibration, nothing to fuse".into(),
        );
    }
    let numbers = input.frame_numbers();
    let people = read_frames(&src, &numbers, &cameras, skeleton_kind, &mut notes)?;
    let mut counts =
        Counts { files: input.files(), frames_seen: numbers.len(), ..Counts::default() };
    check_people(opts, input, &people, skeleton_kind, fuse, &mut counts, &mut notes)?;
    let (found, skipped) = choose_frames(
        &numbers,
        people,
        &cameras,
        fuse,
        &lifter.saved.norm,
        &opts.subject,
        &mut counts,
    );
    let (chosen, tracks) = identify(found, opts.people, &opts.track);
    counts.people =
        chosen.iter().map(|(_, id, _)| *id).collect::<std::collections::BTreeSet<_>>().len();

    // a model with view_norm turns every view upright: the world's up, from --up or the frames
    let setting = opts.up.unwrap_or(lifter.saved.config.data.up);
    // the checkpoint's trust in its own up holds for that up, not for another one given
    let trust = opts.trust_up || (opts.up.is_none() && lifter.saved.config.data.trust_up);
    let several = input.cameras.len() >= 2 && !input.single;
    let world = up::predict_up(
        lifter.saved.norm.view,
        (setting, trust),
        &opts.checkpoint,
        calibration.is_some(),
        several,
        &chosen,
        &cameras,
        &skeleton,
        &opts.triangulate,
    )?;
    notes.extend(world.note);
    let views: Vec<View2d> = chosen
        .iter()
        .flat_map(|(_, _, v)| {
            v.iter().map(|(c, d)| View2d {
                joints: &d.joints,
                vis: &d.vis,
                intrinsics: cameras[*c].k,
                up: world.up.map(|u| cameras[*c].r * u),
            })
        })
        .collect();
    let window = lifter.window();
    let slots = windows::windows(&chosen, &tracks, window);
    let (lifted, context) = lifter.lift_tracks(&views, &slots)?; // (N, J, 3)
    notes.extend(untracked_note(&chosen, &tracks, window));
    notes.extend(context.line("views"));
    let j = lifter.joints();
    let labels: Vec<String> = input.cameras.iter().map(|c| c.label()).collect();
    let mut frames = Vec::with_capacity(chosen.len());
    let mut at = 0;
    for (n, person, views) in &chosen {
        let poses: Vec<&[f32]> =
            (0..views.len()).map(|k| &lifted[(at + k) * 3 * j..(at + k + 1) * 3 * j]).collect();
        at += views.len();
        frames.push(person_prediction(
            *n,
            *person,
            views,
            &poses,
            &cameras,
            &labels,
            skeleton.root,
            fuse,
            &opts.triangulate,
            &mut counts,
        ));
    }
    counts.frames_written = frames.len();
    if frames.is_empty() {
        return Err(Error::data(&input.root, "people", format!("none of the {} frames could be lifted: {} without a visible root, {} without an agreed subject", counts.frames_seen, counts.skipped_no_root, counts.skipped_no_subject)));
    }
    Ok(Prediction {
        format: FORMAT.into(),
        checkpoint: opts.checkpoint.display().to_string(),
        openpose: input.root.display().to_string(),
        calibration: calibration.as_ref().map(|p| p.display().to_string()),
        skeleton: skeleton_kind,
        joint_names: skeleton.joints.clone(),
        root: skeleton.root,
        cameras: labels,
        frames,
        skipped,
        counts,
        notes,
    })
}
