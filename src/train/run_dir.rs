//! A run folder: `config.toml`, `metrics.jsonl`, `checkpoints/{best,last}.safetensors`,
//! `report/`, and `status.json`, which says whether the run is `running`, `complete` or `failed`
//! (and why), so a folder is never taken for a finished run when it is not.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::checkpoint::write_atomically;
use crate::error::{Error, Result};
use crate::report::MetricRecord;

/// Where a run stands, as `status.json` says it (`"running"`, `"complete"`, `"failed"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RunStatus {
    Running,
    Complete,
    Failed,
}

/// The content of `status.json`. The JSON key stays `state`, as in runs written before.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct StatusFile {
    #[serde(rename = "state")]
    pub status: RunStatus,
    pub message: String,
    pub epochs_done: usize,
    pub step: u64,
}

pub struct RunDir {
    pub root: PathBuf,
}

impl RunDir {
    /// Opens `root` for a new run: it must not hold a run already (a finished run is never
    /// overwritten; use another folder or `--resume`).
    pub fn create(root: &Path) -> Result<RunDir> {
        if root.join("status.json").exists() || root.join("checkpoints").exists() {
            return Err(Error::Config {
                key: "--out".into(),
                msg: format!("{} already holds a run; choose another folder, or continue it with --resume {}", root.display(), root.display()),
            });
        }
        let dir = RunDir { root: root.to_path_buf() };
        for d in [dir.root.clone(), dir.checkpoints(), dir.report()] {
            std::fs::create_dir_all(&d).map_err(|e| Error::io(&d, e))?;
        }
        Ok(dir)
    }

    /// Opens an existing run to resume it.
    pub fn open(root: &Path) -> Result<RunDir> {
        let dir = RunDir { root: root.to_path_buf() };
        if !dir.last().exists() {
            return Err(Error::data(dir.last(), "checkpoint", "no checkpoint to resume from (the run stopped before its first epoch ended)"));
        }
        Ok(dir)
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

    pub fn set_status(&self, status: RunStatus, message: &str, epochs_done: usize, step: u64) -> Result<()> {
        let s = StatusFile { status, message: message.into(), epochs_done, step };
        self.write_text("status.json", &(serde_json::to_string_pretty(&s).expect("status serialises") + "\n"))
    }

    /// Keeps the metrics of the epochs a resumed run starts after (drops those of the epoch that
    /// was interrupted, which the resumed run repeats).
    pub fn truncate_metrics(&self, epochs_done: usize) -> Result<Vec<MetricRecord>> {
        let path = self.metrics();
        if !path.exists() {
            return Ok(Vec::new());
        }
        let kept: Vec<MetricRecord> = crate::report::read_metrics_jsonl(&path)?.into_iter().filter(|r| r.epoch < epochs_done).collect();
        let text: String = kept.iter().map(|r| r.to_json_line() + "\n").collect();
        write_atomically(&path, |w| w.write_all(text.as_bytes()).map_err(|e| Error::io(&path, e)))?;
        Ok(kept)
    }
}
