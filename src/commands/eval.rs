//! `mvlift eval`: a checkpoint's metrics (MPJPE, per joint in the paper's order, P-MPJPE,
//! N-MPJPE, PCK@150 and AUC; per sequence and overall) on one split of a dataset, against its 3D
//! truth (or the triangulated 3D where it has none, and then says so).
//!
//! The checkpoint's saved config decides the dataset and the split; `--data DIR` points it
//! elsewhere. The network's input and output statistics are always the checkpoint's.

use std::path::{Path, PathBuf};

use anyhow::{Context as _, Result};

use crate::checkpoint::write_atomically;
use crate::commands::backend_args::BackendArgs;
use crate::config::{BackendKind, Config, People, Source};
use crate::data::frame::{Dataset, FrameRef};
use crate::error::Error;
use crate::predict::lifter::Lifter;
use crate::skeleton::LEFT_HAND_OFFSET;
use crate::threads;
use crate::train::evaluate::{evaluate, Evaluation, Reference};
use crate::train::prepare::{load_all, prepare, world_ups};
use crate::train::training_checkpoint;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Checkpoint to evaluate (a run's checkpoints/best.safetensors).
    #[arg(long)]
    pub checkpoint: PathBuf,
    /// Which split of the checkpoint's dataset to evaluate (`all`: every frame, no split).
    #[arg(long, default_value = "test", value_parser = ["train", "val", "test", "all"])]
    pub split: String,
    /// Dataset to evaluate on instead of the checkpoint's data.path: a Panoptic root (or one
    /// written by `mvlift synth`), or a pose2sim project or batch; the split follows the
    /// checkpoint's data.split. Without 3D truth the triangulated 3D is the reference.
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// Which people to evaluate on, instead of the checkpoint's data.people: `all` (everyone,
    /// each matched to a truth body, results per matched person) or `one` (the subject).
    #[arg(long, value_enum)]
    pub people: Option<People>,
    /// The detector's keypoint set of --data (overrides the checkpoint's data.keypoints; 25
    /// keypoints in a pose2sim project must be said: body25 or body25b).
    #[arg(long, value_enum)]
    pub keypoints: Option<crate::keypoint_sets::KeypointSet>,
    /// Overrides of the checkpoint's train.backend, adapter and threads.
    #[command(flatten)]
    pub backend: BackendArgs,
    /// Also write the metrics (the EvalSummary) to this JSON file.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Replace the --json file if it exists (never one of this command's inputs).
    #[arg(long)]
    pub force: bool,
    /// The world's up, for a model trained with view_norm (as `predict --up`): auto, an axis
    /// (-y: Panoptic; +z: pose2sim, Qualisys) or x,y,z. Default: the checkpoint's [data] up.
    #[arg(long, value_parser = crate::commands::predict::parse_up, allow_hyphen_values = true)]
    pub up: Option<crate::data::batching::up::UpSetting>,
    /// No progress messages while the dataset is prepared.
    #[arg(long)]
    pub quiet: bool,
}

/// A split of the dataset.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SplitName {
    Train,
    Val,
    Test,
    /// Every frame of the dataset (a held-out test set such as a cross-rig one: no split).
    All,
}

impl std::str::FromStr for SplitName {
    type Err = Error;
    fn from_str(s: &str) -> crate::Result<Self> {
        match s {
            "train" => Ok(SplitName::Train),
            "val" => Ok(SplitName::Val),
            "test" => Ok(SplitName::Test),
            "all" => Ok(SplitName::All),
            other => Err(Error::Config { key: "split".into(), msg: format!("`{other}`: expected train, val, test or all") }),
        }
    }
}

impl SplitName {
    pub fn as_str(self) -> &'static str {
        match self {
            SplitName::Train => "train",
            SplitName::Val => "val",
            SplitName::Test => "test",
            SplitName::All => "all",
        }
    }
}

/// What to evaluate.
#[derive(Debug, Clone)]
pub struct EvalRequest {
    pub checkpoint: PathBuf,
    pub split: SplitName,
    pub data: Option<PathBuf>,
    /// `None`: the checkpoint's data.people.
    pub people: Option<People>,
    /// `None`: the checkpoint's data.keypoints.
    pub keypoints: Option<crate::keypoint_sets::KeypointSet>,
    /// `None`: the checkpoint's train.backend.
    pub backend: Option<BackendKind>,
    pub adapter: Option<String>,
    /// `None`: the checkpoint's train.threads.
    pub threads: Option<usize>,
    pub progress: bool,
    /// `None`: the checkpoint's `[data] up` (for a model that turns views).
    pub up: Option<crate::data::batching::up::UpSetting>,
}

impl EvalRequest {
    pub fn new(checkpoint: impl Into<PathBuf>) -> Self {
        EvalRequest { checkpoint: checkpoint.into(), split: SplitName::Test, data: None, people: None, keypoints: None, backend: None, adapter: None, threads: None, progress: false, up: None }
    }
}

/// The result of [`evaluate_checkpoint`].
pub struct EvalOutcome {
    pub evaluation: Evaluation,
    pub split: SplitName,
    /// Frames of the split (before dropping frames without a usable view).
    pub frames: usize,
    pub backend: String,
    /// The dataset root evaluated.
    pub dataset: PathBuf,
    pub notes: Vec<String>,
}

/// Whether any view of the dataset has a hand keypoint.
fn has_hand_keypoints(data: &Dataset) -> bool {
    data.sequences.iter().flat_map(|s| &s.frames).flat_map(|f| &f.views).any(|v| v.vis.iter().skip(LEFT_HAND_OFFSET).any(|&w| w > 0.0))
}

/// The checkpoint's config with `--data` applied: a dataset in a layout the loader knows (a
/// Panoptic root, or a pose2sim project or batch; `data.format` of the saved config decides or
/// detects which) sets source = panoptic, the recorded-data source; for a synthetic checkpoint, a folder already holding its
/// generated rig (`synth-<hash>`) is used as the cache folder. Anything else is an error, rather
/// than a fresh dataset generated where the user did not expect one.
fn config_for(saved: &Config, data: Option<&Path>) -> crate::Result<Config> {
    let mut cfg = saved.clone();
    let Some(dir) = data else { return Ok(cfg) };
    cfg.data.path = dir.to_path_buf();
    if crate::data::formats::layout::detect(dir, cfg.data.format).is_ok() {
        cfg.data.source = Source::Panoptic;
        return Ok(cfg);
    }
    let synth = crate::train::prepare::synth_dir(&cfg);
    if cfg.data.source == Source::Synthetic && synth.join(crate::data::synth::MANIFEST).is_file() {
        return Ok(cfg);
    }
    Err(Error::data(
        dir,
        "--data",
        format!(
            "not a dataset root (expected a Panoptic root with <seq>/calibration_<seq>.json, or a pose2sim project or batch with calibration/*.toml and pose/<camera>_json/){}",
            if cfg.data.source == Source::Synthetic { format!(" nor a folder holding this checkpoint's synthetic dataset ({})", synth.display()) } else { String::new() }
        ),
    ))
}

/// A dataset too small for the checkpoint's split (one project: one sequence, which goes to the
/// training split) is still evaluated whole with `--split all`: the error says so.
fn suggest_split_all(e: Error) -> Error {
    match e {
        Error::Config { key, msg } if key == "data.split" => Error::Config { key, msg: format!("{msg}; to evaluate every frame of this dataset, whatever the split, give --split all") },
        other => other,
    }
}

/// Loads the checkpoint, prepares its (or `--data`'s) dataset and evaluates one split.
pub fn evaluate_checkpoint(req: &EvalRequest) -> crate::Result<EvalOutcome> {
    let saved = training_checkpoint::load(&req.checkpoint)?;
    let mut cfg = config_for(&saved.config, req.data.as_deref())?;
    if let Some(p) = req.people {
        cfg.data.people = p;
    }
    if let Some(k) = req.keypoints {
        cfg.data.keypoints = Some(k);
    }
    if let Some(up) = req.up {
        cfg.data.up = up;
    }
    let mut notes = Vec::new();
    if cfg.data.skeleton != saved.skeleton {
        return Err(Error::data(&req.checkpoint, "skeleton", format!("the saved config says `{}` but the network was trained on `{}`", cfg.data.skeleton.as_str(), saved.skeleton.as_str())));
    }
    // the whole dataset, and (for a split) its split; a dataset evaluated whole needs no split
    let (data, split_frames, ups, report) = match req.split {
        SplitName::All => {
            let (data, load_notes, report) = load_all(&cfg, req.progress)?;
            notes.extend(load_notes);
            let ups = world_ups(&cfg, &data, &mut notes)?;
            (data, None, ups, report)
        }
        split => {
            let prep = prepare(&cfg, req.progress).map_err(suggest_split_all)?;
            notes.extend(prep.notes.iter().cloned());
            let expected = crate::train::init::run_normaliser(&cfg, None, Some(&saved), prep.norm.clone())?;
            if req.data.is_none() && expected != saved.norm {
                notes.push("the dataset's training statistics differ from the checkpoint's: it changed since training".into());
            }
            let frames = match split {
                SplitName::Train => prep.train,
                SplitName::Val => prep.val,
                _ => prep.test,
            };
            (prep.data, Some(frames), prep.ups, prep.report)
        }
    };
    let dataset = match cfg.data.source {
        Source::Panoptic => cfg.data.path.clone(),
        Source::Synthetic => crate::train::prepare::synth_dir(&cfg),
    };
    if saved.skeleton.has_hands() && !has_hand_keypoints(&data) {
        return Err(Error::data(
            &dataset,
            "skeleton",
            format!(
                "the dataset is skeleton `body` (no hand keypoints in any view) but the checkpoint {} was trained on `{}`",
                req.checkpoint.display(),
                saved.skeleton.as_str()
            ),
        ));
    }
    let frames: Vec<FrameRef> = split_frames.unwrap_or_else(|| data.all_frames());
    if frames.is_empty() {
        let hint = if req.split == SplitName::All { "" } else { "; --split all evaluates every frame of the dataset" };
        return Err(Error::size(format!("{} split of {}", req.split.as_str(), dataset.display()), format!("holds no frame{hint}")));
    }
    let max_views = data.sequences.iter().flat_map(|s| s.frames.iter().map(|f| f.views.len())).max().unwrap_or(1).max(1);
    let batch_frames = cfg.train.eval_batch_frames;
    let mut lifter = Lifter::from_saved(&req.checkpoint, saved, req.backend, req.adapter.as_deref(), req.threads, batch_frames * max_views)?;
    notes.extend(lifter.notes.iter().cloned());
    let skeleton = lifter.saved.skeleton.skeleton();
    let norm = lifter.saved.norm.clone();
    let flags = lifter.saved.spec.visibility_input;
    let mut evaluation = evaluate(lifter.backend_mut(), &data, &frames, ups.as_deref(), &norm, &skeleton, flags, batch_frames, 0, Reference::Truth)?;
    // truth bodies matched to no one, in the sequences evaluated
    let evaluated: std::collections::BTreeSet<usize> = frames.iter().map(|f| f.seq).collect();
    evaluation.summary.unmatched_truth = evaluated.iter().filter_map(|&s| report.truth_bodies_unmatched.get(&data.sequences[s].name)).sum();
    if evaluation.reference == Reference::Triangulated {
        notes.push("this split has no 3D truth: the predictions were compared with the triangulated 3D".into());
    }
    if evaluation.summary.overall.mpjpe.is_none() {
        return Err(Error::size(format!("{} split of {}", req.split.as_str(), dataset.display()), "no view had a reference joint to compare with"));
    }
    Ok(EvalOutcome { evaluation, split: req.split, frames: frames.len(), backend: lifter.backend_name(), dataset, notes })
}

/// The result table a user sees: overall metrics, the per-joint table in the paper's order, and
/// MPJPE per sequence and per camera, with the worst camera over the best.
pub fn print_evaluation(o: &EvalOutcome) {
    let s = &o.evaluation.summary;
    let m = &s.overall;
    let mm = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.1}"));
    println!();
    println!(
        "{} split of {} ({:?} reference): {} frames, {} views, backend {}",
        o.split.as_str(),
        o.dataset.display(),
        o.evaluation.reference,
        o.frames,
        m.frames,
        o.backend
    );
    println!("  MPJPE    {:>8} mm", mm(m.mpjpe));
    println!("  P-MPJPE  {:>8} mm", mm(m.p_mpjpe));
    println!("  N-MPJPE  {:>8} mm", mm(m.n_mpjpe));
    println!("  PCK@150  {:>8} %", m.pck150.map_or("-".into(), |v| format!("{:.1}", 100.0 * v)));
    println!("  AUC      {:>8}", m.auc.map_or("-".into(), |v| format!("{v:.3}")));
    println!("per joint (mm):");
    for (name, e) in s.per_joint_table() {
        println!("  {:<12} {:>8}", name, mm(e));
    }
    let rows = |rows: &std::collections::BTreeMap<String, crate::eval::Metrics>| {
        for (name, q) in rows {
            println!(
                "  {:<12} {:>7} {:>8} {:>8} {:>7}%  {:>6} views",
                name,
                mm(q.mpjpe),
                mm(q.p_mpjpe),
                mm(q.n_mpjpe),
                q.pck150.map_or("-".into(), |v| format!("{:.1}", 100.0 * v)),
                q.frames
            );
        }
    };
    if !s.people.is_empty() {
        println!("per person of the truth:   MPJPE  P-MPJPE  N-MPJPE  PCK@150");
        rows(&s.people);
    }
    if s.unmatched_views > 0 || s.unmatched_truth > 0 {
        println!("unmatched: {} views of predicted people matched to no truth body (not scored); {} truth bodies matched to no predicted person", s.unmatched_views, s.unmatched_truth);
    }
    println!("per sequence:   MPJPE  P-MPJPE  N-MPJPE  PCK@150");
    for (name, q) in &s.sequences {
        println!(
            "  {:<12} {:>7} {:>8} {:>8} {:>7}%",
            name,
            mm(q.mpjpe),
            mm(q.p_mpjpe),
            mm(q.n_mpjpe),
            q.pck150.map_or("-".into(), |v| format!("{:.1}", 100.0 * v))
        );
    }
    if !s.cameras.is_empty() {
        println!("per camera:     MPJPE  P-MPJPE    views");
        for (name, q) in &s.cameras {
            println!("  {:<12} {:>7} {:>8} {:>8}", name, mm(q.mpjpe), mm(q.p_mpjpe), q.frames);
        }
        if let Some(c) = s.camera_spread() {
            println!("  worst / best camera: {} / {} = {:.3}", c.worst, c.best, c.ratio());
        }
    }
}

/// Writes the summary as pretty JSON, atomically.
pub fn write_summary(path: &Path, o: &EvalOutcome) -> crate::Result<()> {
    let text = serde_json::to_string_pretty(&o.evaluation.summary).map_err(|e| Error::data(path, "summary", e.to_string()))? + "\n";
    write_atomically(path, |w| w.write_all(text.as_bytes()).map_err(|e| Error::io(path, e)))
}

pub fn run(args: Args) -> Result<()> {
    if let Some(path) = &args.json {
        let inputs = crate::files::outputs::inputs(&[("--checkpoint", Some(&args.checkpoint)), ("--data", args.data.as_deref())]);
        crate::files::outputs::check_file("--json", path, args.force, &inputs)?;
    }
    let req = EvalRequest {
        checkpoint: args.checkpoint.clone(),
        split: args.split.parse()?,
        data: args.data.clone(),
        people: args.people,
        keypoints: args.keypoints,
        backend: args.backend.backend,
        adapter: args.backend.adapter.clone(),
        threads: args.backend.threads,
        progress: !args.quiet,
        up: args.up,
    };
    // The dataset preparation's threads too; the backend's come from the checkpoint otherwise.
    let threads = req.threads.unwrap_or(0);
    let outcome = threads::install(threads, || evaluate_checkpoint(&req)).and_then(|r| r).with_context(|| format!("evaluating {}", args.checkpoint.display()))?;
    for n in &outcome.notes {
        eprintln!("{n}");
    }
    print_evaluation(&outcome);
    if let Some(path) = &args.json {
        write_summary(path, &outcome).with_context(|| format!("writing {}", path.display()))?;
        println!("metrics written to {}", path.display());
    }
    Ok(())
}
