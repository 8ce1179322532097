//! The training loop, written once for any [`Backend`](crate::backend::Backend): epochs over the batcher with the
//! learning rate decayed per epoch, orthographic re-projection for the first `ortho_epochs` then
//! perspective, validation every epoch, early stopping with patience, `best` and `last`
//! checkpoints, and the test split evaluated with the best checkpoint. The steps of a run are in
//! `session.rs`, one log step in `step_log.rs`, checkpoints of a run in `checkpoint/trained.rs`, the
//! dataset's preparation in `prepare.rs` and the evaluation of a backend in `eval/evaluate.rs`.

pub mod checks;
pub mod compare;
pub mod divergence;
pub mod init;
pub mod mix;
pub mod run_dir;
pub mod session;
pub mod settings;
pub mod step_log;

use std::path::PathBuf;

use crate::backend_select::{make_backend, TileSetting};
use crate::checkpoint::trained::{self, Saved};
use crate::config::Config;
use crate::error::{Error, Result};
use crate::eval::evaluate::{Evaluation, Reference};
use crate::prepare::prepare;
use crate::report::MetricRecord;

use run_dir::{RunDir, RunStatus};
use session::{Session, Stop};
use settings::mlp_spec;

/// How to run a training (what the config does not say).
#[derive(Debug, Clone)]
pub struct TrainOptions {
    /// The run folder: a new one for [`train`], the run to continue for [`resume`].
    pub out: PathBuf,
    /// Print log lines (config, one line per log step and epoch) on the terminal.
    pub progress: bool,
    /// Also draw a progress bar per epoch.
    pub bars: bool,
    /// For tests of resuming (the `test-hooks` feature, which only the tests enable): stop (as if
    /// killed) after this many optimiser steps in total; [`train`] then returns
    /// [`Error::Stopped`] and the run folder says `failed`.
    #[cfg(feature = "test-hooks")]
    pub stop_after_steps: Option<u64>,
}

impl TrainOptions {
    /// A run into `out` (new, or to resume) that runs to its end.
    pub fn new(out: PathBuf, progress: bool, bars: bool) -> Self {
        TrainOptions {
            out,
            progress,
            bars,
            #[cfg(feature = "test-hooks")]
            stop_after_steps: None,
        }
    }

    /// [`TrainOptions::new`] printing nothing (what tests and examples mostly want).
    pub fn quiet(out: PathBuf) -> Self {
        TrainOptions::new(out, false, false)
    }
}

/// What a finished training produced.
pub struct TrainOutcome {
    pub run: PathBuf,
    pub backend: String,
    pub test: Evaluation,
    pub best_epoch: Option<usize>,
    /// What validation scored against to choose `best_epoch` (`[train] select_on`, given the truth
    /// the validation split has).
    pub selected_on: Reference,
    pub epochs_done: usize,
    pub records: Vec<MetricRecord>,
    pub notes: Vec<String>,
}

/// Trains a new network as `cfg` says, into the new run folder `opts.out`; [`resume`] continues
/// a run instead, with the config saved in it.
pub fn train(cfg: &Config, opts: &TrainOptions) -> Result<TrainOutcome> {
    cfg.validate()?;
    if cfg.data.source == crate::config::Source::Panoptic {
        crate::data::formats::frame_files::check_root(&cfg.data.path, "data.path (--data)")?;
    }
    mix::check_not_training_data(cfg)?;
    let run = RunDir::create(&opts.out, &run_dir::run_inputs(cfg))?;
    mark_failure(&run, train_in(cfg, opts, &run, None))
}

/// Continues the run in `opts.out` from its `last` checkpoint, with the config saved in it. The
/// checkpoint is read once, here: its config drives the run and its state goes into the backend.
pub fn resume(opts: &TrainOptions) -> Result<TrainOutcome> {
    let run = RunDir::open(&opts.out)?;
    let saved = trained::load(&run.last());
    let outcome = saved.and_then(|saved| {
        let cfg = saved.config.clone();
        cfg.validate()?;
        train_in(&cfg, opts, &run, Some(saved))
    });
    mark_failure(&run, outcome)
}

/// On failure the folder says why it is not a finished run (`interrupted` for Ctrl-C or
/// SIGTERM), with the epochs and steps it had done; the checkpoints stay as they were. When even
/// that status cannot be written (a full disk), the error says so too.
fn mark_failure(run: &RunDir, outcome: Result<TrainOutcome>) -> Result<TrainOutcome> {
    let Err(e) = outcome else { return outcome };
    let status = if matches!(e, Error::Interrupted { .. }) {
        RunStatus::Interrupted
    } else {
        RunStatus::Failed
    };
    match run.set_final_status(status, &e.to_string()) {
        Ok(()) => Err(e),
        Err(w) => Err(Error::data(
            run.root.join(run_dir::STATUS_FILE),
            "state",
            format!("{e}; and status.json could not be updated to say so: {w}"),
        )),
    }
}

/// The steps of a run: the resolved config, the dataset, the backend, the epochs, then the test
/// and report unless the run was asked to stop part-way.
fn train_in(
    cfg: &Config,
    opts: &TrainOptions,
    run: &RunDir,
    saved: Option<Saved>,
) -> Result<TrainOutcome> {
    let resolved = cfg.to_toml_string();
    if opts.progress {
        eprintln!("resolved config:\n{resolved}");
    }
    run.write_text("config.toml", &resolved)?;
    // a resumed run keeps saying how far it got, whatever happens next
    let (epochs_done, step) =
        saved.as_ref().map_or((0, 0), |s| (s.progress.epochs_done, s.progress.step));
    run.set_status(RunStatus::Running, "preparing the dataset", epochs_done, step)?;
    let from = init::open_for_run(cfg, run, saved.is_some())?;
    let mut prep = prepare(cfg, opts.progress)?;
    checks::data_fits(cfg, &prep.data)?;
    // as eval, predict and export say it of theirs
    prep.notes.extend(from.as_ref().and_then(|f| f.saved.unverified_note(&f.path)));
    prep.norm = init::run_normaliser(cfg, from.as_ref(), saved.as_ref(), prep.norm)?;
    if let Some((data, notes)) = mix::load(cfg, opts.progress)? {
        prep.mix = Some(data);
        prep.notes.extend(notes);
    }
    if crate::interrupt::requested() {
        return Err(Error::Interrupted { step });
    }
    let spec = mlp_spec(cfg, prep.data.joints());
    let max_rows = session::backend_rows(cfg, &prep);
    let tiles = TileSetting::parse(&cfg.train.linear_tile, "train.linear_tile")?;
    let (mut backend, fallback) = make_backend(
        cfg.train.backend,
        cfg.train.adapter.as_deref(),
        cfg.train.threads,
        tiles,
        &spec,
        max_rows,
        cfg.seed,
    )?;
    if let Some(from) = &from {
        init::apply(backend.as_mut(), from)?;
    }
    init::set_batchnorm(cfg, backend.as_mut());
    backend.set_output_stats(&prep.norm.mu_3d, &prep.norm.sigma_3d)?;
    let mut session = Session::open(cfg, opts, run, &prep, backend, fallback, saved)?;
    if from.is_some() {
        // `best` starts as the model the run started from: adapting can only replace it with one
        // that validates better.
        session.validate_initial()?;
    }
    match session.run_epochs()? {
        Stop::AllEpochs | Stop::Patience => session.finish(),
        #[cfg(feature = "test-hooks")]
        Stop::Asked { step } => Err(Error::Stopped { step }),
        Stop::Interrupted { step } => Err(Error::Interrupted { step }),
    }
}

/// Writes the report of one run (tables, loss curves, skeletons) into `dir`.
pub fn report_one(
    cfg: &Config,
    o: &TrainOutcome,
    dir: &std::path::Path,
    viewer: Option<String>,
) -> Result<()> {
    let sup = cfg.loss.supervision;
    let label = match sup {
        crate::loss_config::Supervision::Weak => "Weakly-supervised",
        crate::loss_config::Supervision::Strong => "Strongly-supervised",
    };
    let input = crate::report::ReportInput {
        title: format!("mvlift: {label} ({})", cfg.data.skeleton.as_str()),
        table2_rows: table2_rows(cfg),
        runs: vec![crate::report::RunResult {
            label: label.into(),
            supervision: sup,
            summary: o.test.summary.clone(),
            best_epoch: o.best_epoch,
            selected_on: o.selected_on,
        }],
        curves: vec![(label.into(), o.records.clone())],
        frames: o.test.samples.clone(),
        bones: cfg.data.skeleton.skeleton().bones,
        cross_rig: Vec::new(),
        viewer,
    };
    crate::report::write_report(dir, &input, &crate::report::Plotter::new())?;
    Ok(())
}

/// The rows of the paper's Table 2 for a config's skeleton: (label, joints pooled).
pub fn table2_rows(cfg: &Config) -> Vec<(String, Vec<usize>)> {
    cfg.data.skeleton.table2_groups().into_iter().map(|(l, j)| (l.to_string(), j)).collect()
}
