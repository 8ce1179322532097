//! Messages that used to be vague now say what is wrong and what to do (the "vague"
//! cases), through the binary a user runs.

mod cli;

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
