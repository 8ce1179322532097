//! `[train] init` / `mvlift train --init`: a run that starts from a trained checkpoint takes its
//! parameters, batch-norm and normalisation statistics and its network settings, with a fresh
//! Adam; records the checkpoint's path and sha256; keeps the initial model as `best` unless an
//! epoch validates better; resumes like any run.

mod common;

use std::path::{Path, PathBuf};

use mvlift::checkpoint::trained::{self, Saved};
use mvlift::config::{BackendKind, BnStats, Config, InputStats};
use mvlift::export::metadata::sha256_hex;
use mvlift::prepare::prepare;
use mvlift::train::init::{self, InitRecord};
use mvlift::train::{resume, train, TrainOptions, TrainOutcome};

fn tiny(data: &Path) -> Config {
    let mut c = common::tiny_config(data, 16, 5, 24);
    c.data.views_per_frame = 4;
    c.train.epochs = 2;
    c.train.log_every = 3;
    // The CPU reference is bit-for-bit deterministic, so comparisons can be exact.
    c.train.backend = BackendKind::Cpu;
    c
}

fn opts(out: &Path, stop: Option<u64>) -> TrainOptions {
    TrainOptions { stop_after_steps: stop, ..TrainOptions::quiet(out.to_path_buf()) }
}

fn run(cfg: &Config, out: &Path) -> TrainOutcome {
    train(cfg, &opts(out, None)).unwrap()
}

fn load(run: &Path, which: &str) -> Saved {
    trained::load(&run.join(format!("checkpoints/{which}.safetensors"))).unwrap()
}

/// A model trained for two epochs on `tiny`'s data, and its data folder.
fn pretrained(name: &str) -> (PathBuf, PathBuf) {
    let data = common::scratch(&format!("{name}-data"));
    let pre = common::scratch(&format!("{name}-pre"));
    run(&tiny(&data), &pre);
    (data, pre.join("checkpoints/best.safetensors"))
}

/// The same rig with other people (another generator seed), network settings left at defaults
/// that contradict the checkpoint's: the run's config as `--init` would make it.
fn adapting(data: &Path, ckpt: &Path) -> Config {
    let mut c = tiny(data);
    c.data.synth.seed = 99;
    c.model.hidden = 128;
    c.train.init = Some(ckpt.to_path_buf());
    init::adopt_network(&mut c, None, &init::load(ckpt).unwrap()).unwrap();
    c
}

fn max_abs_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max)
}

#[test]
fn an_init_run_starts_from_the_checkpoint_with_a_fresh_adam() {
    let (data, ckpt) = pretrained("init-start");
    let from = trained::load(&ckpt).unwrap();
    let mut cfg = adapting(&data, &ckpt);
    assert_eq!(cfg.model.hidden, 24, "the network settings are the checkpoint's");
    // Adam moves a weight by about lr a step: at 1e-12 the parameters stay where they started.
    cfg.optim.lr = 1e-12;
    cfg.train.epochs = 1;
    let out = common::scratch("init-start-run");
    run(&cfg, &out);
    let last = load(&out, "last");
    assert!(
        max_abs_diff(&last.params, &from.params) < 1e-6,
        "the run did not start from the checkpoint's parameters"
    );
    // batch norm frozen (the default): the checkpoint's running statistics, untouched
    assert!(
        last.bn_state == from.bn_state,
        "frozen batch norm must keep the checkpoint's running statistics"
    );
    // a fresh Adam: its step count is this run's steps, not the checkpoint's plus this run's
    assert!(from.adam.2 > 0);
    assert_eq!(last.adam.2 as u64, last.progress.step);
    assert_eq!(last.progress.epochs_done, 1);
    // "keep": the checkpoint's normaliser as it was, although the data (other people) differs
    assert_eq!(last.norm, from.norm);
    assert_ne!(
        prepare(&cfg, false).unwrap().norm.mu_2d,
        from.norm.mu_2d,
        "the test needs data with other statistics"
    );
    // the run folder records the checkpoint
    let rec: InitRecord =
        serde_json::from_str(&std::fs::read_to_string(out.join(init::INIT_JSON)).unwrap()).unwrap();
    assert_eq!(rec.checkpoint, ckpt);
    assert_eq!(rec.sha256, sha256_hex(&std::fs::read(&ckpt).unwrap()));
    assert_eq!((rec.epochs, rec.input_stats), (2, InputStats::Keep));
    assert_eq!(last.config.train.init.as_deref(), Some(ckpt.as_path()));

    // "refit": the input statistics of this run's training split, the checkpoint's output ones;
    // batch norm "batch": the running statistics follow this run's batches
    cfg.train.init_input_stats = InputStats::Refit;
    cfg.train.init_bn_stats = BnStats::Batch;
    let out2 = common::scratch("init-refit-run");
    run(&cfg, &out2);
    let refit = load(&out2, "last");
    let fitted = prepare(&cfg, false).unwrap().norm;
    assert_eq!((&refit.norm.mu_2d, &refit.norm.sigma_2d), (&fitted.mu_2d, &fitted.sigma_2d));
    assert_eq!((&refit.norm.mu_3d, &refit.norm.sigma_3d), (&from.norm.mu_3d, &from.norm.sigma_3d));
    assert!(
        max_abs_diff(&refit.bn_state, &from.bn_state) > 1e-3,
        "batch norm \"batch\" must update the running statistics"
    );
    for d in [out, out2, data, ckpt.parent().unwrap().parent().unwrap().to_path_buf()] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn an_init_run_whose_epochs_all_validate_worse_ends_with_its_initial_model() {
    let (data, ckpt) = pretrained("init-worse");
    let from = trained::load(&ckpt).unwrap();
    let mut cfg = adapting(&data, &ckpt);
    // steps this large wreck the trained network while staying under the divergence rule's 10 m
    // (on this seeded CPU run 0.05 and 0.2 still improve the two-epoch model; 0.5 and 1 diverge
    // past 10 m and stop the run)
    cfg.optim.lr = 0.35;
    cfg.train.epochs = 1;
    let out = common::scratch("init-worse-run");
    let o = run(&cfg, &out);
    assert_eq!(o.best_epoch, None, "no epoch should beat the trained model at this learning rate");
    let best = load(&out, "best");
    assert!(
        best.params == from.params && best.bn_state == from.bn_state,
        "best must be the initial model"
    );
    assert!(max_abs_diff(&load(&out, "last").params, &from.params) > 1e-3);
    for d in [out, data, ckpt.parent().unwrap().parent().unwrap().to_path_buf()] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn network_settings_come_from_the_checkpoint_and_a_contradiction_names_the_key() {
    let (data, ckpt) = pretrained("init-keys");
    let from = init::load(&ckpt).unwrap();
    let table = |text: &str| text.parse::<toml::Table>().unwrap();
    let mut cfg = tiny(&data);
    cfg.model.hidden = 128;
    cfg.model.visibility_input = false;
    // keys the config file leaves out come from the checkpoint
    init::adopt_network(&mut cfg, Some(&table("seed = 3\n[model]\ndropout = 0.1\n")), &from)
        .unwrap();
    assert_eq!((cfg.model.hidden, cfg.model.visibility_input), (24, true));
    // the same value is fine; another is an error naming the key
    init::adopt_network(&mut cfg, Some(&table("[model]\nhidden = 24\n")), &from).unwrap();
    for (text, key) in [
        ("[model]\nhidden = 128\n", "model.hidden"),
        ("[model]\ninput_norm = \"pixels\"\n", "model.input_norm"),
        ("[data]\nskeleton = \"body-hands\"\n", "data.skeleton"),
    ] {
        let e = init::adopt_network(&mut cfg, Some(&table(text)), &from).unwrap_err().to_string();
        assert!(e.contains(&format!("`{key}`")) && e.contains(&ckpt.display().to_string()), "{e}");
    }
    // a run config that disagrees with its checkpoint fails before training
    let mut bad = tiny(&data);
    bad.model.blocks = 1;
    bad.train.init = Some(ckpt.clone());
    let out = common::scratch("init-keys-run");
    let e =
        train(&bad, &opts(&out, None)).err().expect("a contradicting run must fail").to_string();
    assert!(e.contains("`model.blocks`"), "{e}");
    for d in [out, data, ckpt.parent().unwrap().parent().unwrap().to_path_buf()] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn resuming_an_init_run_matches_an_uninterrupted_one() {
    let (data, ckpt) = pretrained("init-resume");
    let mut cfg = adapting(&data, &ckpt);
    cfg.train.init_input_stats = InputStats::Refit;
    let (full, cut) = (common::scratch("init-resume-full"), common::scratch("init-resume-cut"));
    run(&cfg, &full);
    let steps_per_epoch = load(&full, "last").progress.step / 2;
    assert!(steps_per_epoch >= 2, "need several steps per epoch, got {steps_per_epoch}");
    let stop = steps_per_epoch + steps_per_epoch / 2;
    assert!(train(&cfg, &opts(&cut, Some(stop))).is_err(), "the run should have stopped");
    // the checkpoint moves away: resuming needs only the run folder
    let moved = ckpt.with_extension("moved");
    std::fs::rename(&ckpt, &moved).unwrap();
    resume(&opts(&cut, None)).unwrap();
    let (a, b) = (load(&full, "last"), load(&cut, "last"));
    assert_eq!(a.progress, b.progress);
    assert!(a.params == b.params && a.bn_state == b.bn_state, "parameters differ after resuming");
    assert!(
        a.adam.0 == b.adam.0 && a.adam.1 == b.adam.1 && a.adam.2 == b.adam.2,
        "Adam state differs after resuming"
    );
    assert_eq!(a.norm, b.norm);
    for d in [full, cut, data, moved.parent().unwrap().parent().unwrap().to_path_buf()] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn mixing_spreads_another_datasets_batches_among_the_training_ones() {
    let (data, ckpt) = pretrained("init-mix");
    let mut cfg = adapting(&data, &ckpt);
    cfg.train.epochs = 1;
    // the pretraining data, every frame of it, as [data.mix]
    cfg.data.mix.path = Some(mvlift::prepare::synth_dir(&tiny(&data)));
    cfg.data.mix.fraction = 0.5;
    let out = common::scratch("init-mix-run");
    run(&cfg, &out);
    let mixed = load(&out, "last");
    let mut plain = cfg.clone();
    plain.data.mix.path = None;
    let out2 = common::scratch("init-mix-plain");
    run(&plain, &out2);
    let alone = load(&out2, "last");
    // fraction 0.5: as many mixed-in batches as training ones
    assert_eq!(mixed.progress.step, 2 * alone.progress.step);
    assert!(mixed.params != alone.params);
    // a mix path that holds no dataset is an error naming the key
    cfg.data.mix.path = Some(data.join("no-such-dataset"));
    let e = train(&cfg, &opts(&common::scratch("init-mix-bad"), None))
        .err()
        .expect("a bad mix path must fail")
        .to_string();
    assert!(e.contains("no-such-dataset"), "{e}");
    for d in [out, out2, data, ckpt.parent().unwrap().parent().unwrap().to_path_buf()] {
        let _ = std::fs::remove_dir_all(d);
    }
}
