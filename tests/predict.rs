//! `mvlift predict` through the library API: a tiny model trained here lifts the synthetic
//! rig's OpenPose folders; fused world poses are compared with the rig's 3D truth; every bad
//! input gives its error and leaves no output.

mod common;
mod predict_fixture;

use std::path::{Path, PathBuf};

use common::copy_dir;
use glam::Vec3;
use mvlift::backend_select::BackendArgs;
use mvlift::camera::Camera;
use mvlift::commands::predict as cmd;
use mvlift::config::{BackendKind, UpSetting};
use mvlift::data::formats::panoptic::calibration::read_calibration;
use mvlift::data::formats::panoptic::calibration::CameraSelection;
use mvlift::data::formats::panoptic::truth3d::read_bodies;
use mvlift::predict::{predict, PredictOptions, Prediction};
use predict_fixture::{body_hands_checkpoint, sequence_inputs, sequences, trained};

fn options(checkpoint: &Path, openpose: &Path, calibration: Option<&Path>) -> PredictOptions {
    let mut o = PredictOptions::new(checkpoint, openpose, calibration.map(Path::to_path_buf));
    o.backend = mvlift::backend_select::BackendArgs::on(BackendKind::Cpu);
    // the subject only: these tests follow one person (the rig adds a bystander now and then;
    // `everyone_is_lifted_with_an_id` below lifts everyone)
    o.people = mvlift::associate::People::One;
    o
}

fn scratch(name: &str) -> PathBuf {
    let d = trained("predict").dir.join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The truth body of frame `n` nearest to `root` (the rig may add a bystander), COCO-18 mm.
fn truth_near(seq: &Path, n: u32, root: Vec3) -> Vec<Option<Vec3>> {
    let bodies =
        read_bodies(&seq.join("hdPose3d_stage1_coco19").join(format!("body3DScene_{n:08}.json")))
            .unwrap();
    let b = bodies
        .iter()
        .min_by(|a, b| {
            (a.pose.joints[1] - root).length().total_cmp(&(b.pose.joints[1] - root).length())
        })
        .unwrap();
    (0..18).map(|j| b.pose.has(j).then(|| b.pose.joints[j])).collect()
}

#[test]
fn fused_world_poses_are_finite_and_near_the_truth() {
    let t = trained("predict");
    let seq = &sequences(t)[0];
    let (openpose, calibration) = sequence_inputs(seq);
    let p = predict(&options(&t.checkpoint, &openpose, Some(&calibration))).unwrap();
    assert_eq!(p.counts.frames_seen, t.config.data.synth.frames);
    assert_eq!(p.cameras.len(), t.config.data.synth.cameras);
    // synthetic frames show the subject to most cameras: every frame should fuse
    assert_eq!(p.counts.frames_fused, p.counts.frames_seen, "{:?} {:?}", p.counts, p.skipped);
    let cams = read_calibration(&calibration, &CameraSelection::default()).unwrap();
    let (mut root_err, mut fused_err, mut unrotated_err, mut n) = (0.0f32, 0.0f32, 0.0f32, 0usize);
    for f in &p.frames {
        let root = Vec3::from(f.root_world.unwrap());
        let fused = f.fused_world.as_ref().unwrap();
        assert!(fused.iter().flatten().all(|v| v.is_finite()), "frame {}", f.frame);
        // the file is self-consistent: fused = mean_i R_i^T X_i + root
        let by_name = |name: &str| cams.iter().find(|c| c.name == name).unwrap();
        for j in 0..18 {
            let mean: Vec3 = f
                .views
                .iter()
                .map(|v| by_name(&v.camera).r.transpose() * Vec3::from(v.pose_camera[j]))
                .sum::<Vec3>()
                / f.views.len() as f32;
            assert!(
                (mean + root - Vec3::from(fused[j])).length() < 1e-2,
                "frame {} joint {j}",
                f.frame
            );
        }
        let truth = truth_near(seq, f.frame, root);
        root_err += (root - truth[1].unwrap()).length();
        for j in (0..18).filter(|&j| j != 1) {
            let Some(x) = truth[j] else { continue };
            fused_err += (Vec3::from(fused[j]) - x).length();
            // the same average without rotating the lifts into the world
            let raw: Vec3 = f.views.iter().map(|v| Vec3::from(v.pose_camera[j])).sum::<Vec3>()
                / f.views.len() as f32;
            unrotated_err += (raw + root - x).length();
            n += 1;
        }
    }
    let root_err = root_err / p.frames.len() as f32;
    let (fused_err, unrotated_err) = (fused_err / n as f32, unrotated_err / n as f32);
    eprintln!("root error {root_err:.1} mm, fused MPJPE {fused_err:.1} mm, un-rotated average {unrotated_err:.1} mm");
    // The root is triangulated from 6 views with detector noise of ~10 px at f ~ 1500 px, 3 m:
    // a few cm at most.
    assert!(root_err < 60.0, "root error {root_err} mm");
    // One epoch of a 16-wide network is little better than the mean pose, but a body placed at
    // the right root in the right orientation is within a few tens of cm of the truth; the
    // un-rotated average mixes the cameras' axes and lands far off.
    assert!(fused_err < 250.0, "fused error {fused_err} mm");
    assert!(fused_err < unrotated_err, "fused {fused_err} mm vs un-rotated {unrotated_err} mm");
}

#[test]
fn output_is_written_atomically_and_parses() {
    let t = trained("predict");
    let seq = &sequences(t)[0];
    let (openpose, calibration) = sequence_inputs(seq);
    let dir = scratch("out");
    let out = dir.join("pred.json");
    let args = cmd::Args {
        checkpoint: t.checkpoint.clone(),
        openpose: Some(openpose),
        calibration: Some(calibration),
        people: mvlift::associate::People::All,
        data: None,
        keypoints: None,
        up: None,
        trust_up: false,
        out: out.clone(),
        force: false,
        backend: BackendArgs { backend: Some(BackendKind::Cpu), ..Default::default() },
    };
    cmd::run(args).unwrap();
    let p = Prediction::read(&out).unwrap();
    assert_eq!(p.joint_names.len(), 18);
    assert_eq!(p.frames.len(), p.counts.frames_written);
    assert!(p.frames.iter().all(|f| f
        .views
        .iter()
        .all(|v| v.pose_camera.len() == 18 && v.pose_camera[p.root] == [0.0; 3])));
    let names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, vec!["pred.json".to_string()], "a temporary file was left behind");
}

#[test]
fn without_calibration_each_view_is_lifted_alone() {
    let t = trained("predict");
    let seq = &sequences(t)[0];
    let (openpose, calibration) = sequence_inputs(seq);
    let plain = predict(&options(&t.checkpoint, &openpose, None)).unwrap();
    assert!(plain.calibration.is_none());
    assert!(plain.frames.iter().all(|f| f.fused_world.is_none() && f.root_world.is_none()));
    assert!(plain.counts.views_lifted >= plain.counts.frames_written);
    // The rig's lenses distort: with the calibration the 2D is undistorted first, so the lifts
    // differ from those of the raw pixels.
    let calibrated = predict(&options(&t.checkpoint, &openpose, Some(&calibration))).unwrap();
    let first = |p: &Prediction| p.frames[0].views[0].pose_camera.clone();
    assert_ne!(first(&plain), first(&calibrated));
}

#[test]
fn a_single_folder_is_one_camera_without_fusion() {
    let t = trained("predict");
    let seq = &sequences(t)[0];
    let (openpose, calibration) = sequence_inputs(seq);
    let folder = openpose.join("hd_00_02");
    // one camera has nothing to estimate the world's up from: the default model (look_at_root)
    // asks for --up, and lifts with it
    let e = predict(&options(&t.checkpoint, &folder, Some(&calibration))).unwrap_err().to_string();
    assert!(e.contains("--up") && e.contains("one camera"), "{e}");
    let mut one = options(&t.checkpoint, &folder, Some(&calibration));
    one.up = Some(UpSetting::parse("-y").unwrap());
    let p = predict(&one).unwrap();
    assert_eq!(p.cameras, vec!["00_02".to_string()]);
    assert!(p
        .frames
        .iter()
        .all(|f| f.views.len() == 1 && f.views[0].camera == "00_02" && f.fused_world.is_none()));
    assert!(p.counts.frames_written > 0);
    // copied under another name, the camera is unknown: fine without a calibration, an error with
    let renamed = scratch("single").join("cam");
    copy_dir(&folder, &renamed);
    // and without a calibration there is no world: the default model (look_at_root) lifts the
    // view as it is and says so
    let bare = predict(&options(&t.checkpoint, &renamed, None)).unwrap();
    assert!(bare.counts.frames_written > 0);
    assert!(
        bare.notes
            .iter()
            .any(|n| n.contains("no calibration, so no world") && n.contains("look_at_root")),
        "{:?}",
        bare.notes
    );
    let e = predict(&options(&t.checkpoint, &renamed, Some(&calibration))).unwrap_err().to_string();
    assert!(e.contains("hd_<camera>"), "{e}");
}

#[test]
fn a_camera_missing_from_the_calibration_is_named_and_no_output_is_left() {
    let t = trained("predict");
    let seq = &sequences(t)[0];
    let (openpose, calibration) = sequence_inputs(seq);
    let dir = scratch("missing_camera");
    let mut calib: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&calibration).unwrap()).unwrap();
    calib["cameras"].as_array_mut().unwrap().retain(|c| c["name"] != "00_03");
    let bad = dir.join("calibration_bad.json");
    std::fs::write(&bad, calib.to_string()).unwrap();
    let out = dir.join("pred.json");
    let args = cmd::Args {
        checkpoint: t.checkpoint.clone(),
        openpose: Some(openpose),
        calibration: Some(bad),
        people: mvlift::associate::People::All,
        data: None,
        keypoints: None,
        up: None,
        trust_up: false,
        out: out.clone(),
        force: false,
        backend: BackendArgs { backend: Some(BackendKind::Cpu), ..Default::default() },
    };
    let e = format!("{:#}", cmd::run(args).unwrap_err());
    assert!(
        e.contains("`00_03`") && e.contains("calibration_bad.json") && e.contains("hd_00_03"),
        "{e}"
    );
    assert!(!out.exists());
    // an output folder that does not exist is named before any work is done
    let args = cmd::Args {
        checkpoint: t.checkpoint.clone(),
        openpose: Some(dir.clone()),
        calibration: None,
        people: mvlift::associate::People::All,
        data: None,
        keypoints: None,
        up: None,
        trust_up: false,
        // outside the --openpose folder, which no output may lie inside
        out: dir.with_extension("elsewhere").join("nope/pred.json"),
        force: false,
        backend: BackendArgs::default(),
    };
    let e = format!("{:#}", cmd::run(args).unwrap_err());
    assert!(e.contains("--out") && e.contains("does not exist"), "{e}");
}

#[test]
fn a_folder_with_no_people_is_an_error() {
    let t = trained("predict");
    let dir = scratch("no_people");
    for cam in ["hd_00_00", "hd_00_01"] {
        std::fs::create_dir_all(dir.join(cam)).unwrap();
        for n in 0..3 {
            std::fs::write(
                dir.join(cam).join(format!("x_{n:012}_keypoints.json")),
                r#"{"version":1.3,"people":[]}"#,
            )
            .unwrap();
        }
    }
    let e = predict(&options(&t.checkpoint, &dir, None)).unwrap_err().to_string();
    assert!(
        e.contains("no person") && e.contains("6 keypoint files") && e.contains("no_people"),
        "{e}"
    );
    let empty = scratch("no_files");
    let e = predict(&options(&t.checkpoint, &empty, None)).unwrap_err().to_string();
    assert!(e.contains("no OpenPose keypoint files"), "{e}");
}

#[test]
fn a_checkpoint_of_another_skeleton_is_an_error() {
    let t = trained("predict");
    let dir = scratch("hands");
    let ck = body_hands_checkpoint(&dir.join("hands.safetensors"), &t.dataset);
    let (openpose, calibration) = sequence_inputs(&sequences(t)[0]);
    let e = predict(&options(&ck, &openpose, Some(&calibration))).unwrap_err().to_string();
    assert!(
        e.contains("`body`") && e.contains("`body-hands`") && e.contains("hands.safetensors"),
        "{e}"
    );
}

/// Sets the Neck of every person in a keypoint file to missing.
fn hide_neck(file: &Path) {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(file).unwrap()).unwrap();
    for person in v["people"].as_array_mut().unwrap() {
        let pose = person["pose_keypoints_2d"].as_array_mut().unwrap();
        for k in 3..6 {
            pose[k] = serde_json::json!(0.0);
        }
    }
    std::fs::write(file, v.to_string()).unwrap();
}

#[test]
fn a_frame_without_a_visible_root_is_skipped_and_counted() {
    let t = trained("predict");
    let seq = &sequences(t)[0];
    let (openpose, calibration) = sequence_inputs(seq);
    let dir = scratch("no_root").join("openpose");
    copy_dir(&openpose, &dir);
    let hidden = 5;
    for cam in std::fs::read_dir(&dir).unwrap() {
        let cam = cam.unwrap().path();
        for f in std::fs::read_dir(&cam).unwrap() {
            let f = f.unwrap().path();
            if mvlift::data::formats::openpose::frame_number(
                f.file_name().unwrap().to_str().unwrap(),
            ) == Some(hidden)
            {
                hide_neck(&f);
            }
        }
    }
    for calib in [None, Some(calibration.as_path())] {
        let p = predict(&options(&t.checkpoint, &dir, calib)).unwrap();
        assert_eq!(p.counts.skipped_no_root, 1, "{:?}", p.counts);
        assert_eq!(p.skipped.len(), 1);
        assert_eq!(p.skipped[0].frame, hidden);
        assert!(p.skipped[0].reason.contains("root"));
        assert!(p.frames.iter().all(|f| f.frame != hidden));
        assert_eq!(p.counts.frames_written + 1, p.counts.frames_seen);
    }
}

#[test]
fn a_fused_pose_is_body_sized() {
    let t = trained("predict");
    let seq = &sequences(t)[0];
    let (openpose, calibration) = sequence_inputs(seq);
    let cams: Vec<Camera> = read_calibration(&calibration, &CameraSelection::default()).unwrap();
    assert!(cams.len() >= 2);
    let p = predict(&options(&t.checkpoint, &openpose, Some(&calibration))).unwrap();
    let f = &p.frames[0];
    let fused = f.fused_world.as_ref().unwrap();
    let spread = fused
        .iter()
        .map(|x| (Vec3::from(*x) - Vec3::from(f.root_world.unwrap())).length())
        .fold(0.0f32, f32::max);
    // a body, not a point: its farthest joint is tens of cm from the neck
    assert!(spread > 200.0 && spread < 1500.0, "{spread}");
}

#[test]
fn gpu_lifts_match_the_cpu_reference() {
    let Some(_ctx) = common::gpu() else { return };
    let t = trained("predict");
    let (openpose, calibration) = sequence_inputs(&sequences(t)[0]);
    let cpu = predict(&options(&t.checkpoint, &openpose, Some(&calibration))).unwrap();
    let mut o = options(&t.checkpoint, &openpose, Some(&calibration));
    o.backend = mvlift::backend_select::BackendArgs::on(BackendKind::Gpu);
    let gpu = predict(&o).unwrap();
    assert!(gpu.notes.iter().all(|n| !n.contains("no usable GPU adapter")), "{:?}", gpu.notes);
    let flat = |p: &Prediction| -> Vec<f32> {
        p.frames
            .iter()
            .flat_map(|f| f.views.iter().flat_map(|v| v.pose_camera.iter().flatten().copied()))
            .collect()
    };
    // f32 matrix products summed in another order: ~1e-6 relative in the normalised output,
    // times sigma_X of a few hundred mm gives errors of a few 1e-4 mm; 1e-2 mm leaves room.
    mvlift::tolerance::assert_close(
        "pose_camera (gpu vs cpu)",
        &flat(&gpu),
        &flat(&cpu),
        mvlift::tolerance::Tolerance::new(1e-2, 1e-4),
    );
}

#[test]
fn everyone_is_lifted_and_fused_with_an_id() {
    use mvlift::data::synth::{generate, SynthConfig};
    let t = trained("predict");
    // a crowd of three on the tiny model's six cameras (its own body skeleton, no hands)
    let mut cfg = SynthConfig {
        subjects: 1,
        frames_per_sequence: 10,
        cameras: 6,
        people: 3,
        hands: false,
        ..SynthConfig::tiny()
    };
    cfg.motion.mocap = 0.0;
    cfg.motion.procedural = 1.0;
    cfg.crowd.poster = 0.0;
    let dir = scratch("crowd");
    generate(&cfg, &dir.join("d"), false).unwrap();
    let seq = dir.join("d/synth_s00_m0");
    let (openpose, calibration) = sequence_inputs(&seq);
    let mut o = options(&t.checkpoint, &openpose, Some(&calibration));
    o.people = mvlift::associate::People::All;
    let p = predict(&o).unwrap();
    assert_eq!(p.counts.people, 3, "{:?}", p.counts);
    assert_eq!(p.frames.len(), 30, "three people in each of ten frames");
    // every person's fused root is one of the truth's people, and each id stays with one of them
    let mut owner: std::collections::BTreeMap<u32, usize> = std::collections::BTreeMap::new();
    for f in &p.frames {
        let root = Vec3::from(f.root_world.unwrap());
        let bodies = read_bodies(
            &seq.join("hdPose3d_stage1_coco19").join(format!("body3DScene_{:08}.json", f.frame)),
        )
        .unwrap();
        let (k, d) = bodies
            .iter()
            .enumerate()
            .map(|(k, b)| (k, (b.pose.joints[1] - root).length()))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        assert!(
            d < 80.0,
            "frame {} person {}: root {d} mm from the nearest truth",
            f.frame,
            f.person
        );
        assert_eq!(*owner.entry(f.person).or_insert(k), k, "id {} changed hands", f.person);
    }
    // one subject: one entry a frame
    o.people = mvlift::associate::People::One;
    let one = predict(&o).unwrap();
    assert_eq!((one.frames.len(), one.counts.people), (10, 1));
    assert!(one.frames.iter().all(|f| f.person == 0));
}

fn pose2sim_fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/pose2sim").join(name)
}

/// `--data` finds a pose2sim project with the loader's own discovery: a trial of a 0.8 batch
/// given alone (the Qualisys calibration two levels up, BODY_25B from the session's Config.toml,
/// pose-associated/ read); a batch is refused with its trials listed; what the discovery skips
/// is said in the notes.
#[test]
fn a_pose2sim_trial_is_found_as_the_loader_finds_it() {
    let t = trained("predict");
    let batch = pose2sim_fixture("fx_batch");
    let trial = batch.join("S00_P00_SingleParticipant/S00_P00_T01_BalancingTrial");
    let mut o = options(&t.checkpoint, Path::new(""), None);
    o.project = Some(trial.clone());
    o.up = Some(UpSetting::parse("+z").unwrap()); // four frames: too few for auto
    let p = predict(&o).unwrap();
    assert!(
        p.calibration.as_deref().is_some_and(|c| c.ends_with("S00_Calibration/Calib.qca.txt")),
        "{:?}",
        p.calibration
    );
    assert_eq!(p.cameras, ["cam_01", "cam_02", "cam_03", "cam_04"]);
    assert_eq!((p.counts.frames_written, p.counts.frames_fused), (4, 4), "{:?}", p.counts);
    assert_eq!(p.counts.multi_person_files, 0, "pose-associated/ holds the subject alone");

    o.project = Some(batch.clone());
    let e = predict(&o).unwrap_err().to_string();
    assert!(
        e.contains("a batch of 2 trials")
            && e.contains("S00_P00_T00_StaticTrial")
            && e.contains("S00_P00_T01_BalancingTrial"),
        "{e}"
    );

    // an empty camera folder is said, not dropped silently
    let dir = scratch("p2s-empty-camera").join("halpe");
    copy_dir(&pose2sim_fixture("fx_halpe"), &dir);
    for f in std::fs::read_dir(dir.join("pose-sync/cam04_json")).unwrap() {
        std::fs::remove_file(f.unwrap().path()).unwrap();
    }
    o.project = Some(dir);
    let p = predict(&o).unwrap();
    assert!(p.notes.iter().any(|n| n.contains("cam04_json holds no JSON frame")), "{:?}", p.notes);
    assert_eq!(p.counts.frames_fused, 3);
}
