//! The rules that stop a diverging run: a NaN or infinite loss term at a log step
//! ([`check_finite`]), and numbers that explode while staying finite (below). Such a run used to
//! train to `complete` with a
//! validation error of 1.5e17 mm (`lr = 1e6`); now it fails, its status saying it diverged, before
//! any checkpoint of the exploded network is written, and the last good checkpoint stays.
//!
//! A run has diverged when either
//! - its **validation MPJPE** after an epoch exceeds [`MPJPE_LIMIT_MM`] = 10 000 mm: a
//!   root-relative error of 10 m on bodies 2 m tall (predicting every joint on the root scores
//!   about 440 mm on the synthetic rig, an untrained network a few hundred) means the outputs left
//!   the scale of a person; or
//! - a logged **training loss** `L` (the optimised total: `lambda L_M + (1 - lambda) L_R` weak,
//!   `L_S` strong) exceeds [`LOSS_GROWTH_LIMIT`] = 10 000 times the run's first logged `L` (a
//!   resumed run's first too, from its `metrics.jsonl`): training only ever lowers the untrained
//!   network's loss, by far less than that factor, so a 10 000-fold rise is an explosion, not noise.
//!
//! Both bounds are far from any healthy run (the bench's validation error is about 100 mm, its
//! loss falls from the first step), so they never stop one that is merely bad; patience does that.

use std::path::Path;

use crate::error::{Error, Result};
use crate::loss_config::LossTerms;
use crate::report::{MetricRecord, Split};

use super::step_log::LogAt;

/// Validation MPJPE above which a run has diverged, mm.
pub const MPJPE_LIMIT_MM: f64 = 10_000.0;

/// Factor over the run's first logged loss above which a run has diverged.
pub const LOSS_GROWTH_LIMIT: f64 = 1e4;

/// The last good checkpoint, for the message of a run that failed.
pub fn last_good(last_checkpoint: &Path) -> String {
    if last_checkpoint.exists() {
        last_checkpoint.display().to_string()
    } else {
        "none (no epoch finished)".into()
    }
}

/// Fails when a loss term is NaN or infinite: the run diverged, and no later checkpoint may hold
/// the broken network. The message names the last good checkpoint, when there is one.
pub fn check_finite(t: &LossTerms, at: &LogAt, last_checkpoint: &Path) -> Result<()> {
    if t.l_m.is_finite() && t.l_r.is_finite() && t.l.is_finite() && t.l_s.is_finite() {
        return Ok(());
    }
    let last = last_good(last_checkpoint);
    Err(Error::Diverged {
        what: format!("training loss at epoch {}, step {}", at.epoch + 1, at.step),
        msg: format!(
            "L_M {} L_R {} L {} L_S {}: a term is not finite (try a lower optim.lr); the last good checkpoint is {last}",
            t.l_m, t.l_r, t.l, t.l_s
        ),
    })
}

/// Fails when the validation MPJPE after `epoch` (0-based) is over [`MPJPE_LIMIT_MM`].
pub fn check_validation(mpjpe: f64, epoch: usize, last_checkpoint: &Path) -> Result<()> {
    if mpjpe <= MPJPE_LIMIT_MM {
        return Ok(());
    }
    Err(Error::Diverged {
        what: format!("validation MPJPE after epoch {}", epoch + 1),
        msg: format!(
            "{mpjpe:.4e} mm is over {MPJPE_LIMIT_MM} mm, the largest error of a network that still predicts people (try a lower optim.lr); the last good checkpoint is {}",
            last_good(last_checkpoint)
        ),
    })
}

/// Fails when the loss `L` of this log step is over [`LOSS_GROWTH_LIMIT`] times the first
/// training record's in `records` (the run's metrics so far).
pub fn check_loss(
    records: &[MetricRecord],
    t: &LossTerms,
    at: &LogAt,
    last_checkpoint: &Path,
) -> Result<()> {
    let Some(first) =
        records.iter().find(|r| r.split == Split::Train).and_then(|r| r.l).filter(|&l| l > 0.0)
    else {
        return Ok(());
    };
    let l = t.l as f64;
    if l <= LOSS_GROWTH_LIMIT * first {
        return Ok(());
    }
    Err(Error::Diverged {
        what: format!("training loss at epoch {}, step {}", at.epoch + 1, at.step),
        msg: format!(
            "L = {l:.4e} is {:.3e} times the run's first logged L ({first:.4e}), over the limit of {LOSS_GROWTH_LIMIT} (try a lower optim.lr); the last good checkpoint is {}",
            l / first,
            last_good(last_checkpoint)
        ),
    })
}
