//! A loaded dataset's frames as the viewer's entries: each person's 2D per view, the triangulated
//! 3D (scored against the truth where there is one) and the truth; and a sequence's cameras,
//! frame rate and up. Shared by `--data` ([`dataset`](super::dataset)) and a run's test split
//! ([`split`](super::split)).

use std::collections::BTreeMap;
use std::path::Path;

use crate::data::formats::layout::{detect, RootLayout};
use crate::data::formats::pose2sim::layout::discover;
use crate::data::formats::DataFormat;
use crate::data::frame::{Dataset, MultiViewFrame, Pose3d, Sequence};
use crate::view::scene::{Entry, EntryView, FrameRate, PoseError, SceneCamera, SceneSequence};
use crate::view::world::world_up;
use crate::view::ViewOptions;

/// Panoptic's HD cameras run at 29.97 frames a second (`fpsType: hd_29_97`), as the synthetic
/// rig does by default.
pub const PANOPTIC_HD_FPS: f64 = 29.97;

/// The error of `pose` against `truth`, world mm, over the joints both have (the root included:
/// neither is root-relative).
pub fn against_truth(pose: &Pose3d, truth: &Pose3d) -> Option<PoseError> {
    let w: Vec<f32> = truth
        .weight
        .iter()
        .zip(&pose.weight)
        .map(|(&t, &p)| if p > 0.0 { t } else { 0.0 })
        .collect();
    PoseError::between(&pose.joints, &truth.joints, &w, None)
}

/// One person of one frame: its views' 2D, its triangulated 3D (its root where the lifts are
/// placed) and its truth; no lift yet.
pub fn entry_of(f: &MultiViewFrame, root: usize, joints: usize) -> Entry {
    let cut = |p: &Pose3d| Pose3d {
        joints: p.joints[..joints].to_vec(),
        weight: p.weight[..joints].to_vec(),
    };
    let triangulated = f.triangulated.as_ref().map(cut);
    let truth = f.truth.as_ref().map(cut);
    Entry {
        frame: f.frame,
        person: f.person,
        root: triangulated.as_ref().filter(|t| t.has(root)).map(|t| t.joints[root]),
        triangulated_error: triangulated
            .as_ref()
            .zip(truth.as_ref())
            .and_then(|(p, t)| against_truth(p, t)),
        triangulated,
        truth,
        fused: None,
        views: f
            .views
            .iter()
            .map(|v| EntryView {
                camera: v.camera,
                detection: Some((v.joints[..joints].to_vec(), v.vis[..joints].to_vec())),
                lift: None,
                error: None,
            })
            .collect(),
    }
}

/// Each sequence's frame rate in a dataset at `root`: a pose2sim trial's Config.toml
/// `[project] frame_rate`, Panoptic's HD rate, or `--fps`.
pub fn frame_rates(
    root: &Path,
    format: DataFormat,
    opts: &ViewOptions,
) -> BTreeMap<String, FrameRate> {
    let mut out = BTreeMap::new();
    if opts.fps.is_none() && detect(root, format).ok() == Some(RootLayout::Pose2sim) {
        if let Ok(found) = discover(root) {
            for t in &found.trials {
                if let Some(r) = &t.config.frame_rate {
                    out.insert(
                        t.name.clone(),
                        FrameRate { fps: r.value, from: r.file.display().to_string() },
                    );
                }
            }
        }
    }
    out
}

/// The rate of a sequence: `--fps`, else what `rates` found for it, else `fallback`.
pub fn rate_of(
    name: &str,
    rates: &BTreeMap<String, FrameRate>,
    opts: &ViewOptions,
    fallback: FrameRate,
) -> FrameRate {
    match opts.fps {
        Some(fps) => FrameRate { fps, from: "--fps".into() },
        None => rates.get(name).cloned().unwrap_or(fallback),
    }
}

/// What a dataset's layout says its rate is when nothing else does.
pub fn layout_rate(root: &Path, format: DataFormat) -> FrameRate {
    match detect(root, format) {
        Ok(RootLayout::Panoptic) => {
            FrameRate { fps: PANOPTIC_HD_FPS, from: "Panoptic HD cameras".into() }
        }
        _ => FrameRate {
            fps: 30.0,
            from: "assumed: no frame rate in the project; --fps sets it".into(),
        },
    }
}

/// A dataset sequence's header and `entries` (its cameras all calibrated, its up from the
/// triangulated 3D, else the truth).
pub fn scene_sequence(
    data: &Dataset,
    seq: &Sequence,
    entries: Vec<Entry>,
    fps: FrameRate,
    opts: &ViewOptions,
) -> SceneSequence {
    let skeleton = data.skeleton.skeleton();
    let poses: Vec<&Pose3d> =
        entries.iter().filter_map(|e| e.triangulated.as_ref().or(e.truth.as_ref())).collect();
    let cams: Vec<&crate::camera::Camera> = seq.cameras.iter().collect();
    let up = world_up(opts.up, &skeleton, poses.into_iter(), &cams);
    let mut s = SceneSequence {
        name: seq.name.clone(),
        fps,
        cameras: seq
            .cameras
            .iter()
            .map(|c| SceneCamera { camera: c.clone(), calibrated: true })
            .collect(),
        up: Some(up),
        entries,
    };
    s.sort();
    s
}
