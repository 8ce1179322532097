//! The world's up for `mvlift predict` with a model that turns views (`[model] view_norm`):
//! `--up` (default: the checkpoint's `[data] up`), where `auto` is estimated as in training
//! (`data::batching::up`) from the Neck and ankles triangulated from the calibrated views of every frame.
//!
//! Without a calibration there is no world: the views are lifted as they are (`R_v = I`, as a
//! level, unrolled camera would be) and a note says so. `auto` with one calibrated camera has
//! nothing to triangulate from, and is an error asking for the axis.

use std::path::Path;

use glam::{Vec2, Vec3};

use crate::camera::Camera;
use crate::data::batching::up::{check_given, estimate_up_of, UpSetting};
use crate::data::batching::view_norm::ViewNorm;
use crate::data::frame::Pose3d;
use crate::error::{Error, Result};
use crate::skeleton::Skeleton;
use crate::triangulate::TriangulateOptions;

use super::fuse::triangulate_root;
use super::input::Identified;

/// What the views are turned to: the world's up, or `None` (not turned), with a note to print.
pub struct PredictUp {
    pub up: Option<Vec3>,
    pub note: Option<String>,
}

/// The world's up for lifting `frames` (frame number, person id, (camera slot, detection) per view) seen
/// by `cameras`; `calibrated` whether they come from a calibration, `several` whether more
/// than one camera can be triangulated from. A given up is measured against the triangulated
/// people ([`check_given`]; `trust`: `--trust-up`).
// Called once, by [`crate::predict::predict`], with its locals: a struct would only repeat
// their names.
#[allow(clippy::too_many_arguments)]
pub fn predict_up(
    view: ViewNorm,
    (setting, trust): (UpSetting, bool),
    checkpoint: &Path,
    calibrated: bool,
    several: bool,
    frames: &[Identified],
    cameras: &[Camera],
    skeleton: &Skeleton,
    tri: &TriangulateOptions,
) -> Result<PredictUp> {
    if !view.needs_up() {
        return Ok(PredictUp { up: None, note: None });
    }
    if !calibrated {
        let note = format!(
            "no calibration, so no world: the model's view_norm = {} cannot turn the views upright; they were lifted as they are (right for a level camera without roll)",
            view.as_str()
        );
        return Ok(PredictUp { up: None, note: Some(note) });
    }
    if !several {
        if let Some((up, line)) = setting.given() {
            let note = format!(
                "{line}; not checked against the people (one camera triangulates no skeleton)"
            );
            return Ok(PredictUp { up: Some(up), note: Some(note) });
        }
        return Err(Error::data(
            checkpoint,
            "--up",
            format!("is auto, but one camera gives no triangulated skeleton to estimate the world's up from; the model (view_norm = {}) needs it: give --up -y (Panoptic), --up +z (pose2sim, Qualisys) or --up x,y,z", view.as_str()),
        ));
    }
    let joints: Vec<usize> =
        ["Neck", "RAnkle", "LAnkle"].iter().filter_map(|n| skeleton.index_of(n)).collect();
    let poses: Vec<Pose3d> = frames
        .iter()
        .map(|(_, _, views)| {
            let mut p = Pose3d::missing(skeleton.len());
            for &j in &joints {
                let obs: Vec<(&Camera, Vec2, f32)> = views
                    .iter()
                    .filter(|(_, d)| d.vis[j] > 0.0)
                    .map(|(c, d)| (&cameras[*c], d.joints[j], d.vis[j]))
                    .collect();
                if let Some(x) = triangulate_root(&obs, tri) {
                    p.joints[j] = x;
                    p.weight[j] = 1.0;
                }
            }
            p
        })
        .collect();
    let estimate = estimate_up_of(skeleton, poses.iter());
    if let Some((up, line)) = setting.given() {
        let line = check_given(up, line, estimate.as_ref(), trust, "--trust-up")
            .map_err(|msg| Error::data(checkpoint, "--up", msg))?;
        return Ok(PredictUp { up: Some(up), note: Some(line) });
    }
    let e = estimate.ok_or_else(|| {
        Error::data(checkpoint, "--up", "is auto, but too few frames have a Neck and an ankle seen by two cameras (or they disagree on which way is up): give --up -y (Panoptic), --up +z (pose2sim, Qualisys) or --up x,y,z")
    })?;
    Ok(PredictUp { up: Some(e.up), note: Some(e.describe()) })
}
