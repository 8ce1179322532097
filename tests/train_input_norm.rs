//! `[model] input_norm`: a tiny training (hidden 16, one epoch, CPU) in each convention keeps it
//! in the checkpoint with 2D statistics in its units and lifts through `mvlift predict`; a
//! `camera` model reads each view's K (and refuses to predict without a calibration); a
//! checkpoint written before the key existed reads as `pixels`.

mod common;
mod predict_fixture;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use glam::{Mat3, Vec2};
use mvlift::checkpoint::trained;
use mvlift::checkpoint::{self, META_CONFIG, META_NORM};
use mvlift::config::{BackendKind, InputNorm, LengthUnit};
use mvlift::data::formats::panoptic::sequence_dirs;
use mvlift::predict::lifter::{Lifter, View2d};
use mvlift::predict::{predict, PredictOptions};
use mvlift::prepare::{prepare, synth_dir};
use mvlift::train::{train, TrainOptions};
use predict_fixture::{sequence_inputs, tiny_config};

const MODES: [InputNorm; 3] = [InputNorm::Pixels, InputNorm::Camera, InputNorm::PoseScale];

fn options(checkpoint: &Path, openpose: &Path, calibration: Option<PathBuf>) -> PredictOptions {
    let mut o = PredictOptions::new(checkpoint, openpose, calibration);
    o.backend = mvlift::backend_select::BackendArgs::on(BackendKind::Cpu);
    o
}

/// The median of the non-root 2D standard deviations: the scale of the input's units.
fn typical_sigma(sigma: &[f32], root: usize) -> f32 {
    let mut s: Vec<f32> =
        sigma.iter().enumerate().filter(|(i, _)| i / 2 != root).map(|(_, &v)| v).collect();
    s.sort_by(f32::total_cmp);
    s[s.len() / 2]
}

#[test]
fn every_convention_trains_keeps_its_statistics_and_predicts() {
    let dir = common::scratch("input-norm");
    let data = dir.join("data");
    for input in MODES {
        let mut cfg = tiny_config(&data);
        cfg.model.input_norm = input;
        let out = dir.join(format!("run-{}", input.as_str()));
        let o = train(&cfg, &TrainOptions::quiet(out.clone())).unwrap();
        let mpjpe = o.test.summary.overall.mpjpe.unwrap();
        assert!(mpjpe.is_finite() && mpjpe < 1000.0, "{input:?}: test MPJPE {mpjpe} mm");
        let best = out.join("checkpoints/best.safetensors");
        let saved = trained::load(&best).unwrap();
        assert_eq!((saved.norm.input, saved.config.model.input_norm), (input, input));
        // pixels: tens of px; camera: px over a focal length of ~1500 px; pose_scale: ~1
        let s = typical_sigma(&saved.norm.sigma_2d, saved.norm.root);
        let (lo, hi) = match input {
            InputNorm::Pixels => (5.0, 500.0),
            InputNorm::Camera => (2e-3, 0.3),
            InputNorm::PoseScale => (0.05, 3.0),
        };
        assert!(s > lo && s < hi, "{input:?}: typical sigma_2d {s}");

        let seq = &sequence_dirs(&synth_dir(&cfg)).unwrap()[0];
        let (openpose, calibration) = sequence_inputs(seq);
        let p = predict(&options(&best, &openpose, Some(calibration))).unwrap();
        assert_eq!(p.counts.frames_fused, p.counts.frames_seen, "{input:?}: {:?}", p.counts);
        assert!(p
            .frames
            .iter()
            .flat_map(|f| f.fused_world.iter().flatten().flatten())
            .all(|v| v.is_finite()));
        // a view with the root and one other joint: liftable unless the input is pose_scale
        let mut lifter =
            Lifter::open(&best, &mvlift::backend_select::BackendArgs::on(BackendKind::Cpu), 8)
                .unwrap();
        let j = lifter.joints();
        let joints: Vec<Vec2> =
            (0..j).map(|i| Vec2::new(900.0 + 10.0 * i as f32, 500.0 - 5.0 * i as f32)).collect();
        let vis: Vec<f32> = (0..j).map(|i| if i <= 1 { 1.0 } else { 0.0 }).collect();
        let k = Mat3::from_cols_array(&[1500.0, 0.0, 0.0, 0.0, 1500.0, 0.0, 960.0, 540.0, 1.0]);
        let lifted = lifter.lift(&[View2d { joints: &joints, vis: &vis, intrinsics: k, up: None }]);
        match input {
            InputNorm::PoseScale => {
                assert!(lifted.unwrap_err().to_string().contains("measurable pose size"))
            }
            _ => assert!(lifted.is_ok(), "{input:?}"),
        }
        let no_calibration = predict(&options(&best, &openpose, None));
        if input.needs_intrinsics() {
            let err = no_calibration.unwrap_err().to_string();
            assert!(err.contains("model.input_norm") && err.contains("--calibration"), "{err}");
        } else {
            assert!(no_calibration.is_ok(), "{input:?}");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Lifts the first usable view of every training frame with `k_of(camera K)` as its intrinsics
/// and `px_of` applied to its pixels.
fn lift_views(
    lifter: &mut Lifter,
    cfg: &mvlift::config::Config,
    k_of: impl Fn(Mat3) -> Mat3,
    px_of: impl Fn(Vec2, &Mat3) -> Vec2,
) -> Vec<f32> {
    let prep = prepare(cfg, false).unwrap();
    let mut joints = Vec::new();
    let mut meta = Vec::new();
    for &r in &prep.train {
        let (frame, cameras) = prep.data.get(r);
        let Some(v) = frame.views.iter().find(|v| lifter.saved.norm.usable(&v.joints, &v.vis))
        else {
            continue;
        };
        let k = cameras[v.camera].k;
        joints.push(v.joints.iter().map(|&p| px_of(p, &k)).collect::<Vec<_>>());
        meta.push((v.vis.clone(), k_of(k)));
    }
    let views: Vec<View2d> = joints
        .iter()
        .zip(&meta)
        .map(|(j, (vis, k))| View2d { joints: j, vis, intrinsics: *k, up: None })
        .collect();
    lifter.lift(&views).unwrap()
}

fn max_diff(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max)
}

#[test]
fn a_camera_model_reads_k_and_a_pre_input_norm_checkpoint_reads_as_pixels() {
    let dir = common::scratch("input-norm-k");
    let mut cfg = tiny_config(&dir.join("data"));
    cfg.model.input_norm = InputNorm::Camera;
    let out = dir.join("run");
    train(&cfg, &TrainOptions::quiet(out.clone())).unwrap();
    let best = out.join("checkpoints/best.safetensors");
    let mut lifter =
        Lifter::open(&best, &mvlift::backend_select::BackendArgs::on(BackendKind::Cpu), 64)
            .unwrap();
    let base = lift_views(&mut lifter, &cfg, |k| k, |p, _| p);
    // a 1.5x focal length with the pixels 1.5x about the principal point: the same lifts
    let zoom = |mut k: Mat3| {
        k.x_axis.x *= 1.5;
        k.y_axis.x *= 1.5;
        k.y_axis.y *= 1.5;
        k
    };
    let zoomed = lift_views(&mut lifter, &cfg, zoom, |p, k| {
        let c = Vec2::new(k.z_axis.x, k.z_axis.y);
        c + 1.5 * (p - c)
    });
    assert!(max_diff(&base, &zoomed) < 0.05, "zoomed rig: {} mm", max_diff(&base, &zoomed));
    // the focal length alone does change them
    let longer = lift_views(&mut lifter, &cfg, zoom, |p, _| p);
    assert!(max_diff(&base, &longer) > 1.0, "K made no difference");

    // a checkpoint without the keys (as written before they existed) reads as pixels, and its
    // 3D loss terms as mm (the unit every run trained in then), whatever today's default unit
    let cfg_px = tiny_config(&dir.join("data"));
    let out_px = dir.join("run-px");
    train(&cfg_px, &TrainOptions::quiet(out_px.clone())).unwrap();
    let px = out_px.join("checkpoints/best.safetensors");
    let ck = checkpoint::load(&px).unwrap();
    let mut meta: BTreeMap<String, String> = ck.metadata.clone();
    let norm = meta[META_NORM].replace("\"input\":\"pixels\",", "");
    let config = meta[META_CONFIG]
        .lines()
        .filter(|l| !l.starts_with("input_norm") && !l.starts_with("length_unit"))
        .collect::<Vec<_>>()
        .join("\n");
    assert!(
        norm != meta[META_NORM] && config.len() < meta[META_CONFIG].len(),
        "the keys to remove were not found"
    );
    meta.insert(META_NORM.into(), norm);
    meta.insert(META_CONFIG.into(), config);
    let old = dir.join("old.safetensors");
    checkpoint::save(&old, &ck.tensors, &meta).unwrap();
    let (a, b) = (trained::load(&px).unwrap(), trained::load(&old).unwrap());
    assert_eq!((b.norm.input, b.config.model.input_norm), (InputNorm::Pixels, InputNorm::Pixels));
    assert_eq!(a.norm, b.norm);
    assert_eq!(
        (a.config.loss.length_unit, b.config.loss.length_unit),
        (LengthUnit::Cm, LengthUnit::Mm)
    );

    // a checkpoint whose config and statistics disagree is refused, naming both
    let mut meta = ck.metadata.clone();
    let camera_config =
        meta[META_CONFIG].replace("input_norm = \"pixels\"", "input_norm = \"camera\"");
    meta.insert(META_CONFIG.into(), camera_config);
    let bad = dir.join("bad.safetensors");
    checkpoint::save(&bad, &ck.tensors, &meta).unwrap();
    let err = trained::load(&bad).err().expect("a mismatch loads").to_string();
    assert!(
        err.contains("input_norm") && err.contains("camera") && err.contains("pixels"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Both backends read the same host-built input: a `camera` (and a `pose_scale`) run's losses
/// agree step by step on the GPU (lavapipe) and the CPU, as `train_e2e` checks for `pixels`.
#[test]
fn the_gpu_and_the_cpu_train_alike_on_each_convention() {
    if common::gpu().is_none() {
        return;
    }
    let dir = common::scratch("input-norm-gpu");
    for input in [InputNorm::Camera, InputNorm::PoseScale] {
        let mut losses = Vec::new();
        for backend in [BackendKind::Gpu, BackendKind::Cpu] {
            let mut cfg = tiny_config(&dir.join("data"));
            cfg.model.input_norm = input;
            cfg.train.backend = backend;
            cfg.train.log_every = 1;
            cfg.train.epochs = 3;
            let out = dir.join(format!("run-{}-{backend:?}", input.as_str()));
            let o = train(&cfg, &TrainOptions::quiet(out.clone())).unwrap();
            let records = mvlift::report::read_metrics_jsonl(out.join("metrics.jsonl")).unwrap();
            losses.push(
                records
                    .iter()
                    .filter(|r| r.split == mvlift::report::Split::Train)
                    .map(|r| r.l.unwrap())
                    .collect::<Vec<_>>(),
            );
            assert!(
                o.backend.starts_with(if backend == BackendKind::Gpu { "gpu" } else { "cpu" }),
                "{}",
                o.backend
            );
        }
        assert!(losses[0].len() >= 6 && losses[0].len() == losses[1].len(), "{losses:?}");
        for (s, (g, c)) in losses[0].iter().zip(&losses[1]).enumerate() {
            assert!(
                (g - c).abs() <= 1e-2 * c.abs() + 1e-3,
                "{input:?} step {s}: loss {g} on the GPU vs {c} on the CPU"
            );
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
