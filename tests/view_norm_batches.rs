//! `[model] view_norm` in the batches: every view is replaced by its virtual camera, and the
//! weak and strong losses, unchanged, keep their meaning on it. On noise-free data from the
//! strongly rolled `rolled4` rig:
//!
//! - the batch's camera is `(R_v R, R_v t, K)`, `R_v` a rotation (kept in `view_rot`), the 3D
//!   targets are `R_v` times the real camera's, the virtual camera has zero roll;
//! - the triangulated pose, re-projected through the virtual cameras, lands on the warped 2D
//!   (`L_R` at the truth is ~0, as it is for the real cameras);
//! - predictions turned by `R_v` give the same world poses: `L_M` is the same, and with a Huber
//!   threshold so large that every term is quadratic (a sum of squares, which a rotation keeps),
//!   so are `L_S` and, for `upright` (a turn of the image about its principal point), `L_R`;
//! - a rolled camera's network input equals the same camera's unrolled.

mod common;

use glam::{Mat3, Vec3};
use mvlift::config::{InputNorm, ViewNorm};
use mvlift::cpu::geometry::LossBatch;
use mvlift::cpu::loss_step::{losses_forward, Settings};
use mvlift::data::batching::batch::Batch;
use mvlift::data::batching::batcher::Batcher;
use mvlift::data::batching::normalize::Normalizer;
use mvlift::data::frame::Dataset;
use mvlift::data::synth::NoiseConfig;
use mvlift::data::synth::{generate, RigKind, SynthConfig};
use mvlift::loader::panoptic::load_dataset;
use mvlift::loader::LoadOptions;
use mvlift::loss_config::{LengthUnit, LossConfig, Projection};
use mvlift::skeleton::SkeletonKind;
use mvlift::triangulate::{triangulate_dataset, TriangulateOptions};

const UP: Vec3 = Vec3::new(0.0, -1.0, 0.0);

/// Noise-free `rolled4` frames, loaded and triangulated.
fn rolled_dataset(name: &str) -> Dataset {
    let dir = common::scratch(name);
    let cfg = SynthConfig {
        noise: NoiseConfig::none(),
        subjects: 3,
        frames_per_sequence: 8,
        ..SynthConfig::tiny()
    }
    .with_rig(RigKind::Rolled4);
    generate(&cfg, &dir.join("d"), false).unwrap();
    let (mut data, _) = load_dataset(
        &dir.join("d"),
        &LoadOptions { skeleton: SkeletonKind::Body, ..LoadOptions::default() },
    )
    .unwrap();
    triangulate_dataset(&mut data, &TriangulateOptions::default());
    std::fs::remove_dir_all(&dir).ok();
    data
}

/// Every evaluation batch of `data` with `view` (statistics fitted the same way).
fn batches(data: &Dataset, input: InputNorm, view: ViewNorm) -> (Normalizer, Vec<Batch>) {
    let ups = vec![UP; data.sequences.len()];
    let frames = data.all_frames();
    let norm = Normalizer::fit_turned(data, &frames, input, view, Some(&ups)).unwrap();
    let b = Batcher::turned(data, &frames, 4, 5, 0, &norm, false, Some(&ups)).unwrap();
    let out = b.eval().collect();
    (norm, out)
}

fn mat(rows: &[f32]) -> Mat3 {
    Mat3::from_cols_slice(rows).transpose()
}

fn max_abs(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max)
}

fn settings(delta: f32) -> Settings<f32> {
    let cfg = LossConfig {
        projection: Projection::Perspective,
        delta,
        length_unit: LengthUnit::Cm,
        ..LossConfig::paper()
    };
    Settings::from_config(&cfg)
}

#[test]
fn the_batch_holds_the_virtual_cameras() {
    let data = rolled_dataset("vn-cameras");
    let (_, real) = batches(&data, InputNorm::Camera, ViewNorm::None);
    for view in [ViewNorm::Upright, ViewNorm::LookAtRoot] {
        let (_, turned) = batches(&data, InputNorm::Camera, view);
        assert_eq!(real.len(), turned.len());
        let mut largest_turn = 0.0f32;
        for (a, b) in real.iter().zip(&turned) {
            assert_eq!(
                (a.frame_ids.clone(), a.view_mask.clone(), a.cameras.clone()),
                (b.frame_ids.clone(), b.view_mask.clone(), b.cameras.clone())
            );
            assert_eq!(
                (a.root.clone(), a.intr.clone()),
                (b.root.clone(), b.intr.clone()),
                "the root is a world point, K is kept"
            );
            for s in (0..a.samples()).filter(|&s| a.view_mask[s] > 0.0) {
                let r_v = mat(&b.view_rot[9 * s..9 * s + 9]);
                assert!(
                    (r_v * r_v.transpose() - Mat3::IDENTITY)
                        .abs()
                        .to_cols_array()
                        .iter()
                        .all(|&e| e < 1e-5)
                        && (r_v.determinant() - 1.0).abs() < 1e-5
                );
                largest_turn = (r_v - Mat3::IDENTITY)
                    .to_cols_array()
                    .iter()
                    .fold(largest_turn, |m, e| m.max(e.abs()));
                let (r, t) =
                    (mat(&a.rot[9 * s..9 * s + 9]), Vec3::from_slice(&a.trans[3 * s..3 * s + 3]));
                assert!(
                    max_abs(
                        &(r_v * r).transpose().to_cols_array(),
                        &mat(&b.rot[9 * s..9 * s + 9]).transpose().to_cols_array()
                    ) < 1e-5
                );
                assert!(((r_v * t) - Vec3::from_slice(&b.trans[3 * s..3 * s + 3])).length() < 1e-2);
                // zero roll: the virtual camera's x axis is horizontal, its y axis points down
                let virtual_up = mat(&b.rot[9 * s..9 * s + 9]) * UP;
                assert!(
                    virtual_up.x.abs() < 1e-5 && virtual_up.y < 0.0,
                    "{view:?}: {virtual_up:?}"
                );
                let j = a.joints;
                for k in 0..j {
                    let x = Vec3::from_slice(&a.target3d[3 * (s * j + k)..3 * (s * j + k) + 3]);
                    let y = Vec3::from_slice(&b.target3d[3 * (s * j + k)..3 * (s * j + k) + 3]);
                    assert!((r_v * x - y).length() < 1e-2, "{view:?}: target {x:?} -> {y:?}");
                }
            }
        }
        assert!(
            largest_turn > 0.3,
            "{view:?}: rolled4's cameras must be turned (largest entry change {largest_turn})"
        );
    }
}

#[test]
fn the_losses_keep_their_meaning_on_the_virtual_cameras() {
    let data = rolled_dataset("vn-losses");
    let (_, real) = batches(&data, InputNorm::Camera, ViewNorm::None);
    for view in [ViewNorm::Upright, ViewNorm::LookAtRoot] {
        let (_, turned) = batches(&data, InputNorm::Camera, view);
        for (a, b) in real.iter().zip(&turned) {
            let j = a.joints;
            let (mu, sigma) = (vec![0.0; 3 * j], vec![1.0; 3 * j]);
            // predictions: the targets plus a perturbation, and the same turned by R_v
            let noise = common::uniform(7, a.samples() * 3 * j, -60.0, 60.0);
            let xa: Vec<f32> = a.target3d.iter().zip(&noise).map(|(t, n)| t + n).collect();
            let mut xb = xa.clone();
            for s in 0..a.samples() {
                let r_v = mat(&b.view_rot[9 * s..9 * s + 9]);
                for k in 0..j {
                    let p = &mut xb[3 * (s * j + k)..3 * (s * j + k) + 3];
                    p.copy_from_slice(&(r_v * Vec3::from_slice(p)).to_array());
                }
            }
            for delta in [1.0, 1e6] {
                let la =
                    losses_forward(&settings(delta), &LossBatch::from_batch(a), &xa, &mu, &sigma);
                let lb =
                    losses_forward(&settings(delta), &LossBatch::from_batch(b), &xb, &mu, &sigma);
                // the same world poses, so the same mean pose and consistency term
                assert!(max_abs(&la.w, &lb.w) < 1e-2 && max_abs(&la.wbar, &lb.wbar) < 1e-2);
                let rel = |x: f32, y: f32| (x - y).abs() / x.abs().max(1e-12);
                assert!(
                    rel(la.terms.l_m, lb.terms.l_m) < 1e-4,
                    "{view:?} delta {delta}: L_M {} vs {}",
                    la.terms.l_m,
                    lb.terms.l_m
                );
                if delta > 1.0 {
                    // quadratic everywhere: sums of squares, which a rotation keeps
                    assert!(
                        rel(la.terms.l_s, lb.terms.l_s) < 1e-4,
                        "{view:?}: L_S {} vs {}",
                        la.terms.l_s,
                        lb.terms.l_s
                    );
                    if view == ViewNorm::Upright {
                        // a turn of the image about the principal point (fy = fx within 0.2 %)
                        assert!(
                            rel(la.terms.l_r, lb.terms.l_r) < 1e-2,
                            "upright: L_R {} vs {}",
                            la.terms.l_r,
                            lb.terms.l_r
                        );
                    }
                }
            }
            // at the (noise-free) triangulated pose, the virtual cameras re-project onto the warped 2D
            let at_truth =
                losses_forward(&settings(1.0), &LossBatch::from_batch(b), &b.target3d, &mu, &sigma);
            let real_truth =
                losses_forward(&settings(1.0), &LossBatch::from_batch(a), &a.target3d, &mu, &sigma);
            assert!(
                at_truth.terms.l_r < 1e-4 && real_truth.terms.l_r < 1e-4,
                "{view:?}: L_R at the truth {} (real cameras {})",
                at_truth.terms.l_r,
                real_truth.terms.l_r
            );
            // and the perturbation is seen: the check could fail
            let off = losses_forward(&settings(1.0), &LossBatch::from_batch(b), &xb, &mu, &sigma);
            assert!(off.terms.l_r > 1.0 && off.terms.l_m > 0.1);
        }
    }
}

#[test]
fn a_rolled_camera_has_the_unrolled_cameras_input() {
    // one frame seen by a camera and by the same camera rolled 26 degrees about its optical axis
    let mut data = rolled_dataset("vn-input");
    data.sequences.truncate(1);
    let seq = &mut data.sequences[0];
    let mut rolled = seq.cameras[2].clone();
    let level = rolled.clone();
    let roll = Mat3::from_rotation_z(26f32.to_radians());
    rolled.r = roll * level.r;
    rolled.t = roll * level.t;
    rolled.name = "rolled".into();
    seq.cameras.push(rolled.clone());
    let rolled_index = seq.cameras.len() - 1;
    for f in &mut seq.frames {
        let truth = f.truth.clone().unwrap();
        if let Some(v) = f.views.iter().find(|v| v.camera == 2).cloned() {
            // the rolled camera's pixels of the same (noise-free: exactly projected) joints
            let joints =
                truth
                    .joints
                    .iter()
                    .zip(&v.vis)
                    .map(|(x, w)| {
                        if *w > 0.0 {
                            rolled.project_pinhole(*x).unwrap()
                        } else {
                            glam::Vec2::ZERO
                        }
                    })
                    .collect();
            f.views.push(mvlift::data::frame::View {
                camera: rolled_index,
                joints,
                vis: v.vis.clone(),
            });
        }
    }
    for (view, same) in
        [(ViewNorm::Upright, true), (ViewNorm::LookAtRoot, true), (ViewNorm::None, false)]
    {
        let ups = vec![UP];
        let frames = data.all_frames();
        let norm =
            Normalizer::fit_turned(&data, &frames, InputNorm::Camera, view, Some(&ups)).unwrap();
        let b = Batcher::turned(&data, &frames, 5, 4, 0, &norm, true, Some(&ups)).unwrap();
        let mut compared = 0;
        for batch in b.eval() {
            let d = batch.in_dim;
            for f in 0..batch.frames {
                let slot = |cam: usize| {
                    (0..batch.views).find(|&v| {
                        batch.view_mask[f * batch.views + v] > 0.0
                            && batch.cameras[f * batch.views + v] == cam
                    })
                };
                let (Some(a), Some(c)) = (slot(2), slot(rolled_index)) else { continue };
                let (sa, sc) = (f * batch.views + a, f * batch.views + c);
                let diff =
                    max_abs(&batch.input[sa * d..(sa + 1) * d], &batch.input[sc * d..(sc + 1) * d]);
                if same {
                    assert!(diff < 2e-3, "{view:?}: inputs differ by {diff}");
                } else {
                    assert!(
                        diff > 0.05,
                        "without view_norm the roll must change the input ({diff})"
                    );
                }
                compared += 1;
            }
        }
        assert!(compared >= 6, "{compared} frames compared");
    }
}
