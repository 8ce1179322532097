//! `[model] view_norm` end to end: a tiny model trained with `upright` keeps it in its checkpoint
//! (and in the saved config), lifts a camera and the same camera rolled by 26 degrees to the same
//! pose (turned by the roll: the lift is in each real camera's frame), which a model trained
//! without view_norm does not; `mvlift predict` estimates the world's up from the views, or takes
//! `--up`, and says what it did without a calibration; `mvlift eval` reports per camera.

mod common;
mod predict_fixture;

use std::path::{Path, PathBuf};

use glam::{Mat3, Vec2, Vec3};
use mvlift::camera::Camera;
use mvlift::checkpoint::trained;
use mvlift::config::{BackendKind, Config, InputNorm, UpSetting, ViewNorm};
use mvlift::data::formats::panoptic::sequence_dirs;
use mvlift::eval::checkpoint::{evaluate_checkpoint, EvalRequest};
use mvlift::predict::lifter::{Lifter, View2d};
use mvlift::predict::{predict, PredictOptions};
use mvlift::prepare::{prepare, synth_dir};
use mvlift::train::{train, TrainOptions};
use predict_fixture::{sequence_inputs, tiny_config};

const ROLL_DEG: f32 = 26.0;

/// `best.safetensors` of a tiny training with `view` and `input` (one epoch, CPU).
fn trained(dir: &Path, view: ViewNorm, input: InputNorm) -> (PathBuf, Config) {
    let mut cfg = tiny_config(&dir.join("data"));
    cfg.model.view_norm = view;
    cfg.model.input_norm = input;
    let out = dir.join(format!("run-{}-{}", view.as_str(), input.as_str()));
    train(&cfg, &TrainOptions::quiet(out.clone())).unwrap();
    (out.join("checkpoints/best.safetensors"), cfg)
}

/// The camera rolled by `deg` about its optical axis (same centre, same K).
fn rolled(cam: &Camera, deg: f32) -> Camera {
    let roll = Mat3::from_rotation_z(deg.to_radians());
    Camera { r: roll * cam.r, t: roll * cam.t, name: format!("{}-rolled", cam.name), ..cam.clone() }
}

/// Per truth frame of the training split, the pinhole pixels of its joints in `cam`, (J) each.
fn views_of(cfg: &Config, cam_index: usize, roll: f32) -> (Camera, Vec<Vec<Vec2>>) {
    let prep = prepare(cfg, false).unwrap();
    let cam = rolled(&prep.data.sequences[0].cameras[cam_index], roll);
    let views = prep
        .train
        .iter()
        .filter(|r| r.seq == 0)
        .filter_map(|&r| prep.data.get(r).0.truth.clone())
        .map(|t| t.joints.iter().map(|x| cam.project_pinhole(*x).unwrap()).collect())
        .collect();
    (cam, views)
}

/// Lifts every view of `cam` (all joints visible), with the world's up when `up` is given.
fn lift(lifter: &mut Lifter, cam: &Camera, views: &[Vec<Vec2>], up: Option<Vec3>) -> Vec<f32> {
    let vis = vec![1.0; views[0].len()];
    let v: Vec<View2d> = views
        .iter()
        .map(|j| View2d { joints: j, vis: &vis, intrinsics: cam.k, up: up.map(|u| cam.r * u) })
        .collect();
    lifter.lift(&v).unwrap()
}

/// Largest difference between `rolled` and `level` turned by the roll, mm.
fn roll_error(level: &[f32], rolled: &[f32]) -> f32 {
    let roll = Mat3::from_rotation_z(ROLL_DEG.to_radians());
    level
        .chunks(3)
        .zip(rolled.chunks(3))
        .map(|(a, b)| (roll * Vec3::from_slice(a) - Vec3::from_slice(b)).length())
        .fold(0.0, f32::max)
}

#[test]
fn an_upright_model_lifts_a_rolled_camera_as_the_camera() {
    let dir = common::scratch("view-norm-lift");
    let up = Vec3::new(0.0, -1.0, 0.0);
    let (upright, cfg) = trained(&dir, ViewNorm::Upright, InputNorm::Camera);
    let saved = trained::load(&upright).unwrap();
    assert_eq!(
        (saved.norm.view, saved.config.model.view_norm),
        (ViewNorm::Upright, ViewNorm::Upright)
    );
    let (level_cam, level_views) = views_of(&cfg, 2, 0.0);
    let (rolled_cam, rolled_views) = views_of(&cfg, 2, ROLL_DEG);
    assert!(level_views.len() >= 10);
    let mut lifter =
        Lifter::open(&upright, &mvlift::backend_select::BackendArgs::on(BackendKind::Cpu), 64)
            .unwrap();
    let a = lift(&mut lifter, &level_cam, &level_views, Some(up));
    let b = lift(&mut lifter, &rolled_cam, &rolled_views, Some(up));
    let e = roll_error(&a, &b);
    eprintln!("upright model: rolled camera's lift vs the level camera's turned by {ROLL_DEG} deg: {e:.2e} mm");
    assert!(e < 0.05, "upright: {e} mm");
    // without the world's up the same model cannot turn the views, and the roll shows
    let (a0, b0) = (
        lift(&mut lifter, &level_cam, &level_views, None),
        lift(&mut lifter, &rolled_cam, &rolled_views, None),
    );
    assert!(roll_error(&a0, &b0) > 1.0, "not turned: {} mm", roll_error(&a0, &b0));
    // nor can a model trained without view_norm
    let (plain, _) = trained(&dir, ViewNorm::None, InputNorm::Camera);
    let mut lifter =
        Lifter::open(&plain, &mvlift::backend_select::BackendArgs::on(BackendKind::Cpu), 64)
            .unwrap();
    let (a1, b1) = (
        lift(&mut lifter, &level_cam, &level_views, Some(up)),
        lift(&mut lifter, &rolled_cam, &rolled_views, Some(up)),
    );
    assert!(roll_error(&a1, &b1) > 1.0, "view_norm none: {} mm", roll_error(&a1, &b1));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn predict_turns_views_with_the_estimated_or_given_up_and_eval_reports_cameras() {
    let dir = common::scratch("view-norm-predict");
    let (ckpt, cfg) = trained(&dir, ViewNorm::LookAtRoot, InputNorm::Pixels);
    let seq = &sequence_dirs(&synth_dir(&cfg)).unwrap()[0];
    let (openpose, calibration) = sequence_inputs(seq);
    let options = |calibration: Option<PathBuf>, up: Option<UpSetting>| {
        let mut o = PredictOptions::new(&ckpt, &openpose, calibration);
        o.backend = mvlift::backend_select::BackendArgs::on(BackendKind::Cpu);
        o.up = up;
        o
    };
    // auto (the checkpoint's [data] up): the Neck and ankles triangulated from the views
    let p = predict(&options(Some(calibration.clone()), None)).unwrap();
    assert!(p.notes.iter().any(|n| n.contains("world up (auto): -y")), "{:?}", p.notes);
    // given: the same poses when it is the same direction
    let given = predict(&options(Some(calibration.clone()), Some(UpSetting::parse("-y").unwrap())))
        .unwrap();
    assert!(given.notes.iter().any(|n| n.contains("world up: -y (given)")), "{:?}", given.notes);
    assert_eq!(p.frames[0].views[0].pose_camera, given.frames[0].views[0].pose_camera);
    // another up, 89 deg from the way the people stand, is refused; trusted, it turns the views
    // otherwise
    let plus_x = options(Some(calibration.clone()), Some(UpSetting::parse("+x").unwrap()));
    let err = predict(&plus_x).unwrap_err().to_string();
    assert!(err.contains("--up") && err.contains("\"-y\"") && err.contains("--trust-up"), "{err}");
    let other = predict(&PredictOptions { trust_up: true, ..plus_x }).unwrap();
    assert!(other.notes.iter().any(|n| n.contains("trusted")), "{:?}", other.notes);
    assert_ne!(p.frames[0].views[0].pose_camera, other.frames[0].views[0].pose_camera);
    // no calibration: no world, lifted as they are, and said
    let bare = predict(&options(None, None)).unwrap();
    assert!(
        bare.notes.iter().any(|n| n.contains("cannot turn the views upright")),
        "{:?}",
        bare.notes
    );
    // one calibrated camera and auto: nothing to estimate from, and the error says what to give
    let one =
        openpose.join(std::fs::read_dir(&openpose).unwrap().next().unwrap().unwrap().file_name());
    let err = predict(&PredictOptions {
        openpose: one,
        ..options(Some(calibration.clone()), Some(UpSetting::Auto))
    })
    .unwrap_err()
    .to_string();
    assert!(err.contains("--up") && err.contains("+z"), "{err}");
    // eval: per camera, and the worst over the best
    let o = evaluate_checkpoint(&EvalRequest {
        backend: mvlift::backend_select::BackendArgs::on(BackendKind::Cpu),
        ..EvalRequest::new(&ckpt)
    })
    .unwrap();
    let s = &o.evaluation.summary;
    assert_eq!(s.cameras.len(), cfg.data.synth.cameras, "{:?}", s.cameras.keys());
    let views: usize = s.cameras.values().map(|m| m.frames).sum();
    assert_eq!(views, s.overall.frames, "every view counted once, under its camera");
    let spread = s.camera_spread().unwrap();
    assert!(
        spread.ratio() >= 1.0 && s.cameras[&spread.worst].mpjpe >= s.cameras[&spread.best].mpjpe
    );
    std::fs::remove_dir_all(&dir).ok();
}
