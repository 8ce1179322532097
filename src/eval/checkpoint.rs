//! A checkpoint evaluated on one split of a dataset, against its 3D truth (or the triangulated 3D
//! where it has none, and then says so): what `mvlift eval` prints and `mvlift compare`'s
//! cross-rig table is made of.
//!
//! The checkpoint's saved config decides the dataset and the split; [`EvalRequest::data`] points
//! it elsewhere. The network's input and output statistics are always the checkpoint's.

use std::path::{Path, PathBuf};

use crate::backend_select::BackendArgs;
use crate::checkpoint::trained;
use crate::config::{Config, People, Source};
use crate::data::frame::FrameRef;
use crate::error::Error;
use crate::eval::evaluate::{evaluate, max_views, Evaluation, Reference};
use crate::files::atomic::write_atomically;
use crate::predict::lifter::Lifter;
use crate::prepare::{load_all, prepare, synth_dir, world_ups};

/// A split of the dataset (also `mvlift eval --split`, whose help lists the names alone).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SplitName {
    Train,
    Val,
    Test,
    /// Every frame of the dataset (a held-out test set such as a cross-rig one: no split).
    #[value(help = None::<&str>)]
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
            other => Err(Error::Config {
                key: "split".into(),
                msg: format!("`{other}`: expected train, val, test or all"),
            }),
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
    /// Options not given: the checkpoint's train.backend and train.threads.
    pub backend: BackendArgs,
    pub progress: bool,
    /// `None`: the checkpoint's `[data] up` (for a model that turns views).
    pub up: Option<crate::data::batching::up::UpSetting>,
    /// Take the up given even far from the way the people stand (`--trust-up`, `[data] trust_up`).
    pub trust_up: bool,
}

impl EvalRequest {
    pub fn new(checkpoint: impl Into<PathBuf>) -> Self {
        EvalRequest {
            checkpoint: checkpoint.into(),
            split: SplitName::Test,
            data: None,
            people: None,
            keypoints: None,
            backend: BackendArgs::default(),
            progress: false,
            up: None,
            trust_up: false,
        }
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

/// The checkpoint's config with `--data` applied: a dataset in a layout the loader knows (a
/// Panoptic root, or a pose2sim project or batch; `data.format` of the saved config decides or
/// detects which) sets source = panoptic, the recorded-data source; for a synthetic checkpoint, a folder already holding its
/// generated rig (`synth-<hash>`) is used as the cache folder. Anything else is an error, rather
/// than a fresh dataset generated where the user did not expect one.
fn config_for(saved: &Config, data: Option<&Path>) -> crate::Result<Config> {
    let mut cfg = saved.clone();
    let Some(dir) = data else { return Ok(cfg) };
    crate::data::formats::frame_files::check_root(dir, "--data")?;
    cfg.data.path = dir.to_path_buf();
    if crate::data::formats::layout::detect(dir, cfg.data.format).is_ok() {
        cfg.data.source = Source::Panoptic;
        return Ok(cfg);
    }
    let synth = synth_dir(&cfg);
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
        Error::EmptySplit { msg, hint: None } => Error::EmptySplit {
            msg,
            hint: Some(
                "to evaluate every frame of this dataset, whatever the split, give --split all"
                    .into(),
            ),
        },
        other => other,
    }
}

/// Loads the checkpoint, prepares its (or `--data`'s) dataset and evaluates one split.
pub fn evaluate_checkpoint(req: &EvalRequest) -> crate::Result<EvalOutcome> {
    let saved = trained::load(&req.checkpoint)?;
    let mut cfg = config_for(&saved.config, req.data.as_deref())?;
    if let Some(p) = req.people {
        cfg.data.people = p;
    }
    if let Some(k) = req.keypoints {
        cfg.data.keypoints = Some(k);
    }
    // the checkpoint's trust in its own up holds for that up, not for another one given
    cfg.data.trust_up = req.trust_up || (req.up.is_none() && cfg.data.trust_up);
    if let Some(up) = req.up {
        cfg.data.up = up;
    }
    let mut notes = Vec::new();
    if cfg.data.skeleton != saved.skeleton {
        return Err(Error::data(
            &req.checkpoint,
            "skeleton",
            format!(
                "the saved config says `{}` but the network was trained on `{}`",
                cfg.data.skeleton.as_str(),
                saved.skeleton.as_str()
            ),
        ));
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
            let expected = trained::run_normaliser(&cfg, &saved.norm, prep.norm.clone())?;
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
        Source::Synthetic => synth_dir(&cfg),
    };
    crate::prepare::check_hands(
        saved.skeleton,
        &data,
        (&dataset, "--data"),
        &format!("the network of the checkpoint {}", req.checkpoint.display()),
        "evaluate it on detections with hands, or evaluate a checkpoint trained on `body`",
    )?;
    let frames: Vec<FrameRef> = split_frames.unwrap_or_else(|| data.all_frames());
    if frames.is_empty() {
        let hint = if req.split == SplitName::All {
            ""
        } else {
            "; --split all evaluates every frame of the dataset"
        };
        return Err(Error::size(
            format!("{} split of {}", req.split.as_str(), dataset.display()),
            format!("holds no frame{hint}"),
        ));
    }
    let batch_frames = cfg.train.eval_batch_frames;
    let mut lifter =
        Lifter::from_saved(&req.checkpoint, saved, &req.backend, batch_frames * max_views(&data))?;
    notes.extend(lifter.notes.iter().cloned());
    let skeleton = lifter.saved.skeleton.skeleton();
    let norm = lifter.saved.norm.clone();
    let flags = lifter.saved.spec.visibility_input;
    let mut evaluation = evaluate(
        lifter.backend_mut(),
        &data,
        &frames,
        ups.as_deref(),
        &norm,
        &skeleton,
        flags,
        batch_frames,
        0,
        Reference::Truth,
    )?;
    // a trial shorter than the window, or a track's ends: said in one line
    notes.extend(evaluation.context.line("views"));
    // truth bodies matched to no one, in the sequences evaluated
    let evaluated: std::collections::BTreeSet<usize> = frames.iter().map(|f| f.seq).collect();
    evaluation.summary.unmatched_truth = evaluated
        .iter()
        .filter_map(|&s| report.truth_bodies_unmatched.get(&data.sequences[s].name))
        .sum();
    if evaluation.reference == Reference::Triangulated {
        notes.push(
            "this split has no 3D truth: the predictions were compared with the triangulated 3D"
                .into(),
        );
    }
    if evaluation.summary.overall.mpjpe.is_none() {
        return Err(Error::size(
            format!("{} split of {}", req.split.as_str(), dataset.display()),
            "no view had a reference joint to compare with",
        ));
    }
    Ok(EvalOutcome {
        evaluation,
        split: req.split,
        frames: frames.len(),
        backend: lifter.backend_name(),
        dataset,
        notes,
    })
}

/// Writes the summary as pretty JSON, atomically.
pub fn write_summary(path: &Path, o: &EvalOutcome) -> crate::Result<()> {
    let text = serde_json::to_string_pretty(&o.evaluation.summary)
        .map_err(|e| Error::data(path, "summary", e.to_string()))?
        + "\n";
    write_atomically(path, |w| w.write_all(text.as_bytes()).map_err(|e| Error::io(path, e)))
}
