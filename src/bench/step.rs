//! Whole training steps per second on either backend: the weak step (forward, geometry,
//! `L_M + L_R`, backward, Adam) and the strong step (`L_S`), on one synthetic batch.

use serde::Serialize;

use crate::backend::{AdamHyper, Backend};
use crate::bench::timing::{time_runs, Budget, Timing};
use crate::data::batching::batch::Batch;
use crate::error::Result;
use crate::loss_config::{LossConfig, Supervision};

/// One kind of step on one backend.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StepReport {
    /// `cpu` or `gpu (<adapter>)`.
    pub backend: String,
    /// `weak` or `strong`.
    pub supervision: String,
    pub samples_per_step: usize,
    pub timing: Timing,
    /// 1000 / median ms.
    pub steps_per_s: f64,
    /// samples_per_step * steps_per_s.
    pub samples_per_s: f64,
}

/// Times `train_step` of `supervision` on `backend`; `sync` blocks until the backend's queued
/// work is done (a no-op on the CPU), so each run is one whole step.
pub fn time_step<B: Backend>(
    backend: &mut B,
    sync: &dyn Fn(&B) -> Result<()>,
    batch: &Batch,
    supervision: Supervision,
    budget: &Budget,
) -> Result<StepReport> {
    time_steps(backend, sync, batch, supervision, budget, 1)
}

/// [`time_step`] over runs of `steps` steps each, `sync` once at the end of a run: the time of
/// a step when the backend may submit several together. The report is per step.
pub fn time_steps<B: Backend>(
    backend: &mut B,
    sync: &dyn Fn(&B) -> Result<()>,
    batch: &Batch,
    supervision: Supervision,
    budget: &Budget,
    steps: usize,
) -> Result<StepReport> {
    let loss = LossConfig { supervision, ..LossConfig::paper() };
    let hp = AdamHyper::default();
    let mut step = 0u32;
    let mut timing = time_runs(budget, || {
        for _ in 0..steps.max(1) {
            backend.train_step(batch, &loss, &hp, 1, step)?;
            step += 1;
        }
        sync(backend)
    })?;
    timing.scale(1.0 / steps.max(1) as f64);
    // A step that produced non-finite losses would be timing the wrong work.
    let terms = backend.last_losses()?;
    if !terms.l.is_finite() || !terms.l_s.is_finite() {
        return Err(crate::error::Error::NonFinite {
            what: "benchmark loss".into(),
            msg: format!("{terms:?}"),
        });
    }
    let steps_per_s = 1e3 / timing.median_ms;
    Ok(StepReport {
        backend: backend.name(),
        supervision: supervision.name().into(),
        samples_per_step: batch.samples(),
        timing,
        steps_per_s,
        samples_per_s: steps_per_s * batch.samples() as f64,
    })
}
