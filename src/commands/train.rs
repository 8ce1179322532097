//! `mvlift train`: trains one model (weak or strong) and prints the test results.

use std::path::{Path, PathBuf};

use anyhow::{Context as _, Result};

use crate::backend_select::BackendArgs;
use crate::config::{Config, People, Source};
use crate::keypoint_sets::KeypointSet;
use crate::loss_config::Supervision;
use crate::threads;
use crate::train::run_dir::RunDir;
use crate::train::{train, TrainOptions, TrainOutcome};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Config file (default: configs/quick.toml's settings, built in).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Override the config's loss.supervision.
    #[arg(long, value_enum)]
    pub supervision: Option<Supervision>,
    /// Overrides of the config's train.backend, adapter and threads (not with --resume: a run
    /// continues with the settings it was started with).
    #[command(flatten)]
    pub backend: BackendArgs,
    /// Train on the dataset at this path (Panoptic, or a pose2sim project or batch; the config's
    /// `data.format` decides or detects which) instead of the config's `data.source`.
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// Override the config's data.people: `all` (everyone seen by two cameras, each a sample of
    /// every frame they are in) or `one` (one subject per sequence).
    #[arg(long, value_enum)]
    pub people: Option<People>,
    /// The detector's keypoint set (overrides the config's data.keypoints; 25 keypoints in a
    /// pose2sim project must be said: body25 or body25b).
    #[arg(long, value_enum)]
    pub keypoints: Option<KeypointSet>,
    /// Start from this trained checkpoint: its parameters, batch-norm and normalisation
    /// statistics, and its network settings ([model] hidden, blocks, visibility_input,
    /// input_norm, view_norm, window, [data] skeleton; a config that sets another value is an error), with a fresh
    /// Adam and the config's schedule. Sets [train] init.
    #[arg(long)]
    pub init: Option<PathBuf>,
    /// Mix this dataset's batches into training ([data.mix] path; e.g. the synthetic data the
    /// --init model learnt from, so that adapting does not forget it).
    #[arg(long)]
    pub mix: Option<PathBuf>,
    /// Run folder, new or empty (default: runs/<supervision>-<time>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace the run already in --out (only a run folder: any other folder is never deleted).
    #[arg(long)]
    pub force: bool,
    /// Continue the run in this folder where it stopped (its saved config is used).
    #[arg(long, conflicts_with_all = ["config", "data", "out", "force", "supervision", "backend", "adapter", "threads", "keypoints", "init", "mix", "people"])]
    pub resume: Option<PathBuf>,
    /// Only log lines, no progress bars.
    #[arg(long)]
    pub quiet: bool,
}

/// The config of `args`, with the command-line overrides applied.
pub fn load_config(
    path: Option<&PathBuf>,
    supervision: Option<Supervision>,
    backend: &BackendArgs,
) -> Result<Config> {
    load_config_with(path, supervision, backend, |_| {})
}

/// [`load_config`] with the command's own overrides (`adjust`) applied before the config is
/// validated: `train --data` makes the config's synthetic rig irrelevant to its checks.
pub fn load_config_with(
    path: Option<&PathBuf>,
    supervision: Option<Supervision>,
    backend: &BackendArgs,
    adjust: impl FnOnce(&mut Config),
) -> Result<Config> {
    let loading = |p: &PathBuf| format!("loading config {}", p.display());
    let mut cfg = match path {
        Some(p) => Config::load_unchecked(p).with_context(|| loading(p))?,
        None => Config::default(),
    };
    if let Some(s) = supervision {
        cfg.loss.supervision = s;
    }
    backend.apply(&mut cfg.train);
    adjust(&mut cfg);
    match path {
        Some(p) => cfg.validate().map_err(|e| Config::in_file(p, e)).with_context(|| loading(p))?,
        None => cfg.validate()?,
    }
    Ok(cfg)
}

pub fn run(args: Args) -> Result<()> {
    crate::interrupt::install().context("installing the Ctrl-C / SIGTERM handler")?;
    let bars = !args.quiet;
    let outcome = match &args.resume {
        // The run's own config, read from its checkpoint (once, by `resume`), drives it.
        Some(dir) => {
            let opts = TrainOptions::new(dir.clone(), true, bars);
            crate::train::resume(&opts)
                .with_context(|| format!("resuming the run in {}", dir.display()))?
        }
        None => {
            let mut cfg =
                load_config_with(args.config.as_ref(), args.supervision, &args.backend, |cfg| {
                    if let Some(data) = &args.data {
                        cfg.data.source = Source::Panoptic;
                        cfg.data.path = data.clone();
                    }
                    if let Some(p) = args.people {
                        cfg.data.people = p;
                    }
                    if let Some(k) = args.keypoints {
                        cfg.data.keypoints = Some(k);
                    }
                    if let Some(mix) = &args.mix {
                        cfg.data.mix.path = Some(mix.clone());
                    }
                    if let Some(init) = &args.init {
                        cfg.train.init = Some(init.clone());
                    }
                })?;
            adopt_init(&mut cfg, args.config.as_deref())?;
            cfg.validate()?;
            let out = args
                .out
                .clone()
                .unwrap_or_else(|| RunDir::default_path(cfg.loss.supervision.name()));
            if args.force {
                let mut inputs = crate::train::run_dir::run_inputs(&cfg);
                inputs
                    .extend(crate::files::outputs::inputs(&[("--config", args.config.as_deref())]));
                RunDir::replace(&out, &inputs)?;
            }
            let opts = TrainOptions::new(out, true, bars);
            // Dataset preparation uses rayon too: on the same number of threads as the backend.
            threads::install(cfg.train.threads, || train(&cfg, &opts))
                .and_then(|r| r)
                .with_context(|| format!("training into {}", opts.out.display()))?
        }
    };
    print_outcome(&outcome);
    Ok(())
}

/// [`crate::train::init::adopt_init_network`], the error saying which checkpoint.
pub fn adopt_init(cfg: &mut Config, config_file: Option<&Path>) -> Result<()> {
    let init = cfg.train.init.clone();
    crate::train::init::adopt_init_network(cfg, config_file).with_context(|| {
        let init = init.as_deref().unwrap_or(Path::new("?"));
        format!("taking the network settings of the --init checkpoint {}", init.display())
    })
}

/// The result table a user sees at the end of a run.
pub fn print_outcome(o: &TrainOutcome) {
    let heading = format!(
        "test split against {}, best epoch {}, backend {}",
        o.test.reference.described(),
        o.best_epoch.map_or(0, |e| e + 1),
        o.backend
    );
    crate::commands::eval::print_overall(&heading, &o.test.summary);
    println!("run folder: {} (report/results.md, metrics.jsonl, checkpoints/)", o.run.display());
}
