//! One training run as named steps, after the dataset is prepared and the backend made:
//! [`Session::open`] (batcher, and the saved state when resuming), [`Session::run_epochs`] (train, log, validate, checkpoint, stop early),
//! [`Session::finish`] (the test split with the best checkpoint, `results.json`, the report).

use std::time::Instant;

use indicatif::ProgressBar;

use crate::backend::Backend;
use crate::config::Config;
use crate::error::{Error, Result};
use crate::report::{MetricRecord, Split};
use crate::skeleton::Skeleton;

use super::divergence;
use super::mix::RunBatches;
use super::run_dir::{RunDir, RunStatus};
use super::settings::{adam_at, loss_at};
use super::step_log::{self, LogAt, LogWindow};
use super::{TrainOptions, TrainOutcome};
use crate::checkpoint::trained::{self as ckpt, Progress, Saved};
use crate::eval::evaluate::{evaluate, has_truth, max_views, Reference};
use crate::prepare::Prepared;

/// Why the epoch loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stop {
    /// Every epoch of `train.epochs` ran.
    AllEpochs,
    /// `train.patience` epochs in a row brought no better validation MPJPE.
    Patience,
    /// `TrainOptions::stop_after_steps` was reached: the run ends as if killed at `step`, with
    /// no test and no report (tests of resuming use it; the `test-hooks` feature).
    #[cfg(feature = "test-hooks")]
    Asked { step: u64 },
    /// Ctrl-C or SIGTERM ([`crate::interrupt`]) after `step`: the run ends resumable, marked
    /// `interrupted`.
    Interrupted { step: u64 },
}

/// A run being trained: everything the steps share.
pub struct Session<'a> {
    cfg: &'a Config,
    opts: &'a TrainOptions,
    run: &'a RunDir,
    prep: &'a Prepared,
    skeleton: Skeleton,
    batches: RunBatches<'a>,
    backend: Box<dyn Backend>,
    progress: Progress,
    /// Every metrics record of the run so far, a resumed run's earlier epochs included.
    records: Vec<MetricRecord>,
    notes: Vec<String>,
    started: Instant,
}

impl<'a> Session<'a> {
    /// Builds the batcher for `prep` around `backend` (made for [`backend_rows`] rows, with the
    /// output statistics of `prep` set) and, with `saved` (the run's `last` checkpoint, read once
    /// by the caller), puts the saved state into the backend. `fallback` is the backend's note.
    pub fn open(
        cfg: &'a Config,
        opts: &'a TrainOptions,
        run: &'a RunDir,
        prep: &'a Prepared,
        mut backend: Box<dyn Backend>,
        fallback: Option<String>,
        saved: Option<Saved>,
    ) -> Result<Session<'a>> {
        let mut notes = prep.notes.clone();
        let (views, frames_per_batch) = (cfg.data.views_per_frame, cfg.data.frames_per_batch);
        let batches = RunBatches::new(cfg, prep, prep.mix.as_ref(), &prep.norm)?;
        let batcher = &batches.main;
        if batcher.is_empty() {
            return Err(Error::size(
                "training split",
                format!(
                    "no usable frame among {} (each needs a triangulated root and two views)",
                    prep.train.len()
                ),
            ));
        }
        notes.extend(fallback);
        let kernels = backend.kernel_report();
        notes.extend(kernels.notes.iter().cloned());
        if let Some(setting) = &kernels.linear_tile {
            let tiles: Vec<String> =
                kernels.products.iter().map(|p| format!("{} {}", p.product, p.tile)).collect();
            notes.push(format!("linear tiles {setting}: {}", tiles.join(", ")));
        }
        let record = serde_json::json!({ "backend": backend.name(), "kernels": kernels });
        run.write_text(
            "backend.json",
            &(serde_json::to_string_pretty(&record).expect("serialises") + "\n"),
        )?;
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
        if let Some(line) = batcher.context().line("training views") {
            say(opts, None, &line);
        }
        if batches.mixed_per_epoch() > 0 {
            say(
                opts,
                None,
                &format!(
                    "mixing in {} batches per epoch from the {} frames of [data.mix]",
                    batches.mixed_per_epoch(),
                    batches.mixed_frames()
                ),
            );
        }

        let (progress, records) = match saved {
            None => (Progress::start(), Vec::new()),
            Some(saved) => {
                if saved.norm != prep.norm {
                    return Err(Error::data(run.last(), "normalization_json", "the dataset's statistics differ from the checkpoint's: the data changed since the run started"));
                }
                ckpt::restore(backend.as_mut(), &saved)?;
                if let Some(n) = saved.unverified_note(&run.last()) {
                    say(opts, None, &n);
                    notes.push(n);
                }
                let records = run.truncate_metrics(saved.progress.epochs_done)?;
                say(
                    opts,
                    None,
                    &format!(
                        "resuming after epoch {} (step {})",
                        saved.progress.epochs_done, saved.progress.step
                    ),
                );
                (saved.progress, records)
            }
        };
        let skeleton = cfg.data.skeleton.skeleton();
        Ok(Session {
            cfg,
            opts,
            run,
            prep,
            skeleton,
            batches,
            backend,
            progress,
            records,
            notes,
            started: Instant::now(),
        })
    }

    /// The epochs from where the run stands to `train.epochs`, or fewer when it stops early.
    pub fn run_epochs(&mut self) -> Result<Stop> {
        for epoch in self.progress.epochs_done..self.cfg.train.epochs {
            if self.progress.out_of_patience(self.cfg.train.patience) {
                return Ok(Stop::Patience);
            }
            if let Some(stop) = self.train_epoch(epoch)? {
                return Ok(stop);
            }
            self.end_epoch(epoch)?;
        }
        Ok(Stop::AllEpochs)
    }

    /// The optimiser steps of one epoch, with a log line every `train.log_every` steps and at the
    /// epoch's last. `Some` when the run was asked to stop part-way.
    fn train_epoch(&mut self, epoch: usize) -> Result<Option<Stop>> {
        let (cfg, opts) = (self.cfg, self.opts);
        let loss = loss_at(cfg, epoch);
        let hp = adam_at(cfg, epoch);
        self.run.set_status(
            RunStatus::Running,
            &format!("epoch {} of {}", epoch + 1, cfg.train.epochs),
            self.progress.epochs_done,
            self.progress.step,
        )?;
        let n_batches = self.batches.batches_per_epoch();
        let bar = (opts.progress && opts.bars).then(|| step_log::epoch_bar(epoch, n_batches));
        let mut window = LogWindow::start();
        // Dropout masks hash (seed, step, ...): the step is the whole random state of a step.
        let seed = cfg.seed as u32;
        for (i, batch) in self.batches.epoch(epoch as u64).enumerate() {
            self.backend.train_step(&batch, &loss, &hp, seed, self.progress.step as u32)?;
            self.progress.step += 1;
            self.run.note_step(self.progress.step);
            window.add_step(batch.samples());
            if self.progress.step.is_multiple_of(cfg.train.log_every.max(1) as u64)
                || i + 1 == n_batches
            {
                let at = LogAt {
                    epoch,
                    step: self.progress.step,
                    hp: &hp,
                    projection: loss.projection,
                    elapsed_s: self.started.elapsed().as_secs_f64(),
                };
                let t = self.backend.last_losses()?;
                divergence::check_finite(&t, &at, &self.run.last())?;
                divergence::check_loss(&self.records, &t, &at, &self.run.last())?;
                let rec = step_log::train_record(&t, &at, &window);
                rec.append_to(self.run.metrics())?;
                self.records.push(rec);
                if let Some(b) = &bar {
                    b.set_message(step_log::bar_message(&t, &window));
                }
                say(opts, bar.as_ref(), &step_log::train_line(&t, &at, &window));
                window = LogWindow::start();
            }
            if let Some(b) = &bar {
                b.inc(1);
            }
            #[cfg(feature = "test-hooks")]
            if opts.stop_after_steps.is_some_and(|s| self.progress.step >= s) {
                if let Some(b) = &bar {
                    b.abandon();
                }
                return Ok(Some(Stop::Asked { step: self.progress.step }));
            }
            let stop = crate::interrupt::requested()
                .then_some(Stop::Interrupted { step: self.progress.step });
            if let Some(stop) = stop {
                if let Some(b) = &bar {
                    b.abandon();
                }
                return Ok(Some(stop));
            }
        }
        if let Some(b) = &bar {
            b.finish_and_clear();
        }
        Ok(None)
    }

    /// Validation after epoch `epoch`: the MPJPE record, early-stopping bookkeeping, and the
    /// `best` (when improved) and `last` checkpoints.
    fn end_epoch(&mut self, epoch: usize) -> Result<()> {
        let cfg = self.cfg;
        let p = self.prep;
        let (mpjpe, p_mpjpe) = self.run_validation_split(&format!("after epoch {}", epoch + 1))?;
        divergence::check_validation(mpjpe, epoch, &self.run.last())?;
        let improved = self.progress.record_validation(epoch, mpjpe);
        let rec = MetricRecord {
            epoch,
            step: self.progress.step,
            split: Split::Val,
            val_mpjpe: Some(mpjpe),
            val_p_mpjpe: p_mpjpe,
            lr: Some(adam_at(cfg, epoch).lr as f64),
            projection: Some(step_log::projection_name(loss_at(cfg, epoch).projection).into()),
            elapsed_s: Some(self.started.elapsed().as_secs_f64()),
            ..MetricRecord::default()
        };
        // Best first, then last: a kill between the two leaves a `last` one epoch behind, which
        // resuming simply repeats.
        if improved {
            ckpt::save(
                &self.run.best(),
                self.backend.as_ref(),
                cfg,
                cfg.data.skeleton,
                &p.norm,
                &self.progress,
            )?;
        }
        rec.append_to(self.run.metrics())?;
        self.records.push(rec);
        ckpt::save(
            &self.run.last(),
            self.backend.as_ref(),
            cfg,
            cfg.data.skeleton,
            &p.norm,
            &self.progress,
        )?;
        say(
            self.opts,
            None,
            &format!(
                "epoch {:>3} done | validation MPJPE {:>7.2} mm{} | {:.0} s",
                epoch + 1,
                mpjpe,
                if improved { " (best)" } else { "" },
                self.started.elapsed().as_secs_f64()
            ),
        );
        Ok(())
    }

    /// Validation MPJPE and P-MPJPE of the network as it stands; `when` names the moment in the
    /// error of a non-finite result.
    fn run_validation_split(&mut self, when: &str) -> Result<(f64, Option<f64>)> {
        let (cfg, p) = (self.cfg, self.prep);
        let val = evaluate(
            self.backend.as_mut(),
            &p.data,
            &p.val,
            p.ups.as_deref(),
            &p.norm,
            &self.skeleton,
            cfg.model.visibility_input,
            cfg.train.eval_batch_frames,
            0,
            cfg.train.select_on,
        )?;
        let mpjpe = val.summary.overall.mpjpe.ok_or_else(|| {
            Error::size("validation", "no validation joint had a reference to compare with")
        })?;
        if !mpjpe.is_finite() {
            return Err(Error::NonFinite {
                what: format!("validation MPJPE {when}"),
                msg: format!("{mpjpe}"),
            });
        }
        Ok((mpjpe, val.summary.overall.p_mpjpe))
    }

    /// For a run started from a checkpoint (`[train] init`), before its first step: the initial
    /// network's validation MPJPE becomes the one to beat and the network the `best` checkpoint,
    /// so that a run whose epochs all validate worse ends with the model it started from.
    pub fn validate_initial(&mut self) -> Result<()> {
        let (mpjpe, _) = self.run_validation_split("before the first epoch")?;
        self.progress.record_initial(mpjpe);
        ckpt::save(
            &self.run.best(),
            self.backend.as_ref(),
            self.cfg,
            self.cfg.data.skeleton,
            &self.prep.norm,
            &self.progress,
        )?;
        say(self.opts, None, &format!("before training | validation MPJPE {mpjpe:>7.2} mm (the --init model: the best until an epoch beats it)"));
        Ok(())
    }

    /// The test split evaluated with the `best` checkpoint, `results.json`, the report, and the
    /// run marked complete.
    pub fn finish(mut self) -> Result<TrainOutcome> {
        let (cfg, p) = (self.cfg, self.prep);
        let best = ckpt::load(&self.run.best())?;
        ckpt::restore(self.backend.as_mut(), &best)?;
        // Six test views are drawn as skeletons in the report.
        let test = evaluate(
            self.backend.as_mut(),
            &p.data,
            &p.test,
            p.ups.as_deref(),
            &p.norm,
            &self.skeleton,
            cfg.model.visibility_input,
            cfg.train.eval_batch_frames,
            6,
            Reference::Truth,
        )?;
        self.run.write_text(
            "results.json",
            &(serde_json::to_string_pretty(&test.summary).expect("summary serialises") + "\n"),
        )?;
        let outcome = TrainOutcome {
            run: self.run.root.clone(),
            backend: self.backend.name(),
            test,
            best_epoch: self.progress.best_epoch,
            selected_on: cfg.train.select_on.given(has_truth(&p.data, &p.val)),
            epochs_done: self.progress.epochs_done,
            records: self.records,
            notes: self.notes,
        };
        // the test split in 3D beside the tables, lifted by the same backend and checkpoint
        let viewer = crate::view::run::write_report_viewer(
            self.backend.as_mut(),
            cfg,
            p,
            &self.run.root,
            &self.run.report(),
        )?;
        super::report_one(cfg, &outcome, &self.run.report(), Some(viewer.into()))?;
        self.run.set_status(
            RunStatus::Complete,
            "finished",
            self.progress.epochs_done,
            self.progress.step,
        )?;
        Ok(outcome)
    }
}

/// The rows the backend's buffers hold: the larger of a training batch and an evaluation batch.
pub fn backend_rows(cfg: &Config, prep: &Prepared) -> usize {
    (cfg.data.views_per_frame * cfg.data.frames_per_batch)
        .max(cfg.train.eval_batch_frames * max_views(&prep.data))
}

/// A log line on the terminal when `opts.progress` is set, above the progress bar if one is drawn.
fn say(opts: &TrainOptions, bar: Option<&ProgressBar>, line: &str) {
    if !opts.progress {
        return;
    }
    match bar {
        Some(b) => b.println(line),
        None => eprintln!("{line}"),
    }
}
