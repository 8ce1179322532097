//! pose2sim projects and batches: the fixture `pose2sim/fx_project` is the Panoptic fixture
//! `panoptic/fx_seq` rewritten in pose2sim's layout (tests/fixtures/make_pose2sim_fixture.py), so
//! both loaders must give the same frames; bad layouts fail naming the file and what is wrong.

mod common;

use common::copy_dir;
use mvlift::data::formats::layout::{detect, RootLayout};
use mvlift::data::formats::DataFormat;
use mvlift::data::frame::Dataset;
use mvlift::loader::cache::{load_cached, CacheStatus};
use mvlift::loader::load_dataset;
use mvlift::loader::LoadOptions;
use std::fs;
use std::path::{Path, PathBuf};

fn fixtures() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures")
}

fn project() -> PathBuf {
    fixtures().join("pose2sim/fx_project")
}

/// A fresh temp folder for one test.
fn scratch(name: &str) -> PathBuf {
    let root = std::env::temp_dir().join(format!("mvlift-p2s-{}-{name}", std::process::id()));
    let _ = fs::remove_dir_all(&root);
    fs::create_dir_all(&root).unwrap();
    root
}

/// A copy of the project fixture, to break.
fn project_copy(name: &str) -> PathBuf {
    let dir = scratch(name).join("proj");
    copy_dir(&project(), &dir);
    dir
}

/// The Panoptic fixture without its 3D truth (pose2sim has none).
fn panoptic() -> Dataset {
    let opts = LoadOptions { truth: false, ..LoadOptions::default() };
    load_dataset(&fixtures().join("panoptic/fx_seq"), &opts).unwrap().0
}

/// Same cameras (R from a Rodrigues vector, t through metres: f32 rounding apart) and frames.
fn assert_same_as_panoptic(data: &Dataset, seq: usize) {
    let want = panoptic();
    let (a, b) = (&data.sequences[seq], &want.sequences[0]);
    assert_eq!(a.cameras.len(), b.cameras.len());
    for (ca, cb) in a.cameras.iter().zip(&b.cameras) {
        assert_eq!(
            (&ca.name, ca.k, ca.dist, ca.resolution),
            (&cb.name, cb.k, cb.dist, cb.resolution)
        );
        // the rotation vectors are printed with 17 digits: R agrees to f32 rounding
        assert!(ca.r.abs_diff_eq(cb.r, 1e-6), "{}: R {:?} vs {:?}", ca.name, ca.r, cb.r);
        // t ~ 3000 mm: f32 spacing there is 2.4e-4 mm
        assert!(ca.t.abs_diff_eq(cb.t, 1e-3), "{}: t {} vs {}", ca.name, ca.t, cb.t);
    }
    assert_eq!(a.frames.len(), b.frames.len());
    assert!(!a.frames.is_empty());
    for (fa, fb) in a.frames.iter().zip(&b.frames) {
        assert_eq!(fa.frame, fb.frame);
        assert_eq!(fa.views.len(), fb.views.len(), "frame {}", fa.frame);
        for (va, vb) in fa.views.iter().zip(&fb.views) {
            // same files, same K and distortion: the undistorted pixels are bit-identical
            assert_eq!(
                (va.camera, &va.joints, &va.vis),
                (vb.camera, &vb.joints, &vb.vis),
                "frame {}",
                fa.frame
            );
        }
        assert!(fa.truth.is_none());
    }
}

#[test]
fn project_loads_the_same_frames_as_the_panoptic_layout_of_the_same_data() {
    assert_eq!(detect(&project(), DataFormat::Auto).unwrap(), RootLayout::Pose2sim);
    assert_eq!(
        detect(&fixtures().join("panoptic/fx_seq"), DataFormat::Auto).unwrap(),
        RootLayout::Panoptic
    );
    let (data, report) = load_dataset(&project(), &LoadOptions::default()).unwrap();
    assert_eq!(data.sequences.len(), 1);
    assert_eq!(data.sequences[0].name, "fx_project");
    assert_same_as_panoptic(&data, 0);
    let text = report.to_string();
    assert!(text.contains("layout: pose2sim project"), "{text}");
    assert_eq!(
        report.pairing,
        [
            "cam01_json -> [cam_01] 00_00",
            "cam02_json -> [cam_02] 00_01",
            "cam03_json -> [cam_03] 00_02",
            "cam04_json -> [cam_04] 00_03"
        ]
    );
    assert!(text.contains("cam03_json -> [cam_03] 00_02"), "the pairing is printed: {text}");
}

#[test]
fn format_override_is_obeyed() {
    let e = detect(&project(), DataFormat::Panoptic).unwrap_err().to_string();
    assert!(e.contains("calibration_<seq>.json"), "{e}");
    let e =
        detect(&fixtures().join("panoptic/fx_seq"), DataFormat::Pose2sim).unwrap_err().to_string();
    assert!(e.contains("not a pose2sim project"), "{e}");
    // (tests/fixtures itself is a batch now: pose2sim finds trials at any depth)
    let e = detect(&fixtures().join("../golden"), DataFormat::Auto).unwrap_err().to_string();
    assert!(e.contains("no known layout") && e.contains("pose2sim project"), "{e}");
}

#[test]
fn batch_trials_share_the_parent_calibration_and_are_sequences() {
    let root = scratch("batch");
    copy_dir(&project().join("calibration"), &root.join("calibration"));
    for trial in ["Trial_2", "Trial_1"] {
        copy_dir(&project().join("pose"), &root.join(trial).join("pose"));
    }
    let (data, report) = load_dataset(&root, &LoadOptions::default()).unwrap();
    let names: Vec<&str> = data.sequences.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(names, ["Trial_1", "Trial_2"]);
    assert_same_as_panoptic(&data, 0);
    assert_same_as_panoptic(&data, 1);
    assert!(
        report.layout.contains("pose2sim batch") && report.layout.contains("2 trials"),
        "{}",
        report.layout
    );
}

#[test]
fn the_cache_sees_pose2sim_files() {
    let dir = project_copy("cache");
    let cache = dir.parent().unwrap().join("cache");
    let (d1, r1, s1) = load_cached(&dir, &LoadOptions::default(), None, &cache).unwrap();
    assert!(matches!(s1, CacheStatus::Built(_)));
    let (d2, _, s2) = load_cached(&dir, &LoadOptions::default(), None, &cache).unwrap();
    assert!(matches!(s2, CacheStatus::Hit(_)));
    assert_eq!(d1.sequences[0].frames, d2.sequences[0].frames);
    // a detection file removed changes the key: rebuilt, one view fewer
    fs::remove_file(dir.join("pose/cam02_json/cam02.0001.json")).unwrap();
    let (_, r3, s3) = load_cached(&dir, &LoadOptions::default(), None, &cache).unwrap();
    assert!(matches!(s3, CacheStatus::Built(_)));
    assert_eq!(r3.views + 1, r1.views);
}

fn load_err(dir: &Path) -> String {
    load_dataset(dir, &LoadOptions::default()).expect_err("bad project must fail").to_string()
}

#[test]
fn bad_layouts_name_the_file_and_the_problem() {
    let dir = project_copy("count");
    fs::remove_dir_all(dir.join("pose/cam04_json")).unwrap();
    let e = load_err(&dir);
    assert!(
        e.contains("pose")
            && e.contains("3 camera folders")
            && e.contains("4 camera tables")
            && e.contains("Calib_board.toml"),
        "{e}"
    );

    let dir = project_copy("frame-name");
    fs::write(dir.join("pose/cam01_json/camera.json"), "{\"people\": []}").unwrap();
    let e = load_err(&dir);
    assert!(e.contains("camera.json") && e.contains("no frame number"), "{e}");

    let dir = project_copy("two-frames");
    fs::copy(dir.join("pose/cam01_json/cam01.0001.json"), dir.join("pose/cam01_json/cam01_1.json"))
        .unwrap();
    let e = load_err(&dir);
    assert!(e.contains("two files for frame 1"), "{e}");

    let dir = project_copy("two-calibs");
    fs::copy(dir.join("calibration/Calib_board.toml"), dir.join("calibration/Calib_scene.toml"))
        .unwrap();
    let e = load_err(&dir);
    assert!(
        e.contains("calibration")
            && e.contains("2 calibration files")
            && e.contains("Calib_scene.toml"),
        "{e}"
    );

    let dir = project_copy("no-calib");
    fs::remove_file(dir.join("calibration/Calib_board.toml")).unwrap();
    let e = load_err(&dir);
    assert!(e.contains("no calibration file"), "{e}");

    let dir = project_copy("bad-table");
    let calib = dir.join("calibration/Calib_board.toml");
    let text = fs::read_to_string(&calib).unwrap().replacen("fisheye = false", "fisheye = 3", 1);
    fs::write(&calib, text).unwrap();
    let e = load_err(&dir);
    assert!(e.contains("Calib_board.toml") && e.contains("[cam_01].fisheye"), "{e}");
}

/// `people[0].pose_keypoints_2d` of a file rewritten with `n` keypoints, all at (500, 500, 0.9).
fn rewrite_body(path: &Path, n: usize) {
    let mut doc: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(path).unwrap()).unwrap();
    let body: Vec<f64> = (0..n).flat_map(|_| [500.0, 500.0, 0.9]).collect();
    doc["people"][0]["pose_keypoints_2d"] = serde_json::json!(body);
    fs::write(path, doc.to_string()).unwrap();
}

#[test]
fn keypoint_sets_must_agree_and_25_must_be_said() {
    let dir = project_copy("mixed");
    rewrite_body(&dir.join("pose/cam03_json/cam03.0001.json"), 26);
    let e = load_err(&dir);
    assert!(
        e.contains("cam03.0001.json")
            && e.contains("HALPE-26")
            && e.contains("COCO-18")
            && e.contains("one keypoint set per sequence"),
        "{e}"
    );

    let dir = project_copy("twenty-five");
    let file = dir.join("pose/cam01_json/cam01.0000.json");
    rewrite_body(&file, 25);
    let e = load_err(&dir);
    assert!(
        e.contains("cam01.0000.json")
            && e.contains("BODY_25 or BODY_25B")
            && e.contains("--keypoints"),
        "{e}"
    );
    // said, it is read as that set; COCO-18 files then do not fit it
    let opts = LoadOptions {
        keypoints: Some(mvlift::keypoint_sets::KeypointSet::Body25b),
        ..LoadOptions::default()
    };
    let e = load_dataset(&dir, &opts).unwrap_err().to_string();
    assert!(e.contains("keypoints = BODY_25B has 25"), "{e}");
}

#[test]
fn triangulate_writes_trc_per_sequence_from_a_project() {
    use mvlift::commands::triangulate::{execute, Args};
    use mvlift::triangulate::output::OutputFormat;
    let out = scratch("trc").join("out");
    let mut args = Args {
        data: project(),
        data_format: DataFormat::Auto,
        keypoints: None,
        format: OutputFormat::Trc,
        fps: None,
        y_up: true,
        out: out.clone(),
        force: false,
        skeleton: mvlift::skeleton::SkeletonKind::Body,
        cameras: mvlift::data::formats::panoptic::calibration::CameraSelection::default(),
        min_views: 2,
        people: mvlift::associate::People::All,
        skip_bad_frames: false,
        outlier_px: 60.0,
        cache: None,
        threads: 0,
    };
    let e = execute(&args).unwrap_err().to_string();
    assert!(e.contains("--fps"), "{e}");
    args.fps = Some(30.0);
    let s = execute(&args).unwrap();
    assert_eq!(s.frames_written, 3);
    // one person in the trial: one file, named as pose2sim names a single-person trial's
    let text = fs::read_to_string(out.join("fx_project.trc")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    // frames 0..2 (pose2sim's f_range [0, 3]), the 14 markers of pose2sim's COCO skeleton
    // (OpenPose's COCO-18 without eyes and ears), metres
    assert_eq!(lines[2], "30\t30\t3\t14\tm\t30\t0\t3");
    assert!(lines[3].starts_with("Frame#\tTime\tRHip\t\t\tRKnee\t\t\tRAnkle"), "{}", lines[3]);
    assert_eq!(lines.len(), 5 + 3);
    assert!(
        lines[5].starts_with("1\t0.033333\t"),
        "Frame# from 1, time = frame / rate: {}",
        lines[5]
    );
    // the fixture's Neck (pose2sim's 7th COCO marker) is at world (0, -1500, 0) mm at frame 0
    // (Panoptic's -y up, cm in its generator): Y up gives (X, Y, Z) = (Y, Z, X) = (-1.5, 0, 0)
    // m, to triangulation accuracy
    let row: Vec<f64> = lines[5].split('\t').skip(2).map(|v| v.parse().unwrap()).collect();
    let neck = &row[18..21];
    assert!(
        (neck[0] + 1.5).abs() < 2e-3 && neck[1].abs() < 2e-3 && neck[2].abs() < 2e-3,
        "{neck:?}"
    );
    assert!(
        !out.join("fx_project/hdPose3d_stage1_coco19").exists(),
        "TRC replaces the body3DScene files"
    );
}

#[test]
fn cameras_are_selected_by_calibration_name_after_pairing() {
    use mvlift::data::formats::panoptic::calibration::CameraSelection;
    let opts = LoadOptions {
        cameras: CameraSelection::Names(vec!["00_02".into(), "00_00".into()]),
        ..LoadOptions::default()
    };
    let (data, report) = load_dataset(&project(), &opts).unwrap();
    let names: Vec<&str> = data.sequences[0].cameras.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, ["00_00", "00_02"], "table order, the pairing unchanged by the selection");
    assert_eq!(report.pairing, ["cam01_json -> [cam_01] 00_00", "cam03_json -> [cam_03] 00_02"]);
    let opts = LoadOptions {
        cameras: CameraSelection::Names(vec!["00_00".into(), "cam09".into()]),
        ..LoadOptions::default()
    };
    let e = load_dataset(&project(), &opts).unwrap_err().to_string();
    assert!(e.contains("Calib_board.toml") && e.contains("no camera named `cam09`"), "{e}");
}
