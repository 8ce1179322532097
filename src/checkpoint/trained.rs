//! A training checkpoint: the backend's whole state (parameters, Adam moments, batch-norm running
//! statistics) as named tensors, plus what is needed to use or resume it (the resolved config,
//! normalisation statistics, skeleton, epoch, step, early-stopping state).
//!
//! Tensor names: each parameter tensor under its layout name (`linear0.weight`, `bn0.gamma`, ...),
//! its Adam moments as `adam.m.<name>` / `adam.v.<name>`, and `bn{l}.running` (2, H).

use std::collections::BTreeMap;
use std::path::Path;

use crate::backend::Backend;
use crate::backend_select::{make_backend, BackendArgs};
use crate::checkpoint::{self, Checkpoint, NamedTensor, TrainingMeta};
use crate::config::{Config, InputStats};
use crate::data::batching::normalize::Normalizer;
use crate::error::{Error, Result};
use crate::model::MlpSpec;
use crate::skeleton::SkeletonKind;

pub const META_ADAM_T: &str = "adam_t";
pub const META_SPEC: &str = "model_spec_json";
pub const META_BEST: &str = "best_val_mpjpe";
pub const META_BEST_EPOCH: &str = "best_epoch";
pub const META_STALE: &str = "epochs_without_improvement";

/// Where training stands, saved with every checkpoint.
#[derive(Debug, Clone, PartialEq)]
pub struct Progress {
    /// Epochs completed.
    pub epochs_done: usize,
    /// Optimiser steps taken.
    pub step: u64,
    pub best_val: Option<f64>,
    pub best_epoch: Option<usize>,
    pub stale_epochs: usize,
}

impl Progress {
    /// Where a new run starts.
    pub fn start() -> Progress {
        Progress { epochs_done: 0, step: 0, best_val: None, best_epoch: None, stale_epochs: 0 }
    }

    /// Records the validation MPJPE of `epoch` (0-based), just finished; true when it is the best
    /// so far (the caller then saves the `best` checkpoint).
    pub fn record_validation(&mut self, epoch: usize, mpjpe: f64) -> bool {
        self.epochs_done = epoch + 1;
        let improved = self.best_val.is_none_or(|b| mpjpe < b);
        if improved {
            self.best_val = Some(mpjpe);
            self.best_epoch = Some(epoch);
            self.stale_epochs = 0;
        } else {
            self.stale_epochs += 1;
        }
        improved
    }

    /// Records the validation MPJPE of the network before its first epoch (a run started from a
    /// checkpoint): the one to beat, with no epoch of its own.
    pub fn record_initial(&mut self, mpjpe: f64) {
        self.best_val = Some(mpjpe);
        self.best_epoch = None;
    }

    /// Early stopping: `patience` epochs in a row without a better validation MPJPE (0 never stops).
    pub fn out_of_patience(&self, patience: usize) -> bool {
        patience > 0 && self.stale_epochs >= patience
    }
}

/// A checkpoint read back: everything needed to rebuild the network and continue.
pub struct Saved {
    pub config: Config,
    pub spec: MlpSpec,
    pub skeleton: SkeletonKind,
    pub norm: Normalizer,
    pub params: Vec<f32>,
    pub bn_state: Vec<f32>,
    pub adam: (Vec<f32>, Vec<f32>, u32),
    pub progress: Progress,
    /// Whether the file's checksum was checked ([`Checkpoint::verified`]): false for a
    /// checkpoint written before mvlift stored one, which loads unchecked.
    pub verified: bool,
}

impl Saved {
    /// The line that says a checkpoint could not be checked, when it could not.
    pub fn unverified_note(&self, path: &Path) -> Option<String> {
        (!self.verified).then(|| format!("{} has no checksum (written before mvlift stored one): loaded without checking it for damage", path.display()))
    }
}

/// Writes the backend's state and `progress` to `path` (atomically).
pub fn save(
    path: &Path,
    backend: &dyn Backend,
    cfg: &Config,
    skeleton: SkeletonKind,
    norm: &Normalizer,
    progress: &Progress,
) -> Result<()> {
    let spec = backend.spec().clone();
    let pl = spec.param_layout();
    let sl = spec.state_layout();
    let params = backend.params()?;
    let (m, v, t) = backend.adam_state()?;
    let bn = backend.bn_state()?;
    let mut tensors = Vec::new();
    for info in &pl.layout.tensors {
        let r = info.range();
        tensors.push(NamedTensor::new(info.name.clone(), &info.shape, params[r.clone()].to_vec()));
        tensors.push(NamedTensor::new(
            format!("adam.m.{}", info.name),
            &info.shape,
            m[r.clone()].to_vec(),
        ));
        tensors.push(NamedTensor::new(format!("adam.v.{}", info.name), &info.shape, v[r].to_vec()));
    }
    for info in &sl.tensors {
        tensors.push(NamedTensor::new(info.name.clone(), &info.shape, bn[info.range()].to_vec()));
    }
    let meta = TrainingMeta {
        config_toml: cfg.to_toml_string(),
        normalization_json: serde_json::to_string(norm).expect("normaliser serialises"),
        skeleton: skeleton.as_str().to_string(),
        epoch: progress.epochs_done,
        step: progress.step,
        // Batches depend on (seed, epoch) and dropout masks on (seed, step): the epoch and step
        // are the whole random state.
        rng_state: format!(
            "seed={};epoch={};step={}",
            cfg.seed, progress.epochs_done, progress.step
        ),
    };
    let mut map: BTreeMap<String, String> = meta.to_map();
    map.insert(META_ADAM_T.into(), t.to_string());
    map.insert(META_SPEC.into(), serde_json::to_string(&spec).expect("spec serialises"));
    if let Some(b) = progress.best_val {
        map.insert(META_BEST.into(), format!("{b:.17e}"));
    }
    if let Some(e) = progress.best_epoch {
        map.insert(META_BEST_EPOCH.into(), e.to_string());
    }
    map.insert(META_STALE.into(), progress.stale_epochs.to_string());
    checkpoint::save(path, &tensors, &map)
}

/// Reads a checkpoint written by [`save`]. Errors name the file and the missing or bad entry.
pub fn load(path: &Path) -> Result<Saved> {
    let ck = checkpoint::load(path)?;
    let meta = ck.training_meta()?;
    let bad = |field: &str, msg: String| Error::data(path, field, msg);
    let config = Config::from_saved_toml_str(&meta.config_toml)
        .map_err(|e| bad("config_toml", e.to_string()))?;
    let spec: MlpSpec =
        serde_json::from_str(ck.meta(META_SPEC)?).map_err(|e| bad(META_SPEC, e.to_string()))?;
    let norm: Normalizer = serde_json::from_str(&meta.normalization_json)
        .map_err(|e| bad("normalization_json", e.to_string()))?;
    let skeleton: SkeletonKind =
        serde_json::from_value(serde_json::Value::String(meta.skeleton.clone()))
            .map_err(|_| bad("skeleton", format!("unknown skeleton `{}`", meta.skeleton)))?;
    if norm.input != config.model.input_norm {
        return Err(bad(
            "normalization_json",
            format!(
                "input convention `{}` differs from the config's model.input_norm = `{}`",
                norm.input.as_str(),
                config.model.input_norm.as_str()
            ),
        ));
    }
    if norm.view != config.model.view_norm {
        return Err(bad(
            "normalization_json",
            format!(
                "view_norm `{}` differs from the config's model.view_norm = `{}`",
                norm.view.as_str(),
                config.model.view_norm.as_str()
            ),
        ));
    }
    if norm.window != config.model.window || spec.window != config.model.window {
        return Err(bad(
            "normalization_json",
            format!(
                "window {} (network {}) differs from the config's model.window = {}",
                norm.window, spec.window, config.model.window
            ),
        ));
    }
    if skeleton.joints() != spec.joints || norm.joints != spec.joints {
        return Err(bad(
            "skeleton",
            format!(
                "skeleton `{}` has {} joints but the network has {}",
                meta.skeleton,
                skeleton.joints(),
                spec.joints
            ),
        ));
    }
    let pl = spec.param_layout();
    let sl = spec.state_layout();
    let n = pl.layout.total;
    let (mut params, mut m, mut v) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    for info in &pl.layout.tensors {
        let r = info.range();
        params[r.clone()].copy_from_slice(&ck.tensor_with_shape(&info.name, &info.shape)?.data);
        m[r.clone()].copy_from_slice(
            &ck.tensor_with_shape(&format!("adam.m.{}", info.name), &info.shape)?.data,
        );
        v[r].copy_from_slice(
            &ck.tensor_with_shape(&format!("adam.v.{}", info.name), &info.shape)?.data,
        );
    }
    let mut bn = vec![0.0; sl.total];
    for info in &sl.tensors {
        bn[info.range()].copy_from_slice(&ck.tensor_with_shape(&info.name, &info.shape)?.data);
    }
    let t: u32 = ck.meta_parse(META_ADAM_T)?;
    let progress = Progress {
        epochs_done: meta.epoch,
        step: meta.step,
        best_val: opt_parse(&ck, META_BEST)?,
        best_epoch: opt_parse(&ck, META_BEST_EPOCH)?,
        stale_epochs: opt_parse(&ck, META_STALE)?.unwrap_or(0),
    };
    Ok(Saved {
        config,
        spec,
        skeleton,
        norm,
        params,
        bn_state: bn,
        adam: (m, v, t),
        progress,
        verified: ck.verified,
    })
}

fn opt_parse<T: std::str::FromStr>(ck: &Checkpoint, key: &str) -> Result<Option<T>> {
    match ck.metadata.get(key) {
        None => Ok(None),
        Some(s) => s
            .parse()
            .map(Some)
            .map_err(|_| Error::data(&ck.path, key, format!("cannot parse `{s}`"))),
    }
}

/// Puts a saved state into a backend built for the same spec.
pub fn restore(backend: &mut dyn Backend, saved: &Saved) -> Result<()> {
    if backend.spec() != &saved.spec {
        return Err(Error::Config {
            key: "model".into(),
            msg: format!(
                "the checkpoint's network {:?} differs from this backend's {:?}",
                saved.spec,
                backend.spec()
            ),
        });
    }
    put_network(backend, saved)?;
    backend.set_adam_state(&saved.adam.0, &saved.adam.1, saved.adam.2)?;
    backend.set_output_stats(&saved.norm.mu_3d, &saved.norm.sigma_3d)
}

/// Puts the checkpoint's network (parameters and batch-norm running statistics) into `backend`;
/// the optimiser state and output statistics are the caller's ([`restore`] takes the saved ones,
/// a run started from the checkpoint fresh ones).
pub fn put_network(backend: &mut dyn Backend, saved: &Saved) -> Result<()> {
    backend.set_params(&saved.params)?;
    backend.set_bn_state(&saved.bn_state)
}

/// A backend that runs the saved network: built as `choice` says (a backend or thread count not
/// given: the checkpoint's `train.backend` / `train.threads`; no adapter: any) for batches of up to `max_rows` rows, with the saved state [`restore`]d. The second value is the
/// backend's line for the user ([`make_backend`]).
pub fn open_backend(
    saved: &Saved,
    choice: &BackendArgs,
    max_rows: usize,
) -> Result<(Box<dyn Backend>, Option<String>)> {
    let kind = choice.backend.unwrap_or(saved.config.train.backend);
    let threads = choice.threads.unwrap_or(saved.config.train.threads);
    let tiles = choice.tiles(&saved.config.train.linear_tile)?;
    let (mut backend, note) = make_backend(
        kind,
        choice.adapter.as_deref(),
        threads,
        tiles,
        &saved.spec,
        max_rows,
        saved.config.seed,
    )?;
    restore(backend.as_mut(), saved)?;
    Ok((backend, note))
}

/// The normaliser of a run started from a checkpoint: `from`'s output statistics, and `from`'s
/// input statistics (`Keep`) or `fitted`'s, those of this run's training split (`Refit`).
/// `from` is the checkpoint the run started from, or, when resuming, the run's own `last`
/// checkpoint (whose statistics are the same).
pub fn normaliser(stats: InputStats, from: &Normalizer, fitted: &Normalizer) -> Result<Normalizer> {
    if from.window != fitted.window {
        return Err(Error::Config {
            key: "model.window".into(),
            msg: format!(
                "the checkpoint's network reads windows of {} frames, this run's of {}",
                from.window, fitted.window
            ),
        });
    }
    if (from.joints, from.root, from.input) != (fitted.joints, fitted.root, fitted.input) {
        return Err(Error::Config {
            key: "model.input_norm".into(),
            msg: format!(
                "the checkpoint's normaliser ({} joints, root {}, input {}) does not fit this dataset's ({} joints, root {}, input {})",
                from.joints,
                from.root,
                from.input.as_str(),
                fitted.joints,
                fitted.root,
                fitted.input.as_str()
            ),
        });
    }
    let mut out = from.clone();
    if stats == InputStats::Refit {
        out.mu_2d = fitted.mu_2d.clone();
        out.sigma_2d = fitted.sigma_2d.clone();
    }
    Ok(out)
}

/// The normaliser a run of `cfg` trains with when it starts from (or resumes with) a checkpoint
/// whose statistics are `start`, on a dataset whose training split fits `fitted`: `fitted` for a
/// run without `[train] init`, [`normaliser`] of `start` and `fitted` with one.
pub fn run_normaliser(cfg: &Config, start: &Normalizer, fitted: Normalizer) -> Result<Normalizer> {
    if cfg.train.init.is_none() {
        return Ok(fitted);
    }
    normaliser(cfg.train.init_input_stats, start, &fitted)
}
