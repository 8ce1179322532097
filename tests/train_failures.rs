//! A run that fails says so with the count of what it did: a failed resume and a full disk keep
//! `epochs_done` (they wrote 0 after 52 epochs, and after one), and the checkpoints stay good; a
//! run whose loss explodes while staying finite stops as diverged; a damaged checkpoint is an
//! error, never a model.

mod common;

use mvlift::checkpoint::trained;
use mvlift::config::{BackendKind, Config};
use mvlift::files::faults::fail_writes;
use mvlift::train::run_dir::{RunStatus, StatusFile};
use mvlift::train::{resume, train, TrainOptions};
use std::path::Path;

fn tiny(data: &Path) -> Config {
    let mut c = common::tiny_config(data, 16, 5, 16);
    c.data.views_per_frame = 4;
    c.data.synth.mocap_fraction = 0.0;
    c.train.epochs = 3;
    c.train.log_every = 4;
    c.train.backend = BackendKind::Cpu;
    c.train.threads = 1;
    c
}

fn opts(out: &Path, stop_after_steps: Option<u64>) -> TrainOptions {
    TrainOptions { stop_after_steps, ..TrainOptions::quiet(out.to_path_buf()) }
}

fn status(run: &Path) -> StatusFile {
    StatusFile::read(run).expect("status.json")
}

/// Steps of one epoch of `cfg`, from a finished run of it.
fn steps_per_epoch(cfg: &Config, run: &Path) -> u64 {
    let mut one = cfg.clone();
    one.train.epochs = 1;
    train(&one, &opts(run, None)).unwrap();
    trained::load(&run.join("checkpoints/last.safetensors")).unwrap().progress.step
}

#[test]
fn a_failed_resume_keeps_the_epochs_done_and_a_damaged_checkpoint_is_an_error() {
    let data = common::scratch("fail-resume-data");
    let cfg = tiny(&data);
    let spe = steps_per_epoch(&cfg, &common::scratch("fail-resume-probe"));
    let run = common::scratch("fail-resume");
    // stopped in the middle of the second epoch: one epoch done
    assert!(train(&cfg, &opts(&run, Some(spe + spe / 2))).is_err());
    assert_eq!(status(&run).epochs_done, 1);
    // flip one byte of a weight in `last`: the file still parses, its values are finite
    let last = run.join("checkpoints/last.safetensors");
    let mut bytes = std::fs::read(&last).unwrap();
    let at = bytes.len() - 7;
    bytes[at] ^= 0x01;
    std::fs::write(&last, &bytes).unwrap();
    let e = trained::load(&last).err().expect("a damaged checkpoint must not load").to_string();
    assert!(e.contains("checksum") && e.contains("last.safetensors"), "{e}");
    let e = resume(&opts(&run, None))
        .err()
        .expect("resuming from a damaged checkpoint fails")
        .to_string();
    assert!(e.contains("checksum"), "{e}");
    let st = status(&run);
    assert_eq!(
        (st.status, st.epochs_done),
        (RunStatus::Failed, 1),
        "a failed resume keeps the count: {st:?}"
    );
    assert!(st.message.contains("checksum"), "{}", st.message);
    for d in [run, data] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn a_full_disk_after_one_epoch_keeps_the_epochs_done_and_the_last_good_checkpoint() {
    let data = common::scratch("full-disk-data");
    let cfg = tiny(&data);
    let run = common::scratch("full-disk");
    // the disk fills up while the second epoch's `last` checkpoint is written
    fail_writes(Some(("last.safetensors", 1)));
    let e = train(&cfg, &opts(&run, None)).err().expect("a full disk stops the run").to_string();
    fail_writes(None);
    assert!(e.contains("No space left on device") && e.contains("last.safetensors"), "{e}");
    let st = status(&run);
    assert_eq!((st.status, st.epochs_done), (RunStatus::Failed, 1), "{st:?}");
    let saved = trained::load(&run.join("checkpoints/last.safetensors")).unwrap();
    assert_eq!(saved.progress.epochs_done, 1, "the last good checkpoint is whole");
    let leftovers: Vec<String> = std::fs::read_dir(run.join("checkpoints"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
    // and the run resumes once there is room again
    resume(&opts(&run, None)).unwrap();
    assert_eq!(status(&run).epochs_done, 3);
    for d in [run, data] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn a_run_whose_loss_explodes_but_stays_finite_stops_as_diverged() {
    let data = common::scratch("explode-data");
    let mut cfg = tiny(&data);
    // lr = 1e6 trained to `complete` with a validation error of 1.5e17 mm; 1e30 overflows to NaN
    cfg.optim.lr = 1e6;
    let run = common::scratch("explode");
    let e = train(&cfg, &opts(&run, None)).err().expect("lr = 1e6 must diverge").to_string();
    assert!(e.contains("diverged"), "{e}");
    let st = status(&run);
    assert_eq!(st.status, RunStatus::Failed);
    assert!(st.message.contains("diverged"), "{}", st.message);
    // the steps it took (the status said epochs_done 0, step 0 after a whole epoch of them)
    let last = mvlift::report::read_metrics_jsonl(run.join("metrics.jsonl")).unwrap();
    let taken = last.iter().map(|r| r.step).max().unwrap();
    assert!(st.step > 0 && st.step >= taken, "{st:?}, metrics up to step {taken}");
    assert!(!run.join("report/results.md").exists());
    for d in [run, data] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn the_divergence_rule_on_validation_and_loss() {
    use mvlift::train::divergence::{check_validation, MPJPE_LIMIT_MM};
    let last = Path::new("/nonexistent/last.safetensors");
    assert!(check_validation(450.0, 0, last).is_ok());
    assert!(check_validation(MPJPE_LIMIT_MM, 0, last).is_ok());
    let e = check_validation(1.5e17, 4, last).unwrap_err().to_string();
    assert!(
        e.contains("diverged") && e.contains("epoch 5") && e.contains("none (no epoch finished)"),
        "{e}"
    );
}

#[test]
fn a_training_checkpoint_from_before_the_checksum_is_used_and_said_to_be_unchecked() {
    let data = common::scratch("old-ckpt-data");
    let mut cfg = tiny(&data);
    cfg.train.epochs = 1;
    let run = common::scratch("old-ckpt");
    train(&cfg, &opts(&run, None)).unwrap();
    let best = run.join("checkpoints/best.safetensors");
    let ck = mvlift::checkpoint::load(&best).unwrap();
    let old = run.join("old.safetensors");
    common::save_without_checksum(&old, &ck.tensors, &ck.metadata);
    let saved = trained::load(&old).unwrap();
    assert!(!saved.verified);
    let new = trained::load(&best).unwrap();
    assert!(new.verified && saved.params == new.params);
    let lifter = mvlift::predict::lifter::Lifter::open(
        &old,
        &mvlift::backend_select::BackendArgs {
            threads: Some(1),
            ..mvlift::backend_select::BackendArgs::on(BackendKind::Cpu)
        },
        8,
    )
    .unwrap();
    assert!(
        lifter.notes.iter().any(|n| n.contains("old.safetensors") && n.contains("no checksum")),
        "{:?}",
        lifter.notes
    );
    // a run started from it says so too (it said nothing)
    cfg.train.init = Some(old.clone());
    let adapted = common::scratch("old-ckpt-init");
    let o = train(&cfg, &opts(&adapted, None)).unwrap();
    assert!(
        o.notes.iter().any(|n| n.contains("old.safetensors") && n.contains("no checksum")),
        "{:?}",
        o.notes
    );
    let _ = std::fs::remove_dir_all(&adapted);
    for d in [run, data] {
        let _ = std::fs::remove_dir_all(d);
    }
}
