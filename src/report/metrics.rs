//! `MetricRecord`: one line of a run's `metrics.jsonl`, written by the trainer at every log step
//! (split `train`) and after every evaluation (split `val` / `test`), and read back for plots.

use std::io::Write;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Which data a record describes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Split {
    #[default]
    Train,
    Val,
    Test,
}

/// One `metrics.jsonl` line. Loss terms are the means over the steps since the previous train
/// record (train) or over the evaluated set (val / test); a field that does not apply is absent
/// (`None`, left out of the JSON), e.g. `l_s` in a weak run. Unknown fields are ignored when
/// reading, so a newer trainer's files stay readable.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MetricRecord {
    /// 0-based epoch.
    pub epoch: usize,
    /// Optimiser steps taken so far over the whole run.
    pub step: u64,
    pub split: Split,
    /// Multi-view consistency `L_M` (Huber), in the run's `[loss] length_unit` (mm by default).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub l_m: Option<f64>,
    /// Re-projection `L_R`, px (Huber).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub l_r: Option<f64>,
    /// Weak total `L = lambda L_M + (1 - lambda) L_R`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub l: Option<f64>,
    /// Strong baseline `L_S` (Huber), in the run's `[loss] length_unit` (mm by default).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub l_s: Option<f64>,
    /// MPJPE of the evaluated split (val: the early-stopping criterion), mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub val_mpjpe: Option<f64>,
    /// P-MPJPE of the evaluated split, mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub val_p_mpjpe: Option<f64>,
    /// Learning rate in force.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lr: Option<f64>,
    /// Training throughput, single-view samples per second.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub samples_per_s: Option<f64>,
    /// Mean wall time of a training step, ms.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ms_per_step: Option<f64>,
    /// `"orthographic"` or `"perspective"`: the projection `L_R` used.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub projection: Option<String>,
    /// Seconds since the run started.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub elapsed_s: Option<f64>,
}

impl MetricRecord {
    /// The record as one JSON line, without the newline.
    pub fn to_json_line(&self) -> String {
        // A struct of numbers, strings and options always serialises.
        serde_json::to_string(self).expect("metric record serialises")
    }

    /// Appends the record to `metrics.jsonl` (one JSON object a line). Non-finite numbers are
    /// written as `null` by serde_json, so a diverged step still leaves a readable file.
    pub fn append_to(&self, path: impl AsRef<Path>) -> Result<()> {
        let path = path.as_ref();
        let mut f = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .map_err(|e| Error::io(path, e))?;
        crate::files::faults::check(path).map_err(|e| Error::io(path, e))?;
        writeln!(f, "{}", self.to_json_line()).map_err(|e| Error::io(path, e))
    }
}

/// Reads a `metrics.jsonl`; blank lines are skipped, a bad line is an error naming its number.
pub fn read_metrics_jsonl(path: impl AsRef<Path>) -> Result<Vec<MetricRecord>> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let rec = serde_json::from_str(line).map_err(|e| {
            Error::data(path, format!("line {}", i + 1), format!("not a metric record: {e}"))
        })?;
        out.push(rec);
    }
    Ok(out)
}

/// A curve point: x in epochs (train records spread evenly inside their epoch, evaluations at the
/// epoch's end), y the value.
pub type Point = (f64, f64);

/// The training curve of one loss term: `term(record)` of each train record, at
/// `epoch + (i + 1) / n` for the i-th of the epoch's n records. Non-finite values are left out.
pub fn train_curve(
    records: &[MetricRecord],
    term: impl Fn(&MetricRecord) -> Option<f64>,
) -> Vec<Point> {
    let train: Vec<&MetricRecord> = records.iter().filter(|r| r.split == Split::Train).collect();
    let mut per_epoch = std::collections::BTreeMap::<usize, usize>::new();
    for r in &train {
        *per_epoch.entry(r.epoch).or_default() += 1;
    }
    let mut seen = std::collections::BTreeMap::<usize, usize>::new();
    let mut out = Vec::new();
    for r in train {
        let rank = seen.entry(r.epoch).or_default();
        *rank += 1;
        if let Some(v) = term(r).filter(|v| v.is_finite()) {
            out.push((r.epoch as f64 + *rank as f64 / per_epoch[&r.epoch] as f64, v));
        }
    }
    out
}

/// Validation MPJPE per epoch, at `epoch + 1` (the end of the epoch it was measured after).
pub fn val_curve(records: &[MetricRecord]) -> Vec<Point> {
    records
        .iter()
        .filter(|r| r.split == Split::Val)
        .filter_map(|r| r.val_mpjpe.filter(|v| v.is_finite()).map(|v| (r.epoch as f64 + 1.0, v)))
        .collect()
}
