//! Odd inputs through the binary a user runs: each is refused with an error naming the flag or
//! key, the value and what to do, or taken with a line that says what was odd (a hands network
//! on body-only data, a wrong world up, the training data mixed into itself, a pose2sim
//! `pose_model` the files contradict, triangulate options out of range, an `--init` checkpoint
//! without checksum, a camera or trial that sees no one, negative confidences, an
//! `exclude_from_batch` entry naming no trial, a turned image size).

mod cli;
mod common;

use cli::{fails, ok, s, scratch, tiny_toml, trained_run};
use std::fs;
use std::path::{Path, PathBuf};

fn fixture(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures").join(rel)
}

/// A copy of the four-camera pose2sim project (18 keypoints, a +z world) at `to`.
fn project_at(to: &Path) -> PathBuf {
    common::copy_dir(&fixture("pose2sim/fx_project"), to);
    to.to_path_buf()
}

/// Rewrites every keypoint file of `project`'s camera folder `camera` with `edit`.
fn edit_frames(project: &Path, camera: &str, edit: impl Fn(&mut serde_json::Value)) {
    for e in fs::read_dir(project.join("pose").join(camera)).unwrap() {
        let p = e.unwrap().path();
        let mut v: serde_json::Value =
            serde_json::from_str(&fs::read_to_string(&p).unwrap()).unwrap();
        edit(&mut v);
        fs::write(&p, v.to_string()).unwrap();
    }
}

/// `mvlift triangulate` of `data` into a fresh folder beside it; its output.
fn triangulate(data: &Path, extra: &[&str]) -> String {
    let out = data.with_extension("tri");
    let _ = fs::remove_dir_all(&out);
    let mut args = vec!["triangulate", "--data", s(data), "--out", s(&out)];
    args.extend(extra);
    ok(&args)
}

/// A synthetic dataset of 10 subjects x 4 frames on 6 cameras, body only, in the Panoptic layout.
fn body_only(dir: &Path) -> PathBuf {
    let out = dir.join("body-only");
    ok(&[
        "synth",
        "--out",
        s(&out),
        "--preset",
        "tiny",
        "--subjects",
        "10",
        "--no-hands",
        "--quiet",
    ]);
    out
}

#[test]
fn a_hands_network_is_never_trained_on_detections_without_hands() {
    let dir = scratch("silent-hands");
    let body = body_only(&dir);
    let config = tiny_toml(&dir, &dir.join("data"), 1);
    let hands = dir.join("hands.toml");
    fs::write(
        &hands,
        fs::read_to_string(&config)
            .unwrap()
            .replace("[data]\n", "[data]\nskeleton = \"body-hands\"\n"),
    )
    .unwrap();
    // a body-hands config on body-only data: three quarters of the joints never seen
    let e = fails(&[
        "train",
        "--config",
        s(&hands),
        "--data",
        s(&body),
        "--out",
        s(&dir.join("a")),
        "--quiet",
    ]);
    assert!(
        e.contains("hand keypoint") && e.contains("[data] skeleton") && e.contains("\"body\""),
        "{e}"
    );
    // a hands checkpoint as --init, on body-only data
    let hands_run = dir.join("hands-run");
    ok(&["train", "--config", s(&hands), "--out", s(&hands_run), "--quiet"]);
    let ck = hands_run.join("checkpoints/best.safetensors");
    let e = fails(&[
        "train",
        "--config",
        s(&config),
        "--data",
        s(&body),
        "--init",
        s(&ck),
        "--out",
        s(&dir.join("b")),
        "--quiet",
    ]);
    assert!(e.contains("hand keypoint") && e.contains("--init checkpoint"), "{e}");
    // body-only data mixed into a hands run
    let e = fails(&[
        "train",
        "--config",
        s(&hands),
        "--mix",
        s(&body),
        "--out",
        s(&dir.join("c")),
        "--quiet",
    ]);
    assert!(e.contains("data.mix.path (--mix)") && e.contains("hand keypoint"), "{e}");
    // the training data mixed into itself, by another spelling of its path
    let e = fails(&[
        "train",
        "--config",
        s(&config),
        "--data",
        s(&body),
        "--mix",
        s(&body.join(".")),
        "--out",
        s(&dir.join("d")),
        "--quiet",
    ]);
    assert!(
        e.contains("--mix")
            && e.contains("is the training data")
            && e.contains("validation and test"),
        "{e}"
    );
    assert!(!dir.join("d").exists(), "refused before a run folder was made");
    let _ = fs::remove_dir_all(&dir);
}

#[test]
fn a_world_up_far_from_the_way_the_people_stand_is_refused_unless_trusted() {
    let dir = scratch("silent-up");
    let ck = trained_run(&dir).join("checkpoints/best.safetensors"); // the synthetic rig: -y up
    let eval = |up: &str, trust: bool| {
        let mut args = vec!["eval", "--checkpoint", s(&ck), "--up", up, "--quiet"];
        if trust {
            args.push("--trust-up");
        }
        cli::mvlift(&args)
    };
    // 610 -> 880 mm without a word
    for up in ["+x", "+z", "+y"] {
        let (good, e) = eval(up, false);
        assert!(
            !good && e.contains("deg from the way the people stand") && e.contains("\"-y\""),
            "{up}: {e}"
        );
        assert!(e.contains("--trust-up"), "{e}");
    }
    let (good, text) = eval("+x", true);
    assert!(good && text.contains("trusted"), "{text}");
    let (good, text) = eval("-y", false);
    assert!(good && text.contains("deg from it") && !text.contains("trusted"), "{text}");
    // [data] up in training
    let config = tiny_toml(&dir, &dir.join("data"), 1);
    let wrong = dir.join("wrong-up.toml");
    fs::write(
        &wrong,
        fs::read_to_string(&config).unwrap().replace("[data]\n", "[data]\nup = \"+x\"\n"),
    )
    .unwrap();
    let e = fails(&["train", "--config", s(&wrong), "--out", s(&dir.join("r")), "--quiet"]);
    assert!(e.contains("data.up") && e.contains("trust_up"), "{e}");
    let _ = fs::remove_dir_all(&dir);
}

#[test]
fn pose_model_contradictions_and_triangulate_options_out_of_range_are_said() {
    let dir = scratch("silent-p2s");
    let project = project_at(&dir.join("project"));
    // HALPE_26 named, 18 keypoints in the files
    fs::write(project.join("Config.toml"), "[pose]\npose_model = 'HALPE_26'\n").unwrap();
    let text = triangulate(&project, &[]);
    assert!(text.contains("pose_model = 'HALPE_26'") && text.contains("hold 18"), "{text}");
    // a set given that differs from pose_model: the given one is used, and that is said
    let text = triangulate(&project, &["--keypoints", "coco18"]);
    assert!(
        text.contains("differs from the keypoint set given") && text.contains("COCO-18"),
        "{text}"
    );
    // out of range: --outlier-px -5 wrote empty poses and exited 0
    let out = dir.join("tri");
    for (flag, value, says) in [
        ("--outlier-px", "-5", "positive distance"),
        ("--outlier-px", "0", "positive distance"),
        ("--min-views", "0", "2 views at least"),
        ("--min-views", "1", "2 views at least"),
        ("--min-views", "9", "more than the 4 cameras"),
    ] {
        let e = fails(&["triangulate", "--data", s(&project), "--out", s(&out), flag, value]);
        assert!(e.contains(&format!("{flag} {value}")) && e.contains(says), "{flag} {value}: {e}");
        assert!(!out.exists());
    }
    let _ = fs::remove_dir_all(&dir);
}

#[test]
fn an_init_checkpoint_without_checksum_is_said_not_to_be_checked() {
    let dir = scratch("silent-init");
    let run = trained_run(&dir);
    let ck = mvlift::checkpoint::load(run.join("checkpoints/best.safetensors")).unwrap();
    let old = dir.join("old.safetensors");
    common::save_without_checksum(&old, &ck.tensors, &ck.metadata);
    let config = tiny_toml(&dir, &dir.join("data"), 1);
    let text = ok(&[
        "train",
        "--config",
        s(&config),
        "--init",
        s(&old),
        "--out",
        s(&dir.join("a")),
        "--quiet",
    ]);
    assert!(
        text.contains("old.safetensors has no checksum") && text.contains("without checking"),
        "{text}"
    );
    let _ = fs::remove_dir_all(&dir);
}

#[test]
fn cameras_and_trials_that_see_no_one_and_odd_files_are_named() {
    let dir = scratch("silent-small");
    // a batch of two trials: one whose cam03 sees no one and has negative confidences and a
    // turned image size, one where no camera sees anyone
    let batch = dir.join("batch");
    let seen = project_at(&batch.join("trial_a"));
    let empty = project_at(&batch.join("trial_b"));
    edit_frames(&seen, "cam03_json", |v| v["people"] = serde_json::json!([]));
    edit_frames(&seen, "cam01_json", |v| {
        v["people"][0]["pose_keypoints_2d"][2] = serde_json::json!(-0.5)
    });
    for cam in ["cam01_json", "cam02_json", "cam03_json", "cam04_json"] {
        edit_frames(&empty, cam, |v| v["people"] = serde_json::json!([]));
    }
    let calib = seen.join("calibration/Calib_board.toml");
    let text = fs::read_to_string(&calib).unwrap().replacen(
        "size = [ 1920.0, 1080.0,]",
        "size = [ 1080.0, 1920.0,]",
        1,
    );
    fs::write(&calib, text).unwrap();
    fs::write(batch.join("Config.toml"), "[project]\nexclude_from_batch = ['trial_c']\n").unwrap();
    let text = triangulate(&batch, &[]);
    for says in [
        "camera 00_02",
        "sees no one in any of its 3 files",
        "sequence trial_b: no one is seen by 2 or more cameras",
        "4 keypoints with a negative confidence",
        "exclude_from_batch has 1 entries naming no trial here",
        "trial_c",
        "camera 00_00: size [1080, 1920] (portrait)",
        "swapped",
    ] {
        assert!(text.contains(says), "{says}:\n{text}");
    }
    // predict names the camera too
    let ck = trained_run(&dir).join("checkpoints/best.safetensors");
    let text = ok(&[
        "predict",
        "--checkpoint",
        s(&ck),
        "--data",
        s(&seen),
        "--up",
        "+z",
        "--out",
        s(&dir.join("p.json")),
        "--backend",
        "cpu",
    ]);
    assert!(text.contains("camera 00_02") && text.contains("sees no one"), "{text}");
    let _ = fs::remove_dir_all(&dir);
}
