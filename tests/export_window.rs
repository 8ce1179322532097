//! `mvlift export` of a window model (`[model] window`): `keypoints` is (N, window, J, 3), and the
//! .onnx file run by tract lifts every row like predict's own lift of the same track
//! (`Lifter::lift_tracks`: the neighbours seen by the centre's virtual camera, a frame the track
//! lacks missing); a row of another window length is refused by the graph's shape.

mod common;

use std::path::{Path, PathBuf};

use glam::{Mat3, Vec2, Vec3};
use mvlift::backend::Backend;
use mvlift::checkpoint::trained::{self, Progress};
use mvlift::config::{BackendKind, Config, InputNorm, ViewNorm};
use mvlift::cpu::CpuBackend;
use mvlift::data::batching::normalize::Normalizer;
use mvlift::data::batching::window::Frame2d;
use mvlift::export::export;
use mvlift::predict::lifter::{Lifter, View2d};
use mvlift::skeleton::SkeletonKind;
use mvlift::train::settings::mlp_spec;
use tract_onnx::prelude::*;

const J: usize = 18;
const ROOT: usize = 1;
const W: usize = 5;
/// As in export_onnx.rs: the folded batch norms and f32 graph ops round differently from the CPU
/// reference (measured below 1e-3 mm there); 0.01 mm is the bound of every export test.
const TOL_MM: f32 = 0.01;

/// A random window-`W` checkpoint of the default input (camera coordinates, look_at_root, flags),
/// its batch norms far from the identity.
fn window_checkpoint(dir: &Path) -> PathBuf {
    let mut cfg = Config::default();
    cfg.model.hidden = 24;
    cfg.model.window = W;
    cfg.train.backend = BackendKind::Cpu;
    assert_eq!(
        (cfg.model.input_norm, cfg.model.view_norm),
        (InputNorm::Camera, ViewNorm::LookAtRoot)
    );
    let spec = mlp_spec(&cfg, J);
    assert_eq!(spec.in_dim(), W * 3 * J);
    let mut backend = CpuBackend::new(&spec, 8, 11).unwrap();
    let pl = spec.param_layout();
    let mut params = backend.params().unwrap();
    for (k, bn) in pl.batchnorms.iter().enumerate() {
        let g = common::uniform(300 + k as u64, spec.hidden, 0.5, 1.5);
        params[pl.layout.tensors[bn.gamma].range()].copy_from_slice(&g);
        let b = common::uniform(350 + k as u64, spec.hidden, -0.5, 0.5);
        params[pl.layout.tensors[bn.beta].range()].copy_from_slice(&b);
    }
    backend.set_params(&params).unwrap();
    let mut mu_3d = common::uniform(1, 3 * J, -300.0, 300.0);
    let mut sigma_3d = common::uniform(2, 3 * J, 50.0, 250.0);
    mu_3d[3 * ROOT..3 * ROOT + 3].fill(0.0);
    sigma_3d[3 * ROOT..3 * ROOT + 3].fill(0.0);
    // camera coordinates: offsets of ~0.05 for a focal length of ~1500 px
    let mut mu_2d = common::uniform(3, 2 * J, -0.05, 0.05);
    mu_2d[2 * ROOT..2 * ROOT + 2].fill(0.0);
    let mut sigma_2d = common::uniform(4, 2 * J, 0.01, 0.06);
    sigma_2d[2 * ROOT..2 * ROOT + 2].fill(1.0);
    let norm = Normalizer {
        joints: J,
        root: ROOT,
        input: InputNorm::Camera,
        view: ViewNorm::LookAtRoot,
        mu_2d,
        sigma_2d,
        mu_3d,
        sigma_3d,
        window: W,
    };
    let path = dir.join("window.safetensors");
    trained::save(&path, &backend, &cfg, SkeletonKind::Body, &norm, &Progress::start()).unwrap();
    path
}

/// Three tracks of `W` frames (N, W, J, 3): a person walking across the image, joints jittered,
/// with full confidence except: row 1's first two frames absent (the track starts there: all 0)
/// and its last frame without the root; row 2 its centre frame alone (no track).
fn tracks() -> Vec<f32> {
    let jitter = common::uniform(7, 3 * W * J * 2, -40.0, 40.0);
    let conf = common::uniform(8, 3 * W * J, 0.1, 1.0);
    let mut out = vec![0.0; 3 * W * J * 3];
    for r in 0..3 {
        for f in 0..W {
            for k in 0..J {
                let i = (r * W + f) * J + k;
                let base =
                    Vec2::new(700.0 + 60.0 * r as f32 + 12.0 * f as f32, 400.0 + 9.0 * k as f32);
                out[3 * i] = base.x + jitter[2 * i];
                out[3 * i + 1] = base.y + 3.0 * jitter[2 * i + 1];
                out[3 * i + 2] = conf[i];
            }
        }
    }
    let frame = |out: &mut [f32], r: usize, f: usize| {
        out[3 * (r * W + f) * J..3 * (r * W + f + 1) * J].fill(0.0)
    };
    frame(&mut out, 1, 0);
    frame(&mut out, 1, 1);
    out[3 * ((W + W - 1) * J + ROOT) + 2] = 0.0;
    for f in (0..W).filter(|&f| f != W / 2) {
        frame(&mut out, 2, f);
    }
    out
}

/// Per row `K` (3, 3) row-major and the world's up in its camera.
fn cameras() -> (Vec<f32>, Vec<f32>) {
    let k = (0..3)
        .flat_map(|r| {
            let f = 1400.0 + 100.0 * r as f32;
            [f, 0.3, 950.0 + 10.0 * r as f32, 0.0, 1.01 * f, 530.0, 0.0, 0.0, 1.0]
        })
        .collect();
    let up = vec![0.0, -1.0, 0.0, 0.4, -0.9, 0.1, -0.2, -0.95, -0.3];
    (k, up)
}

/// predict's lift of each row's centre frame from its track.
fn reference(checkpoint: &Path, batch: &[f32], k: &[f32], up: &[f32]) -> Vec<f32> {
    let mut lifter =
        Lifter::open(checkpoint, &mvlift::backend_select::BackendArgs::on(BackendKind::Cpu), 8)
            .unwrap();
    assert_eq!(lifter.window(), W);
    // frames as the OpenPose reader gives them: (x, y) and the confidence as the weight
    let frames: Vec<(Vec<Vec2>, Vec<f32>)> = batch
        .chunks(3 * J)
        .map(|f| {
            let joints = f.chunks(3).map(|p| Vec2::new(p[0], p[1])).collect();
            (joints, f.chunks(3).map(|p| p[2]).collect())
        })
        .collect();
    let at = |r: usize, f: usize| &frames[r * W + f];
    let views: Vec<View2d> = (0..3)
        .map(|r| {
            let (j, v) = at(r, W / 2);
            View2d {
                joints: j,
                vis: v,
                intrinsics: Mat3::from_cols_slice(&k[9 * r..9 * r + 9]).transpose(),
                up: Some(Vec3::from_slice(&up[3 * r..3 * r + 3])),
            }
        })
        .collect();
    let windows: Vec<Vec<Frame2d>> = (0..3)
        .map(|r| {
            (0..W)
                .map(|f| {
                    let (j, v) = at(r, f);
                    v.iter().any(|&c| c > 0.0).then_some((j.as_slice(), v.as_slice()))
                })
                .collect()
        })
        .collect();
    let (lifted, context) = lifter.lift_tracks(&views, &windows).unwrap();
    // row 1 lacks two frames and a root, row 2 every neighbour
    assert_eq!((context.views, context.short, context.missing), (3, 2, 3 + W - 1));
    assert!(context.line("views").unwrap().contains("2 of 3 views lacked neighbours"));
    lifted
}

fn run(onnx: &Path, batch: &[f32], frames: usize, k: &[f32], up: &[f32]) -> TractResult<Vec<f32>> {
    let model = tract_onnx::onnx().model_for_path(onnx)?.into_optimized()?.into_runnable()?;
    let n = batch.len() / (frames * J * 3);
    let out = model.run(tvec!(
        Tensor::from_shape(&[n, frames, J, 3], batch)?.into(),
        Tensor::from_shape(&[n, 3, 3], k)?.into(),
        Tensor::from_shape(&[n, 3], up)?.into()
    ))?;
    assert_eq!(out[0].shape(), &[n, J, 3]);
    Ok(out[0].to_plain_array_view::<f32>()?.iter().copied().collect())
}

#[test]
fn a_window_model_lifts_its_tracks_like_predict_and_refuses_other_lengths() {
    let dir = common::scratch("export-window");
    std::fs::create_dir_all(&dir).unwrap();
    let checkpoint = window_checkpoint(&dir);
    let onnx = dir.join("window.onnx");
    let e = export(&checkpoint, &onnx).unwrap();
    assert_eq!(e.window, W);
    let (k, up) = cameras();
    let batch = tracks();
    let got = run(&onnx, &batch, W, &k, &up).unwrap();
    let want = reference(&checkpoint, &batch, &k, &up);
    let d = got.iter().zip(&want).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
    eprintln!("window {W}: max |onnx - mvlift| = {d:.2e} mm");
    assert!(d <= TOL_MM, "max difference {d} mm");
    // the neighbours count: row 0 with its neighbours removed lifts otherwise
    let mut alone = batch.clone();
    for f in (0..W).filter(|&f| f != W / 2) {
        alone[3 * f * J..3 * (f + 1) * J].fill(0.0);
    }
    let moved = run(&onnx, &alone, W, &k, &up).unwrap();
    let row0 = |p: &[f32]| p[..3 * J].to_vec();
    assert!(row0(&moved).iter().zip(row0(&got)).any(|(a, b)| (a - b).abs() > 1.0));
    // another window length: refused by the graph's shape, not read as something else
    for frames in [W - 2, W + 2, 1] {
        let other = vec![0.5; 3 * frames * J * 3];
        assert!(run(&onnx, &other, frames, &k, &up).is_err(), "{frames} frames were accepted");
    }
}
