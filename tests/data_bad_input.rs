//! Bad input gives an error naming the file and the field; `skip_bad_frames` skips and reports.
//! Each test copies the fixture sequence to a fresh temp folder and breaks one thing.

mod common;

use common::copy_dir;
use mvlift::loader::panoptic::load_sequence;
use mvlift::loader::LoadOptions;
use std::fs;
use std::path::{Path, PathBuf};

fn fixture() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/panoptic/fx_seq")
}

/// A fresh copy of the fixture at `<tmp>/mvlift-bad-<pid>-<name>/fx_seq`.
fn scratch(name: &str) -> PathBuf {
    let root = std::env::temp_dir().join(format!("mvlift-bad-{}-{name}", std::process::id()));
    let _ = fs::remove_dir_all(&root);
    let seq = root.join("fx_seq");
    copy_dir(&fixture(), &seq);
    seq
}

fn edit(path: &Path, f: impl FnOnce(String) -> String) {
    let text = fs::read_to_string(path).unwrap();
    fs::write(path, f(text)).unwrap();
}

fn load_err(seq: &Path) -> String {
    let e =
        load_sequence(seq, &LoadOptions::default()).expect_err("bad input must fail").to_string();
    eprintln!("{e}");
    let _ = fs::remove_dir_all(seq.parent().unwrap());
    e
}

const KP1: &str = "openpose/hd_00_01/fx_seq_000000000001_keypoints.json";
const BODY2: &str = "hdPose3d_stage1_coco19/body3DScene_00000002.json";

#[test]
fn malformed_json_names_file_and_field() {
    let seq = scratch("malformed");
    edit(&seq.join(KP1), |t| {
        t.replacen("\"pose_keypoints_2d\": [", "\"pose_keypoints_2d\": [,", 1)
    });
    let e = load_err(&seq);
    assert!(
        e.contains("fx_seq_000000000001_keypoints.json")
            && e.contains("`pose_keypoints_2d`")
            && e.contains("malformed JSON"),
        "{e}"
    );
}

#[test]
fn missing_calibration() {
    let seq = scratch("nocalib");
    fs::remove_file(seq.join("calibration_fx_seq.json")).unwrap();
    let e = load_err(&seq);
    assert!(e.contains("calibration_fx_seq.json") && e.contains("missing"), "{e}");
}

#[test]
fn camera_without_detections_folder() {
    let seq = scratch("nofolder");
    fs::remove_dir_all(seq.join("openpose/hd_00_02")).unwrap();
    let e = load_err(&seq);
    assert!(
        e.contains("hd_00_02") && e.contains("00_02") && e.contains("no detections folder"),
        "{e}"
    );
}

#[test]
fn nan_in_3d_names_the_field() {
    let seq = scratch("nan3d");
    // Python's json.dump writes NaN literally; it is not JSON
    edit(&seq.join(BODY2), |t| t.replacen("0.9", "NaN", 1));
    let e = load_err(&seq);
    assert!(
        e.contains("body3DScene_00000002.json") && e.contains("`joints19`") && e.contains("NaN"),
        "{e}"
    );
}

#[test]
fn infinite_2d_value_is_an_error() {
    let seq = scratch("inf2d");
    edit(&seq.join(KP1), |t| {
        t.replacen("\"pose_keypoints_2d\": [", "\"pose_keypoints_2d\": [1e999, ", 1)
    });
    let e = load_err(&seq);
    assert!(
        e.contains("fx_seq_000000000001_keypoints.json") && e.contains("pose_keypoints_2d"),
        "{e}"
    );
}

#[test]
fn joints19_of_the_wrong_length() {
    let seq = scratch("len19");
    edit(&seq.join(BODY2), |t| t.replacen("\"joints19\": [", "\"joints19\": [1.0, ", 1));
    let e = load_err(&seq);
    assert!(
        e.contains("body3DScene_00000002.json")
            && e.contains("bodies[0].joints19")
            && e.contains("77")
            && e.contains("76"),
        "{e}"
    );
}

#[test]
fn singular_k_names_the_camera() {
    let seq = scratch("singular");
    let path = seq.join("calibration_fx_seq.json");
    let mut calib: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(&path).unwrap()).unwrap();
    // cameras[0] is the VGA camera; break HD camera 00_01 = cameras[2]
    calib["cameras"][2]["K"] =
        serde_json::json!([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]]);
    fs::write(&path, calib.to_string()).unwrap();
    let e = load_err(&seq);
    assert!(
        e.contains("calibration_fx_seq.json")
            && e.contains("cameras[2].K")
            && e.contains("invertible"),
        "{e}"
    );
}

#[test]
fn non_rotation_r_names_the_camera() {
    let seq = scratch("badr");
    let path = seq.join("calibration_fx_seq.json");
    let mut calib: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(&path).unwrap()).unwrap();
    calib["cameras"][3]["R"][0][0] = serde_json::json!(3.0);
    fs::write(&path, calib.to_string()).unwrap();
    let e = load_err(&seq);
    assert!(e.contains("cameras[3].R") && e.contains("orthonormal"), "{e}");
}

#[test]
fn skip_bad_frames_counts_and_reports_each() {
    let seq = scratch("skip");
    edit(&seq.join(KP1), |t| t.replacen("{", "{{", 1));
    edit(&seq.join(BODY2), |t| t.replacen("\"joints19\": [", "\"joints19\": [1.0, ", 1));
    let opts = LoadOptions { skip_bad_frames: true, ..LoadOptions::default() };
    let (s, rep) = load_sequence(&seq, &opts).unwrap();
    let _ = fs::remove_dir_all(seq.parent().unwrap());
    assert_eq!(s.frames.iter().map(|f| f.frame).collect::<Vec<_>>(), [0]);
    assert_eq!(rep.skipped.len(), 2);
    assert_eq!((rep.skipped[0].frame, rep.skipped[1].frame), (1, 2));
    assert!(rep.skipped[0].reason.contains("fx_seq_000000000001_keypoints.json"));
    assert!(rep.skipped[1].reason.contains("bodies[0].joints19"));
    let text = rep.to_string();
    assert!(text.contains("skipped 2 bad frames"), "{text}");
}

#[test]
fn unknown_camera_name_is_an_error() {
    let opts = LoadOptions { cameras: "00_01,00_09".parse().unwrap(), ..LoadOptions::default() };
    let e = load_sequence(&fixture(), &opts).unwrap_err().to_string();
    assert!(e.contains("00_09"), "{e}");
    // a valid subset loads with just those cameras
    let opts =
        LoadOptions { cameras: "00_00,00_01,00_02".parse().unwrap(), ..LoadOptions::default() };
    let (s, _) = load_sequence(&fixture(), &opts).unwrap();
    assert_eq!(s.cameras.len(), 3);
}
