//! Odd inputs give an error or a counted line, never pass without a word, through the library: a
//! calibration in the wrong unit, a FIFO named like a keypoint file (it once hung the loader),
//! confidences above 1 and people without a body; and a full disk leaves no temporary folder
//! behind. The same through the binary: `odd_inputs_cli.rs`.

mod common;

use mvlift::commands::triangulate::{execute, Args};
use mvlift::data::formats::panoptic::calibration::CameraSelection;
use mvlift::data::formats::DataFormat;
use mvlift::loader::load_dataset;
use mvlift::loader::LoadOptions;
use mvlift::skeleton::SkeletonKind;
use mvlift::triangulate::output::OutputFormat;
use std::fs;
use std::path::{Path, PathBuf};
use std::time::Duration;

fn fixture(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures").join(rel)
}

/// A copy of a fixture folder in a fresh scratch folder.
fn copy_of(rel: &str, name: &str) -> PathBuf {
    let dir = common::scratch(name);
    let to = dir.join(Path::new(rel).file_name().unwrap());
    common::copy_dir(&fixture(rel), &to);
    to
}

fn triangulate_args(data: &Path, out: &Path) -> Args {
    Args {
        data: data.to_path_buf(),
        data_format: DataFormat::Auto,
        keypoints: None,
        format: OutputFormat::Body3d,
        fps: None,
        y_up: false,
        out: out.to_path_buf(),
        force: false,
        skeleton: SkeletonKind::Body,
        cameras: CameraSelection::default(),
        min_views: 2,
        people: mvlift::associate::People::All,
        skip_bad_frames: false,
        outlier_px: 60.0,
        cache: None,
        threads: 1,
    }
}

/// Multiplies every number of the `key = [ ... ]` lines of a pose2sim TOML by `factor`.
fn scale_toml_key(path: &Path, key: &str, factor: f64) {
    let text = fs::read_to_string(path).unwrap();
    let out: Vec<String> = text
        .lines()
        .map(|l| match l.strip_prefix(&format!("{key} = [")) {
            Some(rest) => {
                let nums: Vec<String> = rest
                    .trim_end_matches([']', ',', ' '])
                    .split(',')
                    .map(|v| format!("{}", v.trim().parse::<f64>().unwrap() * factor))
                    .collect();
                format!("{key} = [ {} ]", nums.join(", "))
            }
            None => l.to_string(),
        })
        .collect();
    fs::write(path, out.join("\n") + "\n").unwrap();
}

#[test]
fn a_calibration_in_millimetres_instead_of_metres_is_named_as_such() {
    let project = copy_of("pose2sim/fx_project", "mm-project");
    let out = project.parent().unwrap().join("tri");
    // as it is: fine
    execute(&triangulate_args(&project, &out)).unwrap();
    fs::remove_dir_all(&out).unwrap();
    // translations written in mm where pose2sim writes metres: "only 29 implausible bones" before
    scale_toml_key(&project.join("calibration/Calib_board.toml"), "translation", 1000.0);
    let e = format!("{:#}", execute(&triangulate_args(&project, &out)).unwrap_err());
    assert!(
        e.contains("millimetres")
            && e.contains("metres")
            && e.contains("times human size")
            && e.contains("fx_project"),
        "{e}"
    );
    assert!(!out.exists());
    // the same for training and eval, which prepare the dataset through the cache
    let mut cfg = mvlift::config::Config::default();
    cfg.data.source = mvlift::config::Source::Panoptic;
    cfg.data.path = project.clone();
    let Err(e) = mvlift::prepare::load_all(&cfg, false) else {
        panic!("the unit check runs on prepared data")
    };
    let e = e.to_string();
    assert!(e.contains("millimetres"), "{e}");
    let _ = fs::remove_dir_all(project.parent().unwrap());
}

#[test]
fn a_panoptic_calibration_in_millimetres_instead_of_centimetres_is_named_as_such() {
    let seq = copy_of("panoptic/fx_seq", "mm-panoptic");
    let calib = seq.join("calibration_fx_seq.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(&calib).unwrap()).unwrap();
    for cam in v["cameras"].as_array_mut().unwrap() {
        for t in cam["t"].as_array_mut().unwrap() {
            t[0] = serde_json::json!(t[0].as_f64().unwrap() * 10.0);
        }
    }
    fs::write(&calib, v.to_string()).unwrap();
    let out = seq.parent().unwrap().join("tri");
    let e = format!("{:#}", execute(&triangulate_args(&seq, &out)).unwrap_err());
    assert!(e.contains("millimetres, where this format's are in centimetres"), "{e}");
    let _ = fs::remove_dir_all(seq.parent().unwrap());
}

/// Runs `f` on another thread; a hang (the old loader on a FIFO) fails the test instead of
/// blocking it.
fn within<T: Send + 'static>(what: &str, f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(Duration::from_secs(30)).unwrap_or_else(|_| panic!("{what} hung"))
}

fn mkfifo(path: &Path) {
    assert!(
        std::process::Command::new("mkfifo").arg(path).status().unwrap().success(),
        "mkfifo {}",
        path.display()
    );
}

#[test]
fn a_fifo_named_like_a_keypoint_file_is_an_error_not_a_hang() {
    let seq = copy_of("panoptic/fx_seq", "fifo-panoptic");
    let fifo = seq.join("openpose/hd_00_03/fx_seq_000000000009_keypoints.json");
    mkfifo(&fifo);
    let root = seq.clone();
    let e = within("the Panoptic loader", move || {
        load_dataset(&root, &LoadOptions::default()).map(|_| ()).unwrap_err().to_string()
    });
    assert!(
        e.contains("fx_seq_000000000009_keypoints.json") && e.contains("not a regular file"),
        "{e}"
    );
    let openpose = seq.join("openpose");
    let e = within("predict's listing", move || {
        mvlift::predict::input::discover(&openpose).map(|_| ()).unwrap_err().to_string()
    });
    assert!(e.contains("not a regular file"), "{e}");

    // a pose2sim camera folder's reader (pose2sim_layout) leaves anything but a regular `*.json`
    // frame out, and counts and names it in the load report
    let project = copy_of("pose2sim/fx_project", "fifo-project");
    mkfifo(&project.join("pose/cam02_json/cam02.0009.json"));
    let report = within("the pose2sim loader", move || {
        load_dataset(&project, &LoadOptions::default()).unwrap().1
    });
    assert_eq!(report.ignored_files, 1);
    assert!(report.notes.iter().any(|n| n.contains("cam02.0009.json")), "{:?}", report.notes);
    let _ = fs::remove_dir_all(seq.parent().unwrap());
}

#[test]
fn confidences_above_one_and_people_without_a_body_are_counted_in_the_load_report() {
    let seq = copy_of("panoptic/fx_seq", "odd-people");
    let file = seq.join("openpose/hd_00_00/fx_seq_000000000000_keypoints.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(&file).unwrap()).unwrap();
    let people = v["people"].as_array_mut().unwrap();
    let pose = people[0]["pose_keypoints_2d"].as_array_mut().unwrap();
    pose[5] = serde_json::json!(1.5); // the neck's confidence
    people.push(serde_json::json!({"pose_keypoints_2d": [], "hand_left_keypoints_2d": []}));
    fs::write(&file, v.to_string()).unwrap();
    let (_, report) = load_dataset(&seq, &LoadOptions::default()).unwrap();
    let text = report.to_string();
    assert!(
        text.contains("1 people without body keypoints")
            && text.contains("1 keypoint confidences above 1 read as 1"),
        "{text}"
    );
    let _ = fs::remove_dir_all(seq.parent().unwrap());
}

#[test]
fn a_full_disk_during_triangulate_leaves_no_temporary_folder() {
    let seq = copy_of("panoptic/fx_seq", "full-disk-tri");
    let parent = seq.parent().unwrap().to_path_buf();
    let out = parent.join("tri");
    // the third frame's file finds the disk full
    mvlift::files::faults::fail_writes(Some((".json", 2)));
    let e = format!("{:#}", execute(&triangulate_args(&seq, &out)).unwrap_err());
    mvlift::files::faults::fail_writes(None);
    assert!(e.contains("No space left on device"), "{e}");
    let left: Vec<String> = fs::read_dir(&parent)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n != "fx_seq")
        .collect();
    assert!(left.is_empty(), "left behind: {left:?}");
    // and with room again, the output is written whole
    execute(&triangulate_args(&seq, &out)).unwrap();
    assert!(out.join("fx_seq/hdPose3d_stage1_coco19").is_dir());
    let _ = fs::remove_dir_all(&parent);
}
