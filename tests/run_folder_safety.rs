//! A run folder is written by one process at a time (its OS lock), says `interrupted` after
//! Ctrl-C or SIGTERM and resumes from there, and keeps the count of the epochs it did when a
//! resume fails or the disk fills up.

mod cli;

use cli::{fails, ok, s, scratch, tiny_toml};
use mvlift::files::lock::{try_lock, LOCK_FILE};
use mvlift::train::run_dir::{RunStatus, StatusFile};
use std::fs;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn status(run: &Path) -> StatusFile {
    StatusFile::read(run).unwrap_or_else(|| panic!("no readable status.json in {}", run.display()))
}

fn spawn_train(args: &[&str]) -> Child {
    Command::new(cli::bin())
        .arg("train")
        .args(args)
        .arg("--quiet")
        .env("RUST_BACKTRACE", "0")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn signal(child: &Child, sig: &str) {
    let ok = Command::new("kill")
        .arg(format!("-{sig}"))
        .arg(child.id().to_string())
        .status()
        .unwrap()
        .success();
    assert!(ok, "kill -{sig} failed");
}

#[test]
fn a_held_lock_refuses_a_second_training_and_a_resume() {
    let dir = scratch("held-lock");
    let config = tiny_toml(&dir, &dir.join("data"), 1);
    let run = dir.join("run");
    ok(&["train", "--config", s(&config), "--out", s(&run), "--quiet"]);
    // this test holds the lock as a training process would
    let held = try_lock(&run.join(LOCK_FILE)).unwrap().expect("the finished run released its lock");
    let e = fails(&["train", "--resume", s(&run)]);
    assert!(
        e.contains("is in use") && e.contains(&format!("process {}", std::process::id())),
        "{e}"
    );
    let fresh = dir.join("fresh");
    fs::create_dir_all(&fresh).unwrap();
    let lock2 = try_lock(&fresh.join(LOCK_FILE)).unwrap().unwrap();
    let e = fails(&["train", "--config", s(&config), "--out", s(&fresh), "--quiet"]);
    assert!(e.contains("is in use"), "{e}");
    assert!(!fresh.join("status.json").exists(), "the refused run wrote nothing");
    drop((held, lock2));
    ok(&["train", "--config", s(&config), "--out", s(&fresh), "--quiet"]);
    let _ = fs::remove_dir_all(&dir);
}

#[test]
fn two_trainings_started_together_into_one_folder_never_both_succeed() {
    let dir = scratch("race");
    let config = tiny_toml(&dir, &dir.join("data"), 2);
    for i in 0..4 {
        let run = dir.join(format!("run{i}"));
        let (a, b) = (
            spawn_train(&["--config", s(&config), "--out", s(&run)]),
            spawn_train(&["--config", s(&config), "--out", s(&run)]),
        );
        let (a, b) = (a.wait_with_output().unwrap(), b.wait_with_output().unwrap());
        assert!(
            a.status.success() != b.status.success(),
            "try {i}: exactly one may succeed ({} / {})",
            a.status,
            b.status
        );
        let loser = if a.status.success() { &b } else { &a };
        let why = String::from_utf8_lossy(&loser.stderr);
        assert!(why.contains("is in use") || why.contains("already holds a run"), "try {i}: {why}");
        let metrics = fs::read_to_string(run.join("metrics.jsonl")).unwrap();
        assert_eq!(
            metrics.matches("\"split\":\"val\"").count(),
            2,
            "try {i}: each epoch validated once"
        );
        assert_eq!(status(&run).status, RunStatus::Complete);
    }
    let _ = fs::remove_dir_all(&dir);
}

/// Epochs the `last` checkpoint of `run` holds, 0 while there is none.
fn saved_epochs(run: &Path) -> usize {
    mvlift::checkpoint::trained::load(&run.join("checkpoints/last.safetensors"))
        .map_or(0, |s| s.progress.epochs_done)
}

/// Waits (at most a minute) until the `last` checkpoint of `run` holds more than `epochs` epochs.
fn wait_past(run: &Path, epochs: usize) {
    let t0 = Instant::now();
    while saved_epochs(run) <= epochs {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "{} never got past epoch {epochs}",
            run.display()
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Sends `sig` to the training `child` once it is past `epochs`, and checks what it left.
fn interrupt(run: &Path, child: Child, sig: &str, epochs: usize, total: usize) -> usize {
    wait_past(run, epochs);
    signal(&child, sig);
    let out = child.wait_with_output().unwrap();
    assert!(!out.status.success(), "SIG{sig}: the process must exit non-zero");
    let st = status(run);
    assert_eq!(st.status, RunStatus::Interrupted, "SIG{sig}: {st:?}");
    assert!(
        st.message.contains("interrupted") && st.message.contains("--resume"),
        "{}",
        st.message
    );
    let saved = saved_epochs(run);
    assert!(saved > epochs && saved < total, "SIG{sig}: {saved} epochs saved");
    assert_eq!(
        st.epochs_done, saved,
        "SIG{sig}: the status counts the epochs the checkpoint holds"
    );
    saved
}

#[test]
fn ctrl_c_and_sigterm_leave_the_run_interrupted_and_resume_still_finishes_it() {
    let dir = scratch("interrupt");
    let total = 150;
    let config = tiny_toml(&dir, &dir.join("data"), total);
    let run = dir.join("run");
    // a run stopped by Ctrl-C (SIGINT), then its resume stopped by SIGTERM, then resumed to the end
    let done =
        interrupt(&run, spawn_train(&["--config", s(&config), "--out", s(&run)]), "INT", 0, total);
    interrupt(&run, spawn_train(&["--resume", s(&run)]), "TERM", done, total);
    ok(&["train", "--resume", s(&run), "--quiet"]);
    let st = status(&run);
    assert_eq!((st.status, st.epochs_done), (RunStatus::Complete, total));
    let _ = fs::remove_dir_all(&dir);
}
