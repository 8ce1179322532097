//! A `mvlift predict` output as a scene: every person of every frame with its fused world pose,
//! each view's lift placed at the triangulated root, and the 2D each view lifted (in files that
//! record it). The cameras are those the prediction used: a pose2sim project's, found by its own
//! discovery ([`crate::predict::input::project`]), else the calibration file it names (or
//! `--calibration`); views of a camera no calibration has are drawn by name, without a world.

use std::path::Path;

use glam::{Vec2, Vec3};

use crate::camera::Camera;
use crate::data::formats::calibration_file::{detect, read_any_calibration, CalibrationFormat};
use crate::data::formats::panoptic::calibration::CameraSelection;
use crate::data::formats::pose2sim::layout::{discover, looks_like};
use crate::data::frame::Pose3d;
use crate::error::{Error, Result};
use crate::predict::{FramePrediction, Prediction};
use crate::view::frames::PANOPTIC_HD_FPS;
use crate::view::scene::{Entry, EntryView, FrameRate, Scene, SceneCamera, SceneSequence};
use crate::view::world::world_up;
use crate::view::ViewOptions;

/// The cameras the prediction used, its frame rate when something says it, and notes.
fn cameras(
    p: &Prediction,
    opts: &ViewOptions,
    notes: &mut Vec<String>,
) -> Result<(Vec<Camera>, Option<FrameRate>)> {
    let project = Path::new(&p.openpose);
    if opts.calibration.is_none() && project.is_dir() && looks_like(project) {
        let found = crate::predict::input::project(project)?;
        let rate = discover(project)?.trials.first().and_then(|t| t.config.frame_rate.clone());
        let rate = rate.map(|r| FrameRate { fps: r.value, from: r.file.display().to_string() });
        return Ok((found.cameras, rate));
    }
    let path = match (&opts.calibration, &p.calibration) {
        (Some(c), _) => c.clone(),
        (None, Some(c)) => c.into(),
        (None, None) => return Ok((Vec::new(), None)),
    };
    if opts.calibration.is_none() && !path.is_file() {
        notes.push(format!("the calibration this prediction used, {}, is not there: cameras drawn by name only (--calibration FILE gives it)", path.display()));
        return Ok((Vec::new(), None));
    }
    let cams = read_any_calibration(&path, &CameraSelection::default())?;
    let rate = (detect(&path)? == CalibrationFormat::PanopticJson)
        .then(|| FrameRate { fps: PANOPTIC_HD_FPS, from: "Panoptic HD cameras".into() });
    Ok((cams, rate))
}

fn view_of(v: &crate::predict::ViewPrediction, camera: usize) -> EntryView {
    let detection = (!v.keypoints.is_empty()).then(|| {
        (
            v.keypoints.iter().map(|k| Vec2::new(k[0], k[1])).collect(),
            v.keypoints.iter().map(|k| k[2]).collect(),
        )
    });
    EntryView {
        camera,
        detection,
        lift: Some(v.pose_camera.iter().map(|x| Vec3::from(*x)).collect()),
        error: None,
    }
}

fn entry_of(path: &Path, f: &FramePrediction, labels: &[String]) -> Result<Entry> {
    let mut views = Vec::with_capacity(f.views.len());
    for v in &f.views {
        let Some(camera) = labels.iter().position(|l| *l == v.camera) else {
            return Err(Error::data(
                path,
                "frames[].views[].camera",
                format!(
                    "frame {}: camera `{}` is not among the file's `cameras` ({})",
                    f.frame,
                    v.camera,
                    labels.join(", ")
                ),
            ));
        };
        views.push(view_of(v, camera));
    }
    Ok(Entry {
        frame: f.frame,
        person: f.person,
        root: f.root_world.map(Vec3::from),
        fused: f.fused_world.as_ref().map(|w| Pose3d {
            joints: w.iter().map(|x| Vec3::from(*x)).collect(),
            weight: vec![1.0; w.len()],
        }),
        views,
        ..Entry::default()
    })
}

/// The scene of the prediction at `path`.
pub fn scene(path: &Path, opts: &ViewOptions) -> Result<Scene> {
    let p = Prediction::read(path)?;
    let skeleton = p.skeleton.skeleton();
    let mut notes = p.notes.clone();
    let (calibration, rate) = cameras(&p, opts, &mut notes)?;
    let cameras: Vec<SceneCamera> = p
        .cameras
        .iter()
        .map(|label| match calibration.iter().find(|c| &c.name == label) {
            Some(c) => SceneCamera { camera: c.clone(), calibrated: true },
            None => SceneCamera { camera: crate::predict::uncalibrated(label), calibrated: false },
        })
        .collect();
    if cameras.iter().any(|c| !c.calibrated) && !calibration.is_empty() {
        notes.push(
            "some cameras are not in the calibration: their lifts are not drawn in the world"
                .into(),
        );
    }
    let mut entries: Vec<Entry> =
        p.frames.iter().map(|f| entry_of(path, f, &p.cameras)).collect::<Result<_>>()?;
    entries.sort_by_key(|e| (e.frame, e.person));
    if p.frames.iter().flat_map(|f| &f.views).any(|v| v.keypoints.is_empty()) {
        notes.push("this prediction does not record the 2D it lifted (written by an older mvlift): a camera's view shows the lift only".into());
    }
    let calibrated: Vec<&Camera> =
        cameras.iter().filter(|c| c.calibrated).map(|c| &c.camera).collect();
    let up = (!calibrated.is_empty()).then(|| {
        world_up(opts.up, &skeleton, entries.iter().filter_map(|e| e.fused.as_ref()), &calibrated)
    });
    if calibrated.is_empty() {
        notes.push("no calibrated camera: each view's lift is drawn alone in its camera's frame, side by side".into());
    }
    let fps = match (opts.fps, rate) {
        (Some(fps), _) => FrameRate { fps, from: "--fps".into() },
        (None, Some(r)) => r,
        (None, None) => FrameRate {
            fps: 30.0,
            from: "assumed: the prediction does not say; --fps sets it".into(),
        },
    };
    let name = Path::new(&p.openpose)
        .file_name()
        .map_or_else(|| p.openpose.clone(), |n| n.to_string_lossy().into_owned());
    Ok(Scene {
        title: path.display().to_string(),
        kind: format!("prediction of {} with {}", p.openpose, p.checkpoint),
        skeleton,
        reference: None,
        notes,
        sequences: vec![SceneSequence { name, fps, cameras, up, entries }],
    })
}
