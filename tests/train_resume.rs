//! A run stopped part-way (after its checkpoint of epoch 1, in the middle of epoch 2) and resumed
//! ends with exactly the parameters of an uninterrupted run of the same length; a stopped run's
//! folder does not look finished.

mod common;

use mvlift::checkpoint::trained;
use mvlift::config::{BackendKind, Config};
use mvlift::train::{resume, train, TrainOptions};

fn tiny(data: &std::path::Path) -> Config {
    let mut c = common::tiny_config(data, 16, 5, 24);
    c.data.views_per_frame = 4;
    c.train.epochs = 3;
    c.train.log_every = 3;
    // The CPU reference is bit-for-bit deterministic, so the comparison can be exact.
    c.train.backend = BackendKind::Cpu;
    c
}

#[test]
fn resuming_a_stopped_run_matches_an_uninterrupted_one() {
    let data = common::scratch("resume-data");
    let cfg = tiny(&data);
    let (full, cut) = (common::scratch("resume-full"), common::scratch("resume-cut"));
    train(&cfg, &TrainOptions::quiet(full.clone())).unwrap();
    let steps_per_epoch =
        trained::load(&full.join("checkpoints/last.safetensors")).unwrap().progress.step / 3;
    assert!(steps_per_epoch >= 2, "need several steps per epoch, got {steps_per_epoch}");

    // Stop in the middle of the second epoch, as a kill would.
    let stop = steps_per_epoch + steps_per_epoch / 2;
    let err = train(
        &cfg,
        &TrainOptions {
            out: cut.clone(),
            progress: false,
            bars: false,
            stop_after_steps: Some(stop),
        },
    )
    .err()
    .expect("training should have stopped with an error");
    assert!(err.to_string().contains("stopped after step"), "{err}");
    let status = std::fs::read_to_string(cut.join("status.json")).unwrap();
    assert!(status.contains("\"failed\""), "a stopped run must not look finished: {status}");
    assert!(!cut.join("report/results.md").exists(), "a stopped run has no report");
    assert_eq!(
        trained::load(&cut.join("checkpoints/last.safetensors")).unwrap().progress.epochs_done,
        1
    );

    // A new run into the same folder is refused; resuming continues it.
    let again = train(&cfg, &TrainOptions::quiet(cut.clone()))
        .err()
        .expect("training should have stopped with an error");
    assert!(again.to_string().contains("already holds a run"), "{again}");
    resume(&TrainOptions::quiet(cut.clone())).unwrap();

    let a = trained::load(&full.join("checkpoints/last.safetensors")).unwrap();
    let b = trained::load(&cut.join("checkpoints/last.safetensors")).unwrap();
    assert_eq!(a.progress, b.progress);
    assert!(a.params == b.params, "parameters differ after resuming");
    assert!(
        a.adam.0 == b.adam.0 && a.adam.1 == b.adam.1 && a.adam.2 == b.adam.2,
        "Adam state differs after resuming"
    );
    assert!(a.bn_state == b.bn_state, "batch-norm state differs after resuming");
    // The resumed run's metrics hold each epoch once.
    let m = mvlift::report::read_metrics_jsonl(cut.join("metrics.jsonl")).unwrap();
    let vals: Vec<usize> = m.iter().filter(|r| r.val_mpjpe.is_some()).map(|r| r.epoch).collect();
    assert_eq!(vals, vec![0, 1, 2]);
    for d in [full, cut, data] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn a_diverging_run_stops_with_a_clear_error_and_saves_nothing_bad() {
    let data = common::scratch("diverge-data");
    let mut cfg = tiny(&data);
    // Adam moves every weight by about lr per step: 1e30 overflows f32 within a step or two.
    cfg.optim.lr = 1e30;
    let out = common::scratch("diverge-run");
    let err = train(&cfg, &TrainOptions::quiet(out.clone()))
        .err()
        .expect("a run with lr = 1e30 must diverge");
    let msg = err.to_string();
    assert!(msg.contains("diverged") && msg.contains("step"), "{msg}");
    let status = std::fs::read_to_string(out.join("status.json")).unwrap();
    assert!(status.contains("\"failed\"") && status.contains("diverged"), "{status}");
    assert!(
        !out.join("checkpoints/last.safetensors").exists(),
        "no checkpoint of a diverged network"
    );
    assert!(!out.join("report/results.md").exists());
    for d in [out, data] {
        let _ = std::fs::remove_dir_all(d);
    }
}
