//! The training loop, written once for any [`Backend`]: epochs over the batcher with the
//! learning rate decayed per epoch, orthographic re-projection for the first `ortho_epochs` then
//! perspective, validation every epoch, early stopping with patience, `best` and `last`
//! checkpoints, and the test split evaluated with the best checkpoint.

pub mod evaluate;
pub mod prepare;
pub mod run_dir;
pub mod settings;
pub mod state;

use std::path::PathBuf;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};

use crate::backend_select::make_backend;
use crate::config::Config;
use crate::data::batcher::Batcher;
use crate::error::{Error, Result};
use crate::loss_config::{LossTerms, Projection};
use crate::report::{MetricRecord, Split};

use evaluate::{evaluate, Evaluation};
use prepare::{prepare, Prepared};
use run_dir::{RunDir, State};
use settings::{adam_at, loss_at, mlp_spec};
use state::Progress;

/// How to run a training (what the config does not say).
#[derive(Debug, Clone)]
pub struct TrainOptions {
    /// The run folder (new), or the run to continue when `resume` is set.
    pub out: PathBuf,
    pub resume: bool,
    /// Print log lines (config, one line per log step and epoch) on the terminal.
    pub progress: bool,
    /// Also draw a progress bar per epoch.
    pub bars: bool,
    /// For tests of resuming: stop (as if killed) after this many optimiser steps in total.
    pub stop_after_steps: Option<u64>,
}

/// What a finished training produced.
pub struct TrainOutcome {
    pub run: PathBuf,
    pub backend: String,
    pub test: Evaluation,
    pub best_epoch: Option<usize>,
    pub epochs_done: usize,
    pub records: Vec<MetricRecord>,
    pub notes: Vec<String>,
}

/// The most views any frame of the dataset has (the evaluation batch's `V`).
fn max_views(p: &Prepared) -> usize {
    p.data.sequences.iter().flat_map(|s| s.frames.iter().map(|f| f.views.len())).max().unwrap_or(1).max(1)
}

fn finite(t: &LossTerms) -> bool {
    t.l_m.is_finite() && t.l_r.is_finite() && t.l.is_finite() && t.l_s.is_finite()
}

/// Trains a network as `cfg` says, into the run folder of `opts`.
pub fn train(cfg: &Config, opts: &TrainOptions) -> Result<TrainOutcome> {
    cfg.validate()?;
    let run = if opts.resume { RunDir::open(&opts.out)? } else { RunDir::create(&opts.out)? };
    let outcome = train_in(cfg, opts, &run);
    if let Err(e) = &outcome {
        // The folder says why it is not a finished run; the checkpoints stay as they were.
        let _ = run.set_status(State::Failed, &e.to_string(), 0, 0);
    }
    outcome
}

fn say(opts: &TrainOptions, bar: Option<&ProgressBar>, line: &str) {
    if !opts.progress {
        return;
    }
    match bar {
        Some(b) => b.println(line),
        None => eprintln!("{line}"),
    }
}

fn train_in(cfg: &Config, opts: &TrainOptions, run: &RunDir) -> Result<TrainOutcome> {
    let (cfg, saved) = if opts.resume {
        let saved = state::load(&run.last())?;
        (saved.config.clone(), Some(saved))
    } else {
        (cfg.clone(), None)
    };
    let cfg = &cfg;
    let resolved = cfg.to_toml_string();
    if opts.progress {
        eprintln!("resolved config:\n{resolved}");
    }
    run.write_text("config.toml", &resolved)?;
    run.set_status(State::Running, "preparing the dataset", 0, 0)?;

    let prep = prepare(cfg, opts.progress)?;
    let mut notes = prep.notes.clone();
    let skeleton = cfg.data.skeleton.skeleton();
    let spec = mlp_spec(cfg, prep.data.joints());
    let vis = cfg.model.visibility_input;
    let (views, frames_per_batch) = (cfg.data.views_per_frame, cfg.data.frames_per_batch);
    let batcher = Batcher::new(&prep.data, &prep.train, views, frames_per_batch, cfg.seed, &prep.norm, vis)?;
    if batcher.is_empty() {
        return Err(Error::size("training split", format!("no usable frame among {} (each needs a triangulated root and two views)", prep.train.len())));
    }
    let eval_frames = cfg.train.eval_batch_frames;
    let max_rows = (views * frames_per_batch).max(eval_frames * max_views(&prep));
    let (mut backend, fallback) = make_backend(cfg.train.backend, cfg.train.adapter.as_deref(), cfg.train.threads, &spec, max_rows, cfg.seed)?;
    notes.extend(fallback);
    for n in &notes {
        say(opts, None, n);
    }
    say(opts, None, &format!(
        "training {} frames ({} dropped as unusable), {} x {} views per batch, {} batches per epoch, on {}",
        batcher.len(),
        batcher.dropped,
        frames_per_batch,
        views,
        batcher.batches_per_epoch(),
        backend.name()
    ));
    backend.set_output_stats(&prep.norm.mu_3d, &prep.norm.sigma_3d)?;

    let mut progress = Progress { epochs_done: 0, step: 0, best_val: None, best_epoch: None, stale_epochs: 0 };
    let mut records = Vec::new();
    if let Some(saved) = &saved {
        if saved.norm != prep.norm {
            return Err(Error::data(run.last(), "normalization_json", "the dataset's statistics differ from the checkpoint's: the data changed since the run started"));
        }
        state::restore(backend.as_mut(), saved)?;
        progress = saved.progress.clone();
        records = run.truncate_metrics(progress.epochs_done)?;
        say(opts, None, &format!("resuming after epoch {} (step {})", progress.epochs_done, progress.step));
    }

    let started = Instant::now();
    let seed = cfg.seed as u32;
    for epoch in progress.epochs_done..cfg.train.epochs {
        if cfg.train.patience > 0 && progress.stale_epochs >= cfg.train.patience {
            break;
        }
        let loss = loss_at(cfg, epoch);
        let hp = adam_at(cfg, epoch);
        let proj = match loss.projection {
            Projection::Orthographic => "orthographic",
            Projection::Perspective => "perspective",
        };
        run.set_status(State::Running, &format!("epoch {} of {}", epoch + 1, cfg.train.epochs), progress.epochs_done, progress.step)?;
        let bar = (opts.progress && opts.bars).then(|| {
            let b = ProgressBar::new(batcher.batches_per_epoch() as u64);
            b.set_style(
                ProgressStyle::with_template("epoch {prefix:>3} [{bar:30}] {pos}/{len} {msg}")
                    .expect("template is valid")
                    .progress_chars("=> "),
            );
            b.set_prefix(format!("{}", epoch + 1));
            b
        });
        let (mut window_start, mut window_steps, mut window_samples) = (Instant::now(), 0u64, 0usize);
        let n_batches = batcher.batches_per_epoch();
        for (i, batch) in batcher.epoch(epoch as u64).enumerate() {
            backend.train_step(&batch, &loss, &hp, seed, progress.step as u32)?;
            progress.step += 1;
            window_steps += 1;
            window_samples += batch.samples();
            let last_of_epoch = i + 1 == n_batches;
            if progress.step.is_multiple_of(cfg.train.log_every.max(1) as u64) || last_of_epoch {
                let t = backend.last_losses()?;
                if !finite(&t) {
                    return Err(Error::NonFinite {
                        what: format!("training loss at epoch {}, step {}", epoch + 1, progress.step),
                        msg: format!(
                            "L_M {} L_R {} L {} L_S {}: the run diverged (try a lower optim.lr); the last good checkpoint is {}",
                            t.l_m,
                            t.l_r,
                            t.l,
                            t.l_s,
                            if run.last().exists() { run.last().display().to_string() } else { "none (no epoch finished)".into() }
                        ),
                    });
                }
                let secs = window_start.elapsed().as_secs_f64().max(1e-9);
                let rec = MetricRecord {
                    epoch,
                    step: progress.step,
                    split: Split::Train,
                    l_m: Some(t.l_m as f64),
                    l_r: Some(t.l_r as f64),
                    l: Some(t.l as f64),
                    l_s: Some(t.l_s as f64),
                    lr: Some(hp.lr as f64),
                    samples_per_s: Some(window_samples as f64 / secs),
                    ms_per_step: Some(1e3 * secs / window_steps as f64),
                    projection: Some(proj.into()),
                    elapsed_s: Some(started.elapsed().as_secs_f64()),
                    ..MetricRecord::default()
                };
                rec.append_to(run.metrics())?;
                let line = format!(
                    "epoch {:>3} step {:>7} | L {:>9.3} L_M {:>9.3} L_R {:>9.3} L_S {:>9.3} | lr {:.2e} | {:>7.1} ms/step {:>8.0} samples/s",
                    epoch + 1,
                    progress.step,
                    t.l,
                    t.l_m,
                    t.l_r,
                    t.l_s,
                    hp.lr,
                    1e3 * secs / window_steps as f64,
                    window_samples as f64 / secs
                );
                if let Some(b) = &bar {
                    b.set_message(format!("L {:.3} | {:.0} samples/s", t.l, window_samples as f64 / secs));
                }
                say(opts, bar.as_ref(), &line);
                records.push(rec);
                (window_start, window_steps, window_samples) = (Instant::now(), 0, 0);
            }
            if let Some(b) = &bar {
                b.inc(1);
            }
            if opts.stop_after_steps.is_some_and(|s| progress.step >= s) {
                if let Some(b) = &bar {
                    b.abandon();
                }
                return Err(Error::size("training", format!("stopped after step {} as asked (stop_after_steps)", progress.step)));
            }
        }
        if let Some(b) = &bar {
            b.finish_and_clear();
        }

        let val = evaluate(backend.as_mut(), &prep.data, &prep.val, &prep.norm, &skeleton, vis, eval_frames, 0)?;
        let mpjpe = val.summary.overall.mpjpe.ok_or_else(|| Error::size("validation", "no validation joint had a reference to compare with"))?;
        if !mpjpe.is_finite() {
            return Err(Error::NonFinite { what: format!("validation MPJPE after epoch {}", epoch + 1), msg: format!("{mpjpe}") });
        }
        progress.epochs_done = epoch + 1;
        let improved = progress.best_val.is_none_or(|b| mpjpe < b);
        if improved {
            progress.best_val = Some(mpjpe);
            progress.best_epoch = Some(epoch);
            progress.stale_epochs = 0;
        } else {
            progress.stale_epochs += 1;
        }
        let rec = MetricRecord {
            epoch,
            step: progress.step,
            split: Split::Val,
            val_mpjpe: Some(mpjpe),
            val_p_mpjpe: val.summary.overall.p_mpjpe,
            lr: Some(hp.lr as f64),
            projection: Some(proj.into()),
            elapsed_s: Some(started.elapsed().as_secs_f64()),
            ..MetricRecord::default()
        };
        // Best first, then last: a kill between the two leaves a `last` one epoch behind, which
        // resuming simply repeats.
        if improved {
            state::save(&run.best(), backend.as_ref(), cfg, cfg.data.skeleton, &prep.norm, &progress)?;
        }
        rec.append_to(run.metrics())?;
        records.push(rec);
        state::save(&run.last(), backend.as_ref(), cfg, cfg.data.skeleton, &prep.norm, &progress)?;
        say(opts, None, &format!(
            "epoch {:>3} done | validation MPJPE {:>7.2} mm{} | {:.0} s",
            epoch + 1,
            mpjpe,
            if improved { " (best)" } else { "" },
            started.elapsed().as_secs_f64()
        ));
    }

    // The test split, with the best checkpoint.
    let best = state::load(&run.best())?;
    state::restore(backend.as_mut(), &best)?;
    let test = evaluate(backend.as_mut(), &prep.data, &prep.test, &prep.norm, &skeleton, vis, eval_frames, 6)?;
    run.write_text("results.json", &(serde_json::to_string_pretty(&test.summary).expect("summary serialises") + "\n"))?;
    let outcome = TrainOutcome {
        run: run.root.clone(),
        backend: backend.name(),
        test,
        best_epoch: progress.best_epoch,
        epochs_done: progress.epochs_done,
        records,
        notes,
    };
    crate::train::report_one(cfg, &outcome, &run.report())?;
    run.set_status(State::Complete, "finished", progress.epochs_done, progress.step)?;
    Ok(outcome)
}

/// Writes the report of one run (tables, loss curves, skeletons) into `dir`.
pub fn report_one(cfg: &Config, o: &TrainOutcome, dir: &std::path::Path) -> Result<()> {
    let sup = cfg.loss.supervision;
    let label = match sup {
        crate::loss_config::Supervision::Weak => "Weakly-supervised",
        crate::loss_config::Supervision::Strong => "Strongly-supervised",
    };
    let input = crate::report::ReportInput {
        title: format!("mvlift: {label} ({})", cfg.data.skeleton.as_str()),
        skeleton_label: skeleton_label(cfg),
        runs: vec![crate::report::RunResult { label: label.into(), supervision: sup, summary: o.test.summary.clone(), best_epoch: o.best_epoch }],
        curves: vec![(label.into(), o.records.clone())],
        frames: o.test.samples.clone(),
        bones: cfg.data.skeleton.skeleton().bones,
    };
    crate::report::write_report(dir, &input, &crate::report::Plotter::new())?;
    Ok(())
}

/// The row name of the paper's Table 2 for a config's skeleton.
pub fn skeleton_label(cfg: &Config) -> String {
    if cfg.data.skeleton.has_hands() { "Body and Hands".into() } else { "Body".into() }
}
