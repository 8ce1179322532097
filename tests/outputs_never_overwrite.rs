//! The one rule for outputs (src/files/outputs.rs), command by command through the binary: an
//! existing output is refused unless `--force`; an output that is one of the command's inputs
//! (by any path, a hard link included) is refused even with `--force`; a folder that is not the
//! command's own output is never deleted. Each refusal leaves every file as it was.

mod cli;
mod common;

use cli::{fails, ok, s, scratch, trained_run};
use std::fs;
use std::path::PathBuf;

#[test]
fn export_predict_and_eval_never_replace_an_input_and_replace_an_output_only_with_force() {
    let dir = scratch("outputs-files");
    let run = trained_run(&dir);
    let ck = run.join("checkpoints/best.safetensors");
    let before = fs::read(&ck).unwrap();

    // export onto its own checkpoint: by its path, another spelling of it, and a hard link
    let link = dir.join("hard-link.safetensors");
    fs::hard_link(&ck, &link).unwrap();
    let dotted = run.join("checkpoints/./best.safetensors");
    for target in [&ck, &dotted, &link] {
        for force in [false, true] {
            let mut args = vec!["export", "--checkpoint", s(&ck), "--onnx", s(target)];
            if force {
                args.push("--force");
            }
            let e = fails(&args);
            assert!(e.contains("--checkpoint") && e.contains("same file"), "{e}");
        }
    }
    assert_eq!(fs::read(&ck).unwrap(), before, "the checkpoint is untouched");

    // an existing ONNX file: refused, left as it was; replaced with --force
    let onnx = dir.join("lifter.onnx");
    fs::write(&onnx, b"an older model").unwrap();
    let e = fails(&["export", "--checkpoint", s(&ck), "--onnx", s(&onnx)]);
    assert!(e.contains("lifter.onnx") && e.contains("exists") && e.contains("--force"), "{e}");
    assert_eq!(fs::read(&onnx).unwrap(), b"an older model");
    ok(&["export", "--checkpoint", s(&ck), "--onnx", s(&onnx), "--force"]);
    assert!(fs::metadata(&onnx).unwrap().len() > 1000);

    // predict: the same rule for --out, and the checkpoint is never its output
    let seq = cli::a_sequence(&dir);
    let openpose = seq.join("openpose");
    let pred = dir.join("pred.json");
    fs::write(&pred, b"{}").unwrap();
    let e = fails(&[
        "predict",
        "--checkpoint",
        s(&ck),
        "--openpose",
        s(&openpose),
        "--out",
        s(&pred),
        "--backend",
        "cpu",
    ]);
    assert!(e.contains("pred.json") && e.contains("--force"), "{e}");
    assert_eq!(fs::read(&pred).unwrap(), b"{}");
    let e = fails(&[
        "predict",
        "--checkpoint",
        s(&ck),
        "--openpose",
        s(&openpose),
        "--out",
        s(&link),
        "--force",
        "--backend",
        "cpu",
    ]);
    assert!(e.contains("same file"), "{e}");
    ok(&[
        "predict",
        "--checkpoint",
        s(&ck),
        "--openpose",
        s(&openpose),
        "--out",
        s(&pred),
        "--force",
        "--backend",
        "cpu",
    ]);
    assert!(fs::read_to_string(&pred).unwrap().contains("frames"));

    // eval --json: likewise
    let json = dir.join("metrics.json");
    fs::write(&json, b"mine").unwrap();
    let e =
        fails(&["eval", "--checkpoint", s(&ck), "--json", s(&json), "--quiet", "--backend", "cpu"]);
    assert!(e.contains("metrics.json") && e.contains("--force"), "{e}");
    assert_eq!(fs::read(&json).unwrap(), b"mine");
    let e = fails(&[
        "eval",
        "--checkpoint",
        s(&ck),
        "--json",
        s(&dotted),
        "--force",
        "--quiet",
        "--backend",
        "cpu",
    ]);
    assert!(e.contains("same file"), "{e}");
    ok(&[
        "eval",
        "--checkpoint",
        s(&ck),
        "--json",
        s(&json),
        "--force",
        "--quiet",
        "--backend",
        "cpu",
    ]);
    assert!(fs::read_to_string(&json).unwrap().contains("per_joint"));
    assert_eq!(fs::read(&ck).unwrap(), before);
    let _ = fs::remove_dir_all(&dir);
}

#[test]
fn train_never_writes_over_a_folder_that_is_not_a_run_and_replaces_a_run_only_with_force() {
    let dir = scratch("outputs-train");
    let run = trained_run(&dir);
    let config = cli::tiny_toml(&dir, &dir.join("data"), 1);

    // a user's folder holding the names a run writes
    let mine = dir.join("mine");
    fs::create_dir_all(mine.join("report")).unwrap();
    for (name, text) in [
        ("config.toml", "my config"),
        ("results.json", "my results"),
        ("report/results.md", "my notes"),
    ] {
        fs::write(mine.join(name), text).unwrap();
    }
    for force in [false, true] {
        let mut args = vec!["train", "--config", s(&config), "--out", s(&mine), "--quiet"];
        if force {
            args.push("--force");
        }
        let e = fails(&args);
        assert!(
            e.contains("config.toml") && (e.contains("not empty") || e.contains("not an output")),
            "{e}"
        );
    }
    for (name, text) in [
        ("config.toml", "my config"),
        ("results.json", "my results"),
        ("report/results.md", "my notes"),
    ] {
        assert_eq!(fs::read_to_string(mine.join(name)).unwrap(), text, "{name} was changed");
    }
    assert!(
        !mine.join(mvlift::files::lock::LOCK_FILE).exists(),
        "a refused folder is not touched at all"
    );

    // a file as --out says so (it printed "File exists" before)
    let e = fails(&["train", "--config", s(&config), "--out", s(&config), "--quiet"]);
    assert!(e.contains("is a file, not a folder"), "{e}");

    // a finished run: refused, then replaced with --force
    let e = fails(&["train", "--config", s(&config), "--out", s(&run), "--quiet"]);
    assert!(
        e.contains("already holds a run") && e.contains("--resume") && e.contains("--force"),
        "{e}"
    );
    fs::write(run.join("stale.txt"), "from the old run").unwrap();
    ok(&["train", "--config", s(&config), "--out", s(&run), "--force", "--quiet"]);
    assert!(!run.join("stale.txt").exists() && run.join("report/results.md").is_file());
    assert!(fs::read_to_string(run.join("status.json")).unwrap().contains("complete"));

    // resuming a folder that is not a run says so (it said "the run stopped before its first epoch ended")
    let e = fails(&["train", "--resume", s(&mine)]);
    assert!(e.contains("not a run folder"), "{e}");
    let _ = fs::remove_dir_all(&dir);
}

#[test]
fn folder_outputs_are_replaced_only_when_they_are_the_same_commands() {
    let dir = scratch("outputs-folders");
    let fixture = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/panoptic/fx_seq");
    let data = dir.join("data");
    common::copy_dir(&fixture, &data.join("fx_seq"));
    let out = dir.join("tri");
    ok(&["triangulate", "--data", s(&data), "--out", s(&out)]);
    assert!(out.join(mvlift::files::outputs::MARKER).is_file());
    let e = fails(&["triangulate", "--data", s(&data), "--out", s(&out)]);
    assert!(e.contains("--force"), "{e}");
    ok(&["triangulate", "--data", s(&data), "--out", s(&out), "--force"]);
    // never the dataset itself, nor a folder holding it
    for o in [&data, &dir] {
        let e = fails(&["triangulate", "--data", s(&data), "--out", s(o), "--force"]);
        assert!(e.contains("--data") && e.contains("even with --force"), "{e}");
    }
    assert!(data.join("fx_seq/calibration_fx_seq.json").is_file());
    // another command's output folder is not this one's to replace
    let e = fails(&["synth", "--out", s(&out), "--preset", "tiny", "--force", "--quiet"]);
    assert!(e.contains("not an output of `mvlift synth`"), "{e}");
    // compare checks its folder before training anything
    let mine = dir.join("mine");
    fs::create_dir_all(&mine).unwrap();
    fs::write(mine.join("notes.txt"), "mine").unwrap();
    let config = cli::tiny_toml(&dir, &dir.join("synth"), 1);
    let e = fails(&["compare", "--config", s(&config), "--out", s(&mine), "--force", "--quiet"]);
    assert!(e.contains("notes.txt") && e.contains("not an output of `mvlift compare`"), "{e}");
    assert!(!dir.join("synth").exists(), "nothing was generated for a refused comparison");
    let _ = fs::remove_dir_all(&dir);
}
