//! A run that starts from a trained checkpoint (`mvlift train --init CHECKPOINT`, `[train] init`):
//! the checkpoint's parameters, batch-norm running statistics, input normaliser and output
//! statistics, with a fresh Adam state and the run config's schedule.
//!
//! - **Network settings** ([`NETWORK_KEYS`]) are the checkpoint's: the command line fills them in
//!   from it ([`adopt_network`]); a config file that sets one to another value is an error naming
//!   the key, and so is a run config that disagrees with its checkpoint ([`check_network`]).
//! - **Normaliser** ([`trained::normaliser`]): the output statistics `mu_X`, `sigma_X` are the checkpoint's
//!   (the output layer was trained against them); the input statistics `mu`, `sigma` are kept
//!   (`[train] init_input_stats = "keep"`) or refitted on this run's training split (`"refit"`).
//! - **Record**: the run folder's `init.json` holds the checkpoint's path and sha256. A resumed run
//!   does not read the checkpoint again: its `last` checkpoint holds everything, the kept
//!   statistics included.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::backend::Backend;
use crate::config::{BnStats, Config, InputStats};
use crate::data::batching::normalize::Normalizer;
use crate::error::{Error, Result};
use crate::export::metadata::sha256_hex;

use super::run_dir::RunDir;
use crate::checkpoint::trained::{self, Saved};

/// The config keys that describe the network (its parameter layout and what its input means);
/// a run started from a checkpoint takes each from the checkpoint's saved config.
/// `model.view_norm` too: what the input means depends on how each view was turned.
pub const NETWORK_KEYS: &[&str] = &[
    "model.hidden",
    "model.blocks",
    "model.visibility_input",
    "model.input_norm",
    "model.view_norm",
    "model.window",
    "data.skeleton",
];

/// The checkpoint a run starts from, read once.
pub struct InitFrom {
    pub path: PathBuf,
    /// Lower-case hex sha256 of the checkpoint file.
    pub sha256: String,
    pub saved: Saved,
}

/// What `init.json` in the run folder says.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InitRecord {
    /// The path as given.
    pub checkpoint: PathBuf,
    /// The same path made absolute, when it could be resolved.
    pub absolute: Option<PathBuf>,
    pub sha256: String,
    /// Epochs the checkpoint had trained.
    pub epochs: usize,
    pub input_stats: InputStats,
}

/// Reads the checkpoint at `path` (hashing the bytes that were read).
pub fn load(path: &Path) -> Result<InitFrom> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let sha256 = sha256_hex(&bytes);
    let saved = trained::load(path)?;
    Ok(InitFrom { path: path.to_path_buf(), sha256, saved })
}

/// The value at a dotted key (`model.hidden`) of a config serialised as TOML.
fn value_at<'v>(table: &'v toml::Table, key: &str) -> Option<&'v toml::Value> {
    let mut parts = key.split('.');
    let mut value = table.get(parts.next()?)?;
    for p in parts {
        value = value.as_table()?.get(p)?;
    }
    Some(value)
}

fn set_at(table: &mut toml::Table, key: &str, v: toml::Value) {
    let (section, leaf) = key.rsplit_once('.').expect("network keys are dotted");
    let mut t = table;
    for p in section.split('.') {
        t = t.get_mut(p).and_then(toml::Value::as_table_mut).expect("the config has every section");
    }
    t.insert(leaf.to_string(), v);
}

fn as_table(cfg: &Config) -> toml::Table {
    match toml::Value::try_from(cfg).expect("a config serialises to TOML") {
        toml::Value::Table(t) => t,
        _ => unreachable!("a config is a table"),
    }
}

/// Puts the checkpoint's network settings into `cfg`. `given` is the user's config file as a
/// table (`None`: no file): a key it sets to another value than the checkpoint's is an error
/// naming the key; keys it leaves out come from the checkpoint.
pub fn adopt_network(cfg: &mut Config, given: Option<&toml::Table>, from: &InitFrom) -> Result<()> {
    let theirs = as_table(&from.saved.config);
    let mut ours = as_table(cfg);
    for &key in NETWORK_KEYS {
        let want = value_at(&theirs, key).expect("a saved config has every network key").clone();
        if let Some(set) = given.and_then(|g| value_at(g, key)) {
            if *set != want {
                return Err(contradiction(key, set, &want, &from.path));
            }
        }
        set_at(&mut ours, key, want);
    }
    *cfg = toml::Value::Table(ours)
        .try_into()
        .map_err(|e: toml::de::Error| Error::Config { key: "model".into(), msg: e.to_string() })?;
    Ok(())
}

/// For a run with `[train] init` (a no-op without): the checkpoint's network settings put into
/// `cfg` ([`adopt_network`]); `config_file`, the user's config, may set none to another value
/// (the error names the file and the key).
pub fn adopt_init_network(cfg: &mut Config, config_file: Option<&Path>) -> Result<()> {
    let Some(init) = cfg.train.init.clone() else { return Ok(()) };
    let from = load(&init)?;
    let given = match config_file {
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| Error::io(p, e))?;
            let table = text.parse::<toml::Table>().map_err(|e| {
                Config::in_file(p, Error::Config { key: "<toml>".into(), msg: e.to_string() })
            })?;
            Some(table)
        }
        None => None,
    };
    adopt_network(cfg, given.as_ref(), &from).map_err(|e| match config_file {
        Some(p) => Config::in_file(p, e),
        None => e,
    })
}

/// Every network setting of `cfg` must be the checkpoint's.
pub fn check_network(cfg: &Config, from: &InitFrom) -> Result<()> {
    let (theirs, ours) = (as_table(&from.saved.config), as_table(cfg));
    for &key in NETWORK_KEYS {
        let (set, want) = (value_at(&ours, key), value_at(&theirs, key));
        if let (Some(set), Some(want)) = (set, want) {
            if set != want {
                return Err(contradiction(key, set, want, &from.path));
            }
        }
    }
    Ok(())
}

fn contradiction(key: &str, set: &toml::Value, want: &toml::Value, path: &Path) -> Error {
    Error::Config {
        key: key.into(),
        msg: format!(
            "is {set} but the checkpoint {} (the --init model) has {want}: the network settings come from the checkpoint; leave the key out or set it to {want}",
            path.display()
        ),
    }
}

/// Puts the checkpoint's parameters and batch-norm statistics into a fresh backend, with a fresh
/// Adam state (zero moments, `t = 0`). The output statistics are set with the run's normaliser.
pub fn apply(backend: &mut dyn Backend, from: &InitFrom) -> Result<()> {
    let (ours, theirs) =
        (backend.spec().param_layout().layout.total, from.saved.spec.param_layout().layout.total);
    if ours != theirs || backend.spec().state_layout().total != from.saved.spec.state_layout().total
    {
        return Err(Error::Config {
            key: "model".into(),
            msg: format!(
                "the network {:?} cannot take the parameters of {} ({:?})",
                backend.spec(),
                from.path.display(),
                from.saved.spec
            ),
        });
    }
    trained::put_network(backend, &from.saved)?;
    backend.set_adam_state(&vec![0.0; ours], &vec![0.0; ours], 0)
}

/// For a new run with `[train] init`: the checkpoint, read, checked against the run's network
/// settings and recorded in the run folder. `None` for a run without `init`, and for a resumed
/// one (its `last` checkpoint holds the state).
pub fn open_for_run(cfg: &Config, run: &RunDir, resuming: bool) -> Result<Option<InitFrom>> {
    let Some(path) = cfg.train.init.as_deref().filter(|_| !resuming) else { return Ok(None) };
    let from = load(path)?;
    check_network(cfg, &from)?;
    record(run, &from, cfg.train.init_input_stats)?;
    Ok(Some(from))
}

/// The normaliser a run trains with: `fitted` (its training split's) for a run without `init`;
/// with one, [`trained::normaliser`] of the statistics it started from: those of `from` when it starts,
/// those of its `last` checkpoint (`resumed`) when it resumes.
pub fn run_normaliser(
    cfg: &Config,
    from: Option<&InitFrom>,
    resumed: Option<&Saved>,
    fitted: Normalizer,
) -> Result<Normalizer> {
    if cfg.train.init.is_none() {
        return Ok(fitted);
    }
    match from.map(|f| &f.saved.norm).or(resumed.map(|s| &s.norm)) {
        Some(start) => trained::run_normaliser(cfg, start, fitted),
        None => Err(Error::Config {
            key: "train.init".into(),
            msg: "neither the checkpoint nor a resumed state was read".into(),
        }),
    }
}

/// Sets the backend's batch norm for a run: frozen for a run with `init` and
/// `init_bn_stats = "frozen"`, as in a run from scratch otherwise. A resumed run calls it too.
pub fn set_batchnorm(cfg: &Config, backend: &mut dyn Backend) {
    backend.set_frozen_batchnorm(
        cfg.train.init.is_some() && cfg.train.init_bn_stats == BnStats::Frozen,
    );
}

/// Writes `init.json` into the run folder.
pub fn record(run: &RunDir, from: &InitFrom, stats: InputStats) -> Result<()> {
    let rec = InitRecord {
        checkpoint: from.path.clone(),
        absolute: std::fs::canonicalize(&from.path).ok(),
        sha256: from.sha256.clone(),
        epochs: from.saved.progress.epochs_done,
        input_stats: stats,
    };
    run.write_text(
        INIT_JSON,
        &(serde_json::to_string_pretty(&rec).expect("record serialises") + "\n"),
    )
}

/// The run folder's record of the checkpoint a run started from.
pub const INIT_JSON: &str = "init.json";
