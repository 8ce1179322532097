//! `mvlift export`: the .onnx file, run by a pure-Rust ONNX runtime (tract), lifts a batch of raw
//! detections (missing joints, a joint at (0, 0), a row without its root) to the same poses as
//! mvlift's own evaluation forward; its metadata describes the model; bad input is refused and
//! leaves no file.

mod common;

use std::path::{Path, PathBuf};

use glam::{Mat3, Vec3};
use mvlift::backend::Backend;
use mvlift::checkpoint::trained::{self, Progress};
use mvlift::config::ViewNorm;
use mvlift::config::{BackendKind, Config};
use mvlift::cpu::CpuBackend;
use mvlift::data::batching::normalize::{InputNorm, Normalizer};
use mvlift::data::batching::view_norm::{rotate_poses, turn_in_camera};
use mvlift::data::formats::openpose::{parse_keypoints, ReadOptions};
use mvlift::export::proto::onnx::ModelProto;
use mvlift::export::{export, OPSET};
use mvlift::predict::lifter::{Lifter, View2d};
use mvlift::predict::uncalibrated;
use mvlift::skeleton::SkeletonKind;
use mvlift::train::settings::mlp_spec;
use prost::Message as _;
use tract_onnx::prelude::*;

/// The body's joint count, and the root (Neck) of both skeletons.
const J: usize = 18;
const ROOT: usize = 1;

/// Export and reference may differ by float rounding only: the folded batch norms round once
/// where the CPU rounds per op (~1e-7 relative), and the output is scaled by sigma_3d of up to
/// 250 mm; measured 5e-4 to 6e-4 mm here. 0.01 mm is the bound, ~20x above that.
const TOL_MM: f32 = 0.01;

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mvlift-export-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A checkpoint of a seeded random body network whose batch norms are far from the identity
/// (random gamma, beta, running mean and variance), so that folding them is exercised.
fn random_checkpoint(dir: &Path, seed: u64, visibility_input: bool) -> PathBuf {
    skeleton_checkpoint(dir, seed, visibility_input, SkeletonKind::Body, InputNorm::Pixels)
}

/// [`random_checkpoint`] for either skeleton and any input convention (2D statistics in its units).
fn skeleton_checkpoint(
    dir: &Path,
    seed: u64,
    visibility_input: bool,
    kind: SkeletonKind,
    input: InputNorm,
) -> PathBuf {
    view_checkpoint(dir, seed, visibility_input, kind, input, ViewNorm::None)
}

/// [`skeleton_checkpoint`] of a model that turns views (`view_norm`).
fn view_checkpoint(
    dir: &Path,
    seed: u64,
    visibility_input: bool,
    kind: SkeletonKind,
    input: InputNorm,
    view: ViewNorm,
) -> PathBuf {
    let j = kind.joints();
    let mut cfg = Config::default();
    cfg.data.skeleton = kind;
    if kind.has_hands() {
        cfg.data.source = mvlift::config::Source::Panoptic; // the synthetic rig has no hands
    }
    cfg.model.hidden = 24;
    cfg.model.visibility_input = visibility_input;
    cfg.model.input_norm = input;
    cfg.model.view_norm = view;
    cfg.train.backend = BackendKind::Cpu;
    let spec = mlp_spec(&cfg, j);
    let mut backend = CpuBackend::new(&spec, 8, seed).unwrap();
    let pl = spec.param_layout();
    let mut params = backend.params().unwrap();
    for (k, bn) in pl.batchnorms.iter().enumerate() {
        let s = seed * 100 + k as u64;
        params[pl.layout.tensors[bn.gamma].range()].copy_from_slice(&common::uniform(
            s,
            spec.hidden,
            0.5,
            1.5,
        ));
        params[pl.layout.tensors[bn.beta].range()].copy_from_slice(&common::uniform(
            s + 50,
            spec.hidden,
            -0.5,
            0.5,
        ));
    }
    let last = pl.linears.last().unwrap().bias.unwrap();
    params[pl.layout.tensors[last].range()].copy_from_slice(&common::uniform(
        seed + 7,
        3 * j,
        -0.3,
        0.3,
    ));
    backend.set_params(&params).unwrap();
    let sl = spec.state_layout();
    let mut state = vec![0.0; sl.total];
    for (k, t) in sl.tensors.iter().enumerate() {
        let h = spec.hidden;
        state[t.offset..t.offset + h].copy_from_slice(&common::uniform(
            seed + 20 + k as u64,
            h,
            -1.0,
            1.0,
        ));
        state[t.offset + h..t.offset + 2 * h].copy_from_slice(&common::uniform(
            seed + 40 + k as u64,
            h,
            0.3,
            3.0,
        ));
    }
    backend.set_bn_state(&state).unwrap();
    let mut mu_3d = common::uniform(seed + 1, 3 * j, -300.0, 300.0);
    let mut sigma_3d = common::uniform(seed + 2, 3 * j, 50.0, 250.0);
    mu_3d[3 * ROOT..3 * ROOT + 3].fill(0.0);
    sigma_3d[3 * ROOT..3 * ROOT + 3].fill(0.0);
    // one pixel in the convention's units: a focal length of ~1500 px, a pose ~120 px in size
    let px = match input {
        InputNorm::Pixels => 1.0,
        InputNorm::Camera => 1.0 / 1500.0,
        InputNorm::PoseScale => 1.0 / 120.0,
    };
    let mut mu_2d: Vec<f32> =
        common::uniform(seed + 3, 2 * j, -80.0, 80.0).iter().map(|v| v * px).collect();
    mu_2d[2 * ROOT..2 * ROOT + 2].fill(0.0);
    let mut sigma_2d: Vec<f32> =
        common::uniform(seed + 4, 2 * j, 20.0, 90.0).iter().map(|v| v * px).collect();
    sigma_2d[2 * ROOT..2 * ROOT + 2].fill(1.0);
    let norm = Normalizer {
        joints: j,
        root: ROOT,
        input,
        view,
        mu_2d,
        sigma_2d,
        mu_3d,
        sigma_3d,
        window: 1,
    };
    let path = dir.join(format!(
        "random-{seed}-{}-{}-{}.safetensors",
        kind.as_str(),
        input.as_str(),
        view.as_str()
    ));
    trained::save(&path, &backend, &cfg, kind, &norm, &Progress::start()).unwrap();
    path
}

/// A detector's batch (N, J, 3): people around (900, 500) px with full confidence, except
/// row 1: three joints missing (confidence 0, and -0.2 with a position); row 2: a joint with
/// confidence but at (0, 0) (missing for OpenPose); row 3: the root missing.
fn detections(n: usize, j: usize) -> Vec<f32> {
    let xy = common::uniform(99, n * j * 2, -150.0, 150.0);
    let conf = common::uniform(98, n * j, 0.05, 1.0);
    let mut out = Vec::with_capacity(n * j * 3);
    for r in 0..n {
        for k in 0..j {
            let i = r * j + k;
            out.extend([900.0 + xy[2 * i], 500.0 + 1.5 * xy[2 * i + 1], conf[i]]);
        }
    }
    let at = |r: usize, k: usize| 3 * (r * j + k);
    for (k, c) in [(4, 0.0), (10, 0.0), (16, -0.2)] {
        out[at(1, k) + 2] = c;
    }
    out[at(2, 7)] = 0.0;
    out[at(2, 7) + 1] = 0.0;
    out[at(3, ROOT) + 2] = 0.0;
    out
}

/// mvlift's own lift of every row (N, J, 3): each row read as an OpenPose file (the reader's
/// missing-joint rule), turned into its virtual camera for a `view_norm` model
/// (`turn_in_camera`), `Normalizer::to_input`, the CPU backend's evaluation forward, the
/// un-normalisation and the turn back. Usable rows are also lifted by `Lifter::lift` (predict's
/// path). `intrinsics` (N, 3, 3) row-major, for a `camera` input or `view_norm` model; `ups`
/// (N, 3), the world's up per row, for a `view_norm` model.
fn reference(checkpoint: &Path, batch: &[f32], intrinsics: Option<&[f32]>) -> Vec<f32> {
    reference_turned(checkpoint, batch, intrinsics, None)
}

fn reference_turned(
    checkpoint: &Path,
    batch: &[f32],
    intrinsics: Option<&[f32]>,
    ups: Option<&[f32]>,
) -> Vec<f32> {
    let camera = uncalibrated("test");
    let mut lifter =
        Lifter::open(checkpoint, &mvlift::backend_select::BackendArgs::on(BackendKind::Cpu), 8)
            .unwrap();
    let kind = lifter.saved.skeleton;
    let j = kind.joints();
    let dets: Vec<_> = batch
        .chunks(3 * j)
        .map(|row| {
            let (body, hands) = row.split_at(3 * J);
            let mut person = serde_json::json!({ "pose_keypoints_2d": body });
            if kind.has_hands() {
                let (left, right) = hands.split_at(hands.len() / 2);
                person["hand_left_keypoints_2d"] = serde_json::json!(left);
                person["hand_right_keypoints_2d"] = serde_json::json!(right);
            }
            let text = serde_json::json!({ "people": [person] }).to_string();
            let opts = ReadOptions::new(kind, &camera);
            parse_keypoints(&text, Path::new("row.json"), &opts).unwrap().people.remove(0)
        })
        .collect();
    let (norm, flags, in_dim) =
        (lifter.saved.norm.clone(), lifter.saved.spec.visibility_input, lifter.saved.spec.in_dim());
    let k: Vec<Mat3> = match intrinsics {
        Some(k) => k.chunks(9).map(|r| Mat3::from_cols_slice(r).transpose()).collect(),
        None => vec![Mat3::IDENTITY; dets.len()],
    };
    let up: Vec<Option<Vec3>> = match ups {
        Some(u) => u.chunks(3).map(|u| Some(Vec3::from_slice(u))).collect(),
        None => vec![None; dets.len()],
    };
    let turned: Vec<_> = dets
        .iter()
        .zip(&k)
        .zip(&up)
        .map(|((d, k), u)| turn_in_camera(norm.view, *u, k, &d.joints, &d.vis, norm.root))
        .collect();
    let mut input = vec![0.0; dets.len() * in_dim]; // (N, in_dim)
    for ((t, x), k) in turned.iter().zip(input.chunks_mut(in_dim)).zip(&k) {
        norm.to_input(&t.joints, &t.vis, k, flags, x).unwrap();
    }
    let xn = lifter.backend_mut().predict(&input, dets.len()).unwrap(); // (N, 3J)
    let mut out = vec![0.0; xn.len()];
    for ((o, x), t) in out.chunks_mut(3 * j).zip(xn.chunks(3 * j)).zip(&turned) {
        norm.unnormalize_3d(x, o);
        rotate_poses(&t.rotation().transpose(), o);
    }
    let with_root: Vec<usize> =
        (0..dets.len()).filter(|&r| norm.usable(&dets[r].joints, &dets[r].vis)).collect();
    let views: Vec<View2d> = with_root
        .iter()
        .map(|&r| View2d {
            joints: &dets[r].joints,
            vis: &dets[r].vis,
            intrinsics: k[r],
            up: up[r],
        })
        .collect();
    let lifted = lifter.lift(&views).unwrap();
    for (k, &r) in with_root.iter().enumerate() {
        // the same operations in the same order: bit for bit (the turn back included)
        assert_eq!(
            &lifted[k * 3 * j..(k + 1) * 3 * j],
            &out[r * 3 * j..(r + 1) * 3 * j],
            "predict's lift of row {r}"
        );
    }
    out
}

/// Runs the .onnx file with tract on `batch` (N, J, 3) (and `intrinsics` (N, 3, 3) for a
/// `camera` input model); returns `pose3d` (N, J, 3).
fn run_onnx(onnx: &Path, batch: &[f32], j: usize, intrinsics: Option<&[f32]>) -> Vec<f32> {
    run_onnx_turned(onnx, batch, j, intrinsics, None)
}

/// [`run_onnx`] of a `view_norm` model, with `ups` (N, 3).
fn run_onnx_turned(
    onnx: &Path,
    batch: &[f32],
    j: usize,
    intrinsics: Option<&[f32]>,
    ups: Option<&[f32]>,
) -> Vec<f32> {
    let model = tract_onnx::onnx()
        .model_for_path(onnx)
        .unwrap()
        .into_optimized()
        .unwrap()
        .into_runnable()
        .unwrap();
    let n = batch.len() / (3 * j);
    let mut inputs = tvec!(Tensor::from_shape(&[n, j, 3], batch).unwrap().into());
    if let Some(k) = intrinsics {
        inputs.push(Tensor::from_shape(&[n, 3, 3], k).unwrap().into());
    }
    if let Some(u) = ups {
        inputs.push(Tensor::from_shape(&[n, 3], u).unwrap().into());
    }
    let out = model.run(inputs).unwrap();
    assert_eq!(out[0].shape(), &[n, j, 3]);
    out[0].to_plain_array_view::<f32>().unwrap().iter().copied().collect()
}

fn max_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max)
}

#[test]
fn onnx_lifts_like_mvlift_with_and_without_visibility_flags() {
    let dir = scratch("match");
    for flags in [true, false] {
        let checkpoint = random_checkpoint(&dir, 3 + flags as u64, flags);
        let onnx = dir.join(format!("lifter-{flags}.onnx"));
        let e = export(&checkpoint, &onnx).unwrap();
        assert_eq!((e.joints, e.visibility_input), (J, flags));
        let batch = detections(7, J);
        let want = reference(&checkpoint, &batch, None);
        let got = run_onnx(&onnx, &batch, J, None);
        let d = max_diff(&got, &want);
        eprintln!("visibility_input {flags}: max |onnx - mvlift| = {d:.2e} mm");
        assert!(d <= TOL_MM, "visibility_input {flags}: max difference {d} mm");
        for r in 0..7 {
            assert!(
                got[(r * J + ROOT) * 3..(r * J + ROOT) * 3 + 3].iter().all(|&v| v == 0.0),
                "row {r}: root not 0"
            );
        }
        // the missing joints changed the poses: rows 1-3 differ from the same people complete
        let mut complete = batch.clone();
        for v in complete.chunks_mut(3) {
            v[2] = 0.9;
            if v[0] == 0.0 {
                v[0] = 700.0;
            }
        }
        let full = run_onnx(&onnx, &complete, J, None);
        for r in 1..4 {
            let row = |p: &[f32]| p[r * 3 * J..(r + 1) * 3 * J].to_vec();
            assert!(
                max_diff(&row(&full), &row(&got)) > 1.0,
                "row {r}: its missing joints made no difference"
            );
        }
        // dynamic N: one row alone gives that row of the batch
        let one = run_onnx(&onnx, &batch[..3 * J], J, None);
        assert!(max_diff(&one, &got[..3 * J]) <= TOL_MM);
    }
}

#[test]
fn a_body_and_hands_model_lifts_like_mvlift() {
    let dir = scratch("hands");
    let kind = SkeletonKind::BodyHands;
    let checkpoint = skeleton_checkpoint(&dir, 9, true, kind, InputNorm::Pixels);
    let onnx = dir.join("hands.onnx");
    export(&checkpoint, &onnx).unwrap();
    let mut batch = detections(5, kind.joints());
    // row 4: no right hand at all, as OpenPose writes a hand it did not find
    let right = 3 * (5 * kind.joints() - mvlift::skeleton::HAND_JOINTS);
    batch[right..].fill(0.0);
    let d = max_diff(
        &run_onnx(&onnx, &batch, kind.joints(), None),
        &reference(&checkpoint, &batch, None),
    );
    eprintln!("body-hands: max |onnx - mvlift| = {d:.2e} mm");
    assert!(d <= TOL_MM, "body-hands: max difference {d} mm");
}

/// Per row a camera matrix (N, 3, 3) row-major: focal lengths 1300 to 1800 px, a small skew,
/// principal points off the centre, last row (0, 0, 1).
fn intrinsics(n: usize) -> Vec<f32> {
    (0..n)
        .flat_map(|r| {
            let f = 1300.0 + 70.0 * r as f32;
            [
                f,
                0.4 * r as f32,
                960.0 + 9.0 * r as f32,
                0.0,
                1.02 * f,
                540.0 - 7.0 * r as f32,
                0.0,
                0.0,
                1.0,
            ]
        })
        .collect()
}

#[test]
fn camera_and_pose_scale_models_lift_like_mvlift() {
    let dir = scratch("input-norm");
    let n = 7;
    let k = intrinsics(n);
    let mut batch = detections(n, J);
    // row 5: the root and one other joint only, no measurable pose scale
    for j in (0..J).filter(|&j| j != ROOT && j != 2) {
        batch[3 * (5 * J + j) + 2] = 0.0;
    }
    for input in [InputNorm::Camera, InputNorm::PoseScale] {
        let checkpoint = skeleton_checkpoint(&dir, 21, true, SkeletonKind::Body, input);
        let onnx = dir.join(format!("{}.onnx", input.as_str()));
        assert_eq!(export(&checkpoint, &onnx).unwrap().input_norm, input);
        let intr = input.needs_intrinsics().then_some(k.as_slice());
        let got = run_onnx(&onnx, &batch, J, intr);
        let d = max_diff(&got, &reference(&checkpoint, &batch, intr));
        eprintln!("input_norm {}: max |onnx - mvlift| = {d:.2e} mm", input.as_str());
        assert!(d <= TOL_MM, "input_norm {}: max difference {d} mm", input.as_str());
        let model = ModelProto::decode(std::fs::read(&onnx).unwrap().as_slice()).unwrap();
        let meta =
            |key: &str| model.metadata_props.iter().find(|p| p.key == key).unwrap().value.clone();
        assert_eq!(meta("input_norm"), input.as_str());
        assert!(meta("input_convention").contains(input.as_str()));
        assert_eq!(model.graph.unwrap().input.len(), 1 + input.needs_intrinsics() as usize);
    }
    // the camera model reads K: another focal length moves the poses, the same focal length with
    // the pixels scaled about the principal point does not
    let onnx = dir.join("camera.onnx");
    let base = run_onnx(&onnx, &batch, J, Some(&k));
    let mut longer = k.clone();
    let mut zoomed = batch.clone();
    for r in 0..n {
        let (f, c) = (&mut longer[9 * r..9 * r + 9], [k[9 * r + 2], k[9 * r + 5]]);
        f[0] *= 1.5;
        f[1] *= 1.5;
        f[4] *= 1.5;
        for j in 0..J {
            let p = &mut zoomed[3 * (r * J + j)..3 * (r * J + j) + 2];
            if p[0] != 0.0 || p[1] != 0.0 {
                p[0] = c[0] + 1.5 * (p[0] - c[0]);
                p[1] = c[1] + 1.5 * (p[1] - c[1]);
            }
        }
    }
    assert!(
        max_diff(&run_onnx(&onnx, &batch, J, Some(&longer)), &base) > 1.0,
        "the focal length made no difference"
    );
    let d = max_diff(&run_onnx(&onnx, &zoomed, J, Some(&longer)), &base);
    assert!(d <= TOL_MM, "zoom with the pixels: {d} mm");
}

/// Per row the world's up in camera coordinates (N, 3): level, rolled both ways, tilted, a camera
/// looking straight down (degenerate: not turned), one without a world (0, 0, 0: not turned).
fn ups(n: usize) -> Vec<f32> {
    let some = [
        [0.0, -1.0, 0.0],
        [0.45, -0.88, 0.15],
        [0.0, 0.0, -1.0],
        [0.0, 0.0, 0.0],
        [-0.3, -0.9, -0.3],
        [-0.5, -0.7, 0.5],
        [0.2, -2.0, 0.4],
    ];
    (0..n).flat_map(|r| some[r % some.len()]).collect()
}

#[test]
fn view_norm_models_lift_like_mvlift() {
    let dir = scratch("view-norm");
    let n = 7;
    let (k, u) = (intrinsics(n), ups(n));
    let batch = detections(n, J);
    for view in [ViewNorm::Upright, ViewNorm::LookAtRoot] {
        for input in [InputNorm::Pixels, InputNorm::Camera] {
            let checkpoint = view_checkpoint(&dir, 31, true, SkeletonKind::Body, input, view);
            let onnx = dir.join(format!("{}-{}.onnx", view.as_str(), input.as_str()));
            let e = export(&checkpoint, &onnx).unwrap();
            assert_eq!((e.view_norm, e.input_norm), (view, input));
            let got = run_onnx_turned(&onnx, &batch, J, Some(&k), Some(&u));
            let want = reference_turned(&checkpoint, &batch, Some(&k), Some(&u));
            let d = max_diff(&got, &want);
            eprintln!(
                "view_norm {} input_norm {}: max |onnx - mvlift| = {d:.2e} mm",
                view.as_str(),
                input.as_str()
            );
            assert!(
                d <= TOL_MM,
                "view_norm {} input_norm {}: max difference {d} mm",
                view.as_str(),
                input.as_str()
            );
            // the turning is in the graph: a rolled up direction moves the pose of a rolled row
            // (rows 2 and 3 are not turned at all: their up is vertical or absent)
            let level: Vec<f32> = (0..n).flat_map(|_| [0.0, -1.0, 0.0]).collect();
            let flat = run_onnx_turned(&onnx, &batch, J, Some(&k), Some(&level));
            let row = |p: &[f32], r: usize| p[r * 3 * J..(r + 1) * 3 * J].to_vec();
            assert!(
                max_diff(&row(&flat, 1), &row(&got, 1)) > 1.0,
                "{view:?}: the up direction made no difference"
            );
            let model = ModelProto::decode(std::fs::read(&onnx).unwrap().as_slice()).unwrap();
            let meta = |key: &str| {
                model.metadata_props.iter().find(|p| p.key == key).unwrap().value.clone()
            };
            assert_eq!(meta("view_norm"), view.as_str());
            assert!(meta("input_convention").contains("up float32 [N, 3]"));
            let names: Vec<String> =
                model.graph.unwrap().input.iter().map(|i| i.name.clone()).collect();
            assert_eq!(names, ["keypoints", "intrinsics", "up"]);
        }
    }
}

#[test]
fn a_different_checkpoint_is_caught_by_the_comparison() {
    // The comparison above is sensitive: another seed's export is far from this reference.
    let dir = scratch("other");
    let (a, b) = (random_checkpoint(&dir, 11, true), random_checkpoint(&dir, 12, true));
    let onnx = dir.join("b.onnx");
    export(&b, &onnx).unwrap();
    let batch = detections(5, J);
    let d = max_diff(&run_onnx(&onnx, &batch, J, None), &reference(&a, &batch, None));
    assert!(d > 10.0, "two random networks agree to {d} mm");
}

#[test]
fn the_model_describes_itself() {
    let dir = scratch("meta");
    let checkpoint = random_checkpoint(&dir, 5, true);
    let onnx = dir.join("lifter.onnx");
    let e = export(&checkpoint, &onnx).unwrap();
    let model = ModelProto::decode(std::fs::read(&onnx).unwrap().as_slice()).unwrap();
    assert_eq!(model.opset_import.len(), 1);
    assert!(model.opset_import[0].version >= 13 && model.opset_import[0].version == OPSET);
    let meta = |k: &str| {
        model
            .metadata_props
            .iter()
            .find(|p| p.key == k)
            .unwrap_or_else(|| panic!("no metadata `{k}`"))
            .value
            .clone()
    };
    let names: Vec<String> = serde_json::from_str(&meta("joint_names")).unwrap();
    assert_eq!(names, SkeletonKind::Body.skeleton().joints);
    assert_eq!(meta("root_joint"), "Neck");
    assert_eq!(meta("skeleton"), "body");
    assert!(meta("units").contains("millimetres"));
    assert!(meta("input_convention").contains("confidence"));
    assert_eq!(meta("mvlift_version"), env!("CARGO_PKG_VERSION"));
    let sha = mvlift::export::metadata::sha256_hex(&std::fs::read(&checkpoint).unwrap());
    assert_eq!(
        (meta("checkpoint_sha256"), e.checkpoint_sha256.clone()),
        (sha.clone(), sha.clone())
    );
    assert_eq!(sha.len(), 64);
    let graph = model.graph.unwrap();
    assert_eq!(graph.input.len(), 1);
    assert_eq!(
        (graph.input[0].name.as_str(), graph.output[0].name.as_str()),
        ("keypoints", "pose3d")
    );
    // no batch norm or dropout left: folded, evaluation mode
    assert!(graph
        .node
        .iter()
        .all(|n| !matches!(n.op_type.as_str(), "BatchNormalization" | "Dropout")));
    assert_eq!(graph.node.iter().filter(|n| n.op_type == "Gemm").count(), 6);
}

#[test]
fn bad_input_is_refused_and_leaves_no_file() {
    let dir = scratch("bad");
    let missing = dir.join("no-such.safetensors");
    let onnx = dir.join("out.onnx");
    let err = export(&missing, &onnx).unwrap_err().to_string();
    assert!(err.contains("no-such.safetensors"), "{err}");
    assert!(!onnx.exists());

    let not_a_checkpoint = dir.join("junk.safetensors");
    std::fs::write(&not_a_checkpoint, b"not a checkpoint").unwrap();
    let err = export(&not_a_checkpoint, &onnx).unwrap_err().to_string();
    assert!(err.contains("junk.safetensors"), "{err}");
    assert!(!onnx.exists());

    let checkpoint = random_checkpoint(&dir, 6, false);
    let err = export(&checkpoint, &dir.join("missing-folder/out.onnx")).unwrap_err().to_string();
    assert!(err.contains("--onnx") && err.contains("missing-folder"), "{err}");
    let err = export(&checkpoint, &dir).unwrap_err().to_string();
    assert!(err.contains("is a folder"), "{err}");
    // only the checkpoints in the folder: no .onnx, no temporary file left behind
    let left: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(left.iter().all(|n| n.ends_with(".safetensors")), "{left:?}");
}

#[test]
fn the_cli_exports_and_says_where() {
    let dir = scratch("cli");
    let checkpoint = random_checkpoint(&dir, 8, true);
    let onnx = dir.join("cli.onnx");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_mvlift"))
        .args(["export", "--checkpoint"])
        .arg(&checkpoint)
        .arg("--onnx")
        .arg(&onnx)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("written to") && stdout.contains("cli.onnx"), "{stdout}");
    let batch = detections(4, J);
    assert!(
        max_diff(&run_onnx(&onnx, &batch, J, None), &reference(&checkpoint, &batch, None))
            <= TOL_MM
    );
}
