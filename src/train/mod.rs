//! The training loop, written once for any [`Backend`]: epochs over the batcher with the
//! learning rate decayed per epoch, orthographic re-projection for the first `ortho_epochs` then
//! perspective, validation every epoch, early stopping with patience, `best` and `last`
//! checkpoints, and the test split evaluated with the best checkpoint. The steps of a run are in
//! `session.rs`, one log step in `step_log.rs`, checkpoints of a run in `training_checkpoint.rs`.

pub mod evaluate;
pub mod prepare;
pub mod run_dir;
pub mod session;
pub mod settings;
pub mod step_log;
pub mod training_checkpoint;

use std::path::PathBuf;
use std::sync::Arc;

use crate::backend::Backend;
use crate::config::{BackendKind, Config};
use crate::cpu::CpuBackend;
use crate::error::{Error, Result};
use crate::gpu::{Context, GpuBackend, LinearPath};
use crate::model::MlpSpec;
use crate::report::MetricRecord;

use evaluate::Evaluation;
use prepare::prepare;
use run_dir::{RunDir, RunStatus};
use session::{Session, Stop};
use settings::mlp_spec;
use training_checkpoint::Saved;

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
    /// For tests of resuming: stop (as if killed) after this many optimiser steps in total;
    /// [`train`] then returns [`Error::Stopped`] and the run folder says `failed`.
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

/// The backend a config asks for. With `gpu` and no usable adapter it says so and falls back to
/// the CPU backend; the second value is that message, for the caller to show.
pub fn make_backend(kind: BackendKind, adapter: Option<&str>, spec: &MlpSpec, max_rows: usize, seed: u64) -> Result<(Box<dyn Backend>, Option<String>)> {
    match kind {
        BackendKind::Cpu => Ok((Box::new(CpuBackend::new(spec, max_rows, seed)?), None)),
        BackendKind::Gpu => match Context::new(adapter) {
            Ok(ctx) => {
                // A software adapter works, but the CPU backend's GEMM is an order of magnitude
                // faster on the same cores (BENCHMARKS.md): say so rather than switch silently.
                let cpu_adapter = ctx.info.device_type == wgpu::DeviceType::Cpu;
                let ctx = Arc::new(ctx);
                let gpu = GpuBackend::new(ctx.clone(), spec, max_rows, seed)?;
                let note = cpu_adapter.then(|| {
                    let mut n = format!("the GPU adapter `{}` is a software renderer: on this machine `--backend cpu` is usually much faster", ctx.info.name);
                    // The textured linear path is what makes a CPU adapter usable; say why it is off.
                    if gpu.linear_path() == LinearPath::Buffer {
                        if let Some(why) = LinearPath::textured_unsupported(&ctx, spec, max_rows) {
                            n.push_str(&format!("; its linear layers run on the slower buffer path because {why}"));
                        }
                    }
                    n
                });
                Ok((Box::new(gpu), note))
            }
            Err(e) => {
                let note = format!("no usable GPU adapter ({e}); training on the CPU backend");
                Ok((Box::new(CpuBackend::new(spec, max_rows, seed)?), Some(note)))
            }
        },
    }
}

/// Trains a network as `cfg` says, into the run folder of `opts`. With `opts.resume` the run
/// continues from its `last` checkpoint with the config saved there, and `cfg` is not read (see
/// [`resume`]).
pub fn train(cfg: &Config, opts: &TrainOptions) -> Result<TrainOutcome> {
    if opts.resume {
        return resume(opts);
    }
    cfg.validate()?;
    let run = RunDir::create(&opts.out)?;
    mark_failure(&run, train_in(cfg, opts, &run, None))
}

/// Continues the run in `opts.out` from its `last` checkpoint, with the config saved in it. The
/// checkpoint is read once, here: its config drives the run and its state goes into the backend.
pub fn resume(opts: &TrainOptions) -> Result<TrainOutcome> {
    let run = RunDir::open(&opts.out)?;
    let saved = training_checkpoint::load(&run.last());
    let outcome = saved.and_then(|saved| {
        let cfg = saved.config.clone();
        cfg.validate()?;
        train_in(&cfg, opts, &run, Some(saved))
    });
    mark_failure(&run, outcome)
}

/// On failure the folder says why it is not a finished run; the checkpoints stay as they were.
fn mark_failure(run: &RunDir, outcome: Result<TrainOutcome>) -> Result<TrainOutcome> {
    if let Err(e) = &outcome {
        let _ = run.set_status(RunStatus::Failed, &e.to_string(), 0, 0);
    }
    outcome
}

/// The steps of a run: the resolved config, the dataset, the backend, the epochs, then the test
/// and report unless the run was asked to stop part-way.
fn train_in(cfg: &Config, opts: &TrainOptions, run: &RunDir, saved: Option<Saved>) -> Result<TrainOutcome> {
    let resolved = cfg.to_toml_string();
    if opts.progress {
        eprintln!("resolved config:\n{resolved}");
    }
    run.write_text("config.toml", &resolved)?;
    run.set_status(RunStatus::Running, "preparing the dataset", 0, 0)?;
    let prep = prepare(cfg, opts.progress)?;
    let spec = mlp_spec(cfg, prep.data.joints());
    let max_rows = session::backend_rows(cfg, &prep);
    let (mut backend, fallback) = make_backend(cfg.train.backend, cfg.train.adapter.as_deref(), &spec, max_rows, cfg.seed)?;
    backend.set_output_stats(&prep.norm.mu_3d, &prep.norm.sigma_3d)?;
    let mut session = Session::open(cfg, opts, run, &prep, backend, fallback, saved)?;
    match session.run_epochs()? {
        Stop::AllEpochs | Stop::Patience => session.finish(),
        Stop::Asked { step } => Err(Error::Stopped { step }),
    }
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
