//! Error messages say what is wrong and what to do, through the binary a user runs: the flags
//! that exist, the split a one-project eval needs, a negative number, a missing or misnamed data
//! folder, a rig at one place, views per frame the data cannot fill, a short up vector.

mod cli;
mod common;

use cli::{fails, s, scratch, trained_run, trained_run_as};
use std::path::PathBuf;

fn fixtures() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures")
}

#[test]
fn predict_names_the_flags_that_exist_and_reads_a_toml_calibration_as_toml() {
    let dir = scratch("msg-predict");
    let camera_model = trained_run_as(&dir, "camera").join("checkpoints/best.safetensors");
    let openpose = cli::a_sequence(&dir).join("openpose");
    let out = dir.join("pred.json");
    // "give --calibration or --project": there is no --project
    let e = fails(&[
        "predict",
        "--checkpoint",
        s(&camera_model),
        "--openpose",
        s(&openpose),
        "--out",
        s(&out),
        "--backend",
        "cpu",
    ]);
    assert!(e.contains("--calibration") && e.contains("--data") && !e.contains("--project"), "{e}");
    // a pose2sim TOML given to --calibration was "malformed JSON": now it is read as what it is
    let toml = fixtures().join("pose2sim/calib/Calib_board.toml");
    let e = fails(&[
        "predict",
        "--checkpoint",
        s(&camera_model),
        "--openpose",
        s(&openpose),
        "--calibration",
        s(&toml),
        "--out",
        s(&out),
        "--backend",
        "cpu",
    ]);
    assert!(!e.contains("malformed JSON") && e.contains("cam01") && e.contains("00_00"), "{e}");
    assert!(!out.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn eval_of_one_project_suggests_split_all() {
    let dir = scratch("msg-eval");
    let ck = trained_run(&dir).join("checkpoints/best.safetensors");
    let project = fixtures().join("pose2sim/fx_project");
    let e = fails(&[
        "eval",
        "--checkpoint",
        s(&ck),
        "--data",
        s(&project),
        "--quiet",
        "--backend",
        "cpu",
    ]);
    assert!(e.contains("--split all"), "{e}");
    // a model of the default view_norm (look_at_root) needs the world's up: too few frames to
    // estimate it say so and name --up, which the user can give (the fixture is a Qualisys +z)
    let e = fails(&[
        "eval",
        "--checkpoint",
        s(&ck),
        "--data",
        s(&project),
        "--split",
        "all",
        "--quiet",
        "--backend",
        "cpu",
    ]);
    assert!(e.contains("data.up") && e.contains("--up"), "{e}");
    cli::ok(&[
        "eval",
        "--checkpoint",
        s(&ck),
        "--data",
        s(&project),
        "--split",
        "all",
        "--up",
        "+z",
        "--quiet",
        "--backend",
        "cpu",
    ]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_negative_number_reaches_its_option_and_fps_without_trc_is_refused() {
    let dir = scratch("msg-fps");
    let data = fixtures().join("panoptic/fx_seq");
    let out = dir.join("out");
    // "unexpected argument '-3' found"
    let e = fails(&[
        "triangulate",
        "--data",
        s(&data),
        "--out",
        s(&out),
        "--format",
        "trc",
        "--fps",
        "-30",
    ]);
    assert!(e.contains("--fps -30") && e.contains("positive"), "{e}");
    let e = fails(&["triangulate", "--data", s(&data), "--out", s(&out), "--threads", "-1"]);
    assert!(e.contains("--threads") && e.contains("-1"), "{e}");
    // --fps with the body3d format was ignored without a word
    let e = fails(&["triangulate", "--data", s(&data), "--out", s(&out), "--fps", "30"]);
    assert!(e.contains("--fps") && e.contains("--format trc"), "{e}");
    assert!(!out.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// A copy of the four-camera pose2sim project at `to`.
fn project_at(to: &std::path::Path) -> PathBuf {
    common::copy_dir(&fixtures().join("pose2sim/fx_project"), to);
    to.to_path_buf()
}

#[test]
fn a_missing_data_folder_or_a_file_given_as_one_is_said_as_such() {
    let dir = scratch("msg-data");
    let ck = trained_run(&dir).join("checkpoints/best.safetensors");
    let config = cli::tiny_toml(&dir, &dir.join("data"), 1);
    let out = dir.join("out");
    // "no known layout here" for both, or a bare "No such file or directory (os error 2)"
    for (data, says) in
        [(dir.join("no-such-dir"), "does not exist"), (config.clone(), "is a file, not a folder")]
    {
        for args in [
            vec!["train", "--config", s(&config), "--data", s(&data), "--out", s(&out), "--quiet"],
            vec!["train", "--config", s(&config), "--mix", s(&data), "--out", s(&out), "--quiet"],
            vec!["eval", "--checkpoint", s(&ck), "--data", s(&data), "--quiet"],
            vec!["triangulate", "--data", s(&data), "--out", s(&out)],
            vec![
                "predict",
                "--checkpoint",
                s(&ck),
                "--data",
                s(&data),
                "--out",
                s(&dir.join("p.json")),
            ],
        ] {
            let e = fails(&args);
            assert!(e.contains(says) && e.contains(s(&data)), "{args:?}: {e}");
            assert!(!out.exists(), "{args:?}: a run folder was made for a missing dataset");
        }
    }
    // an empty folder is said to be empty
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let e = fails(&["triangulate", "--data", s(&empty), "--out", s(&out)]);
    assert!(e.contains("is an empty folder"), "{e}");
    // --cache FILE said "File exists (os error 17)"
    let project = project_at(&dir.join("project"));
    let e = fails(&["triangulate", "--data", s(&project), "--out", s(&out), "--cache", s(&config)]);
    assert!(e.contains("--cache") && e.contains("is a file, not a folder"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_rig_at_one_place_and_an_empty_pose_associated_are_named_as_the_cause() {
    let dir = scratch("msg-rig");
    let out = dir.join("out");
    // every camera at the same place: "no one is seen by 2 or more views in any frame"
    let rig = project_at(&dir.join("one-place"));
    let calib = rig.join("calibration/Calib_board.toml");
    let text: String = std::fs::read_to_string(&calib)
        .unwrap()
        .lines()
        .map(|l| if l.starts_with("translation") { "translation = [ 0.0, 0.0, 0.0,]" } else { l })
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(&calib, text).unwrap();
    let e = fails(&["triangulate", "--data", s(&rig), "--out", s(&out)]);
    assert!(
        e.contains("Calib_board.toml")
            && e.contains("stand at one place")
            && e.contains("translation"),
        "{e}"
    );
    // an empty pose-associated/, which pose2sim's order reads before pose/
    let assoc = project_at(&dir.join("associated"));
    for cam in ["cam01_json", "cam02_json", "cam03_json", "cam04_json"] {
        std::fs::create_dir_all(assoc.join("pose-associated").join(cam)).unwrap();
    }
    let e = fails(&["triangulate", "--data", s(&assoc), "--out", s(&out)]);
    assert!(
        e.contains("pose-associated")
            && e.contains("none of its camera folders holds a JSON frame")
            && e.contains("move pose-associated/ away"),
        "{e}"
    );
    assert!(!out.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn views_per_frame_is_checked_against_the_data_trained_on_and_a_short_up_vector_is_named() {
    let dir = scratch("msg-views");
    let data = dir.join("rig");
    cli::ok(&["synth", "--out", s(&data), "--preset", "tiny", "--subjects", "10", "--quiet"]);
    let config = cli::tiny_toml(&dir, &dir.join("data"), 1);
    let text = std::fs::read_to_string(&config).unwrap();
    // 12 views per frame: the config's synthetic rig (5 cameras) was blamed though --data has 6
    let many = dir.join("many-views.toml");
    std::fs::write(&many, text.replace("views_per_frame = 4", "views_per_frame = 12")).unwrap();
    let e = fails(&[
        "train",
        "--config",
        s(&many),
        "--data",
        s(&data),
        "--out",
        s(&dir.join("a")),
        "--quiet",
    ]);
    assert!(
        e.contains("data.views_per_frame")
            && e.contains("6 cameras at most")
            && !e.contains("synthetic rig"),
        "{e}"
    );
    // serde's "did not match any variant of untagged enum"
    let short = dir.join("short-up.toml");
    std::fs::write(&short, text.replace("[data]\n", "[data]\nup = [0.0, 1.0]\n")).unwrap();
    let e = fails(&["train", "--config", s(&short), "--out", s(&dir.join("b")), "--quiet"]);
    assert!(
        e.contains("short-up.toml")
            && e.contains("[0.0, 1.0] has 2 numbers")
            && !e.contains("untagged"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
