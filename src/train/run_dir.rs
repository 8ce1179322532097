//! A run folder: `config.toml`, `metrics.jsonl`, `checkpoints/{best,last}.safetensors`,
//! `report/`, and `status.json`, which says whether the run is `running`, `complete`, `failed` or
//! `interrupted` (and why, with the epochs and steps done), so a folder is never taken for a
//! finished run when it is not.
//!
//! A process training in a folder holds its lock ([`LOCK_FILE`], an OS lock released when the
//! process ends, however it ends), so a second `mvlift train --out` or `--resume` on the same
//! folder is refused while the first runs, and two runs can never write one folder.

use std::cell::Cell;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::files::atomic::write_atomically;
use crate::files::lock::{self, FileLock, LOCK_FILE};
use crate::files::outputs::{self, Folder, Input};
use crate::report::MetricRecord;

/// The file that makes a folder a run folder.
pub const STATUS_FILE: &str = "status.json";

/// Where a run stands, as `status.json` says it (`"running"`, `"complete"`, `"failed"`,
/// `"interrupted"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RunStatus {
    Running,
    Complete,
    Failed,
    /// Stopped by Ctrl-C or SIGTERM between two steps; `--resume` continues it.
    Interrupted,
}

/// The content of `status.json`. The JSON key stays `state`, as in runs written before.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct StatusFile {
    /// `"train"`: what makes the folder provably a run of `mvlift train`, which `--force` may
    /// replace (a status.json of anything else is not); empty in runs written before.
    #[serde(default)]
    pub command: String,
    #[serde(rename = "state")]
    pub status: RunStatus,
    pub message: String,
    pub epochs_done: usize,
    pub step: u64,
}

impl StatusFile {
    /// The status file of the run in `root`, if it has a readable one.
    pub fn read(root: &Path) -> Option<StatusFile> {
        serde_json::from_str(&std::fs::read_to_string(root.join(STATUS_FILE)).ok()?).ok()
    }
}

pub struct RunDir {
    pub root: PathBuf,
    /// Held while this process trains here; `None` for [`RunDir::at`] (paths only).
    _lock: Option<FileLock>,
    /// The epochs done and steps taken that the last status written said: a status written on
    /// failure repeats them (a failed resume, a full disk), never resets them to 0.
    progress: Cell<(usize, u64)>,
}

/// The paths a run of `cfg` reads, each with the key that names it (and the flag that sets it):
/// the dataset, the mixed dataset, the checkpoint it starts from. No run folder may lie inside
/// them or hold them ([`outputs`]).
pub fn run_inputs(cfg: &crate::config::Config) -> Vec<Input<'_>> {
    outputs::inputs(&[
        ("data.path (--data)", Some(cfg.data.path.as_path())),
        ("data.mix.path (--mix)", cfg.data.mix.path.as_deref()),
        ("train.init (--init)", cfg.train.init.as_deref()),
    ])
}

/// `Ok` for a missing or empty folder; the error for a run (how to continue or replace it) or
/// for anything else in the folder.
fn fresh_or_refused(root: &Path, inputs: &[Input]) -> Result<()> {
    let is_run = || outputs::is_output_of(root, "train", STATUS_FILE);
    let a_run = || {
        Error::refused(root, "--out", format!("already holds a run; choose another folder, continue it with --resume {}, or replace it with --force", root.display()))
    };
    if is_run() {
        return Err(a_run());
    }
    if let Some(e) = legacy_run(root) {
        return Err(e);
    }
    // Asked again on a refusal: a run starting in the folder meanwhile (another process, between
    // the check above and the listing) has made it a run, which is what the refusal should say.
    // A run that has just taken the folder's lock, and not yet renamed its first status into
    // place, is said to be one too.
    outputs::check_folder("--out", root, false, inputs, "train", STATUS_FILE).map(|_| ()).map_err(
        |e| {
            if is_run() {
                a_run()
            } else {
                held_by_another(root).unwrap_or(e)
            }
        },
    )
}

/// The error for a run written before mvlift named the command in its status: mvlift's, so it
/// resumes, but not provably enough for `--force` to delete it.
fn legacy_run(root: &Path) -> Option<Error> {
    StatusFile::read(root).filter(|s| s.command.is_empty()).map(|_| {
        Error::refused(root, "--out", format!("holds a run written before mvlift named the command in its {STATUS_FILE}: continue it with --resume {}, or move it away yourself (--force replaces only a folder whose marker says it is a run of `mvlift train`)", root.display()))
    })
}

/// The "in use" error of `root` when another process holds its lock (nothing is created).
fn held_by_another(root: &Path) -> Option<Error> {
    let path = root.join(LOCK_FILE);
    match path.is_file().then(|| lock::try_lock(&path)) {
        Some(Ok(None)) => Some(in_use(root, "--out", &path)),
        _ => None,
    }
}

fn in_use(root: &Path, flag: &str, path: &Path) -> Error {
    Error::refused(root, flag, format!("is in use: {} is training in it (it holds {}); wait for it to end, or choose another folder", lock::holder(path), path.display()))
}

/// Takes the lock of the run folder `root`, or says who holds it.
fn lock_run(root: &Path, flag: &str) -> Result<FileLock> {
    let path = root.join(LOCK_FILE);
    lock::try_lock(&path)?.ok_or_else(|| in_use(root, flag, &path))
}

impl RunDir {
    /// Opens `root` for a new run: a new or empty folder (a finished run is never overwritten;
    /// use another folder, `--resume`, or `mvlift train --force`, which empties a run folder with
    /// [`RunDir::replace`] first). `inputs` (the dataset) may not lie inside it.
    pub fn create(root: &Path, inputs: &[Input]) -> Result<RunDir> {
        if root.exists() && !root.is_dir() {
            return Err(Error::refused(root, "--out", "is a file, not a folder: the run folder must be a new or empty folder (e.g. runs/NAME)"));
        }
        // once before taking the lock, so that a refused folder is left untouched (no lock file
        // in it), and again under the lock, which settles a race with another process
        fresh_or_refused(root, inputs)?;
        std::fs::create_dir_all(root).map_err(|e| Error::io(root, e))?;
        let lock = lock_run(root, "--out")?;
        fresh_or_refused(root, inputs)?;
        let dir =
            RunDir { root: root.to_path_buf(), _lock: Some(lock), progress: Cell::new((0, 0)) };
        // at once: from here on the folder is provably a run (another process is told so)
        dir.set_status(RunStatus::Running, "starting", 0, 0)?;
        for d in [dir.checkpoints(), dir.report()] {
            std::fs::create_dir_all(&d).map_err(|e| Error::io(&d, e))?;
        }
        Ok(dir)
    }

    /// What `--force` does to an existing run folder before [`RunDir::create`]: under its lock,
    /// empties it when it is a run (any other non-empty folder is refused and left alone, and so
    /// is one holding one of `inputs`). A missing or empty folder is left as it is.
    pub fn replace(root: &Path, inputs: &[Input]) -> Result<()> {
        outputs::check_folder_inputs("--out", root, inputs)?;
        if let Some(e) = legacy_run(root) {
            return Err(e);
        }
        if !root.is_dir()
            || outputs::check_folder("--out", root, true, inputs, "train", STATUS_FILE)?
                == Folder::Fresh
        {
            return Ok(());
        }
        let _lock = lock_run(root, "--out")?;
        if outputs::check_folder("--out", root, true, inputs, "train", STATUS_FILE)?
            == Folder::Replace
        {
            outputs::empty_folder(root)?;
        }
        Ok(())
    }

    /// A fresh run folder's path when none is given: `runs/<tag>-<seconds since 1970>`.
    pub fn default_path(tag: &str) -> PathBuf {
        let secs = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0);
        PathBuf::from("runs").join(format!("{tag}-{secs}"))
    }

    /// Opens an existing run to resume it; the status it had is what a failure reports.
    pub fn open(root: &Path) -> Result<RunDir> {
        if !root.is_dir() {
            return Err(Error::data(
                root,
                "--resume",
                "is not a folder: --resume takes a run folder written by `mvlift train`",
            ));
        }
        if !root.join(STATUS_FILE).exists() {
            return Err(Error::data(root, "--resume", format!("is not a run folder (no {STATUS_FILE}): nothing to resume; --resume takes a folder written by `mvlift train`")));
        }
        // a run's status, of today or of a run written before it named the command; anything
        // else (a web app's status.json) is not a run to write into
        if StatusFile::read(root).is_none() {
            return Err(Error::data(root, "--resume", format!("is not a run folder (its {STATUS_FILE} is not a run's status): nothing to resume; --resume takes a folder written by `mvlift train`")));
        }
        let lock = lock_run(root, "--resume")?;
        let known = StatusFile::read(root).map_or((0, 0), |s| (s.epochs_done, s.step));
        let dir =
            RunDir { root: root.to_path_buf(), _lock: Some(lock), progress: Cell::new(known) };
        if !dir.last().exists() {
            return Err(Error::data(
                dir.last(),
                "checkpoint",
                "no checkpoint to resume from (the run stopped before its first epoch ended)",
            ));
        }
        Ok(dir)
    }

    /// The paths of the run folder `root`, without taking its lock (to read a finished run).
    pub fn at(root: &Path) -> RunDir {
        RunDir { root: root.to_path_buf(), _lock: None, progress: Cell::new((0, 0)) }
    }

    pub fn checkpoints(&self) -> PathBuf {
        self.root.join("checkpoints")
    }
    pub fn best(&self) -> PathBuf {
        self.checkpoints().join("best.safetensors")
    }
    pub fn last(&self) -> PathBuf {
        self.checkpoints().join("last.safetensors")
    }
    pub fn report(&self) -> PathBuf {
        self.root.join("report")
    }
    pub fn metrics(&self) -> PathBuf {
        self.root.join("metrics.jsonl")
    }

    pub fn write_text(&self, name: &str, text: &str) -> Result<()> {
        let path = self.root.join(name);
        write_atomically(&path, |w| w.write_all(text.as_bytes()).map_err(|e| Error::io(&path, e)))
    }

    pub fn set_status(
        &self,
        status: RunStatus,
        message: &str,
        epochs_done: usize,
        step: u64,
    ) -> Result<()> {
        self.progress.set((epochs_done, step));
        let s = StatusFile {
            command: "train".into(),
            status,
            message: message.into(),
            epochs_done,
            step,
        };
        self.write_text(
            STATUS_FILE,
            &(serde_json::to_string_pretty(&s).expect("status serialises") + "\n"),
        )
    }

    /// Counts the optimiser steps taken so far (nothing is written): a status written on failure
    /// says how many, not the count at the start of the epoch (a diverged run said step 0).
    pub fn note_step(&self, step: u64) {
        let (epochs_done, _) = self.progress.get();
        self.progress.set((epochs_done, step));
    }

    /// [`RunDir::set_status`] with the epochs the last status said and the steps taken (a run
    /// that fails or is interrupted keeps the count of what it did).
    pub fn set_final_status(&self, status: RunStatus, message: &str) -> Result<()> {
        let (epochs_done, step) = self.progress.get();
        self.set_status(status, message, epochs_done, step)
    }

    /// Keeps the metrics of the epochs a resumed run starts after (drops those of the epoch that
    /// was interrupted, which the resumed run repeats).
    pub fn truncate_metrics(&self, epochs_done: usize) -> Result<Vec<MetricRecord>> {
        let path = self.metrics();
        if !path.exists() {
            return Ok(Vec::new());
        }
        let kept: Vec<MetricRecord> = crate::report::read_metrics_jsonl(&path)?
            .into_iter()
            .filter(|r| r.epoch < epochs_done)
            .collect();
        let text: String = kept.iter().map(|r| r.to_json_line() + "\n").collect();
        write_atomically(&path, |w| w.write_all(text.as_bytes()).map_err(|e| Error::io(&path, e)))?;
        Ok(kept)
    }
}
