//! Running the `mvlift` binary from a test, and a tiny run config for it: the tests of what the
//! commands refuse, write and report go through the same binary a user runs (and can be pointed
//! at an older build to check that they fail there).
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The binary under test.
pub fn bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_mvlift"))
}

/// `mvlift ARGS` run to the end: (success, stdout + stderr).
pub fn mvlift(args: &[&str]) -> (bool, String) {
    // in the temp folder: what a command puts in its working folder (`.mvlift-cache/`) stays out
    // of the source tree; every path the tests pass is absolute
    let out: Output = Command::new(bin())
        .args(args)
        .current_dir(std::env::temp_dir())
        .env("RUST_BACKTRACE", "0")
        .output()
        .expect("mvlift runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr),
    )
}

/// [`mvlift`] that must succeed; returns its output.
pub fn ok(args: &[&str]) -> String {
    let (ok, text) = mvlift(args);
    assert!(ok, "mvlift {} failed:\n{text}", args.join(" "));
    text
}

/// [`mvlift`] that must fail; returns its output.
pub fn fails(args: &[&str]) -> String {
    let (ok, text) = mvlift(args);
    assert!(!ok, "mvlift {} should have failed:\n{text}", args.join(" "));
    text
}

/// A fresh folder for one test.
pub fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mvlift-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A run config of a few seconds: 10 subjects x 16 frames on 5 cameras (8 / 1 / 1 sequences),
/// hidden width 16, CPU, one thread, `epochs` epochs; its dataset under `data`. Pixel input, so
/// that `predict` lifts without a calibration.
pub fn tiny_toml(dir: &Path, data: &Path, epochs: usize) -> PathBuf {
    let path = dir.join(format!("tiny-{epochs}.toml"));
    let text = format!(
        "seed = 42\n[model]\nhidden = 16\ninput_norm = \"pixels\"\n[data]\npath = \"{}\"\nviews_per_frame = 4\nframes_per_batch = 8\n\
         [data.synth]\nsubjects = 10\nsequences = 1\nframes = 16\ncameras = 5\nmocap_fraction = 0.0\n\
         [train]\nepochs = {epochs}\nlog_every = 4\neval_batch_frames = 8\nbackend = \"cpu\"\nthreads = 1\n",
        data.display()
    );
    std::fs::write(&path, text).unwrap();
    path
}

/// Trains the tiny config into `dir/run` (one epoch) and returns the run folder.
pub fn trained_run(dir: &Path) -> PathBuf {
    trained_run_as(dir, "pixels")
}

/// [`trained_run`] with the input convention `input_norm`, into `dir/run-<input_norm>`.
pub fn trained_run_as(dir: &Path, input_norm: &str) -> PathBuf {
    let config = tiny_toml(dir, &dir.join("data"), 1);
    let text = std::fs::read_to_string(&config)
        .unwrap()
        .replace("input_norm = \"pixels\"", &format!("input_norm = \"{input_norm}\""));
    let config = dir.join(format!("tiny-{input_norm}.toml"));
    std::fs::write(&config, text).unwrap();
    let run = dir.join(if input_norm == "pixels" {
        "run".to_string()
    } else {
        format!("run-{input_norm}")
    });
    ok(&["train", "--config", config.to_str().unwrap(), "--out", run.to_str().unwrap(), "--quiet"]);
    run
}

/// `path` as a `&str` for an argument list.
pub fn s(path: &Path) -> &str {
    path.to_str().unwrap()
}

/// The first sequence folder of the synthetic dataset that [`trained_run`] generated under `dir`.
pub fn a_sequence(dir: &Path) -> PathBuf {
    let synth = std::fs::read_dir(dir.join("data"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.join("synth_manifest.json").is_file())
        .unwrap();
    let mut seqs: Vec<PathBuf> = std::fs::read_dir(&synth)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.join("openpose").is_dir())
        .collect();
    seqs.sort();
    seqs.remove(0)
}
