//! Repeated timing with warm-up and a time budget, summarised by the median.

use std::time::Instant;

use serde::Serialize;

use crate::error::Result;

/// How long to measure: `warmup` untimed runs, then up to `repeats` timed runs, stopping early
/// (after at least one timed run) once `max_seconds` have passed since the first warm-up run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Budget {
    pub warmup: usize,
    pub repeats: usize,
    pub max_seconds: f64,
}

/// Milliseconds per run over the timed runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Timing {
    /// Timed runs that went into the summary (at least 1).
    pub runs: usize,
    pub median_ms: f64,
    pub min_ms: f64,
    pub max_ms: f64,
}

impl Timing {
    /// The summary of `ms` (non-empty): the median is the mean of the two middle values for an
    /// even count.
    pub fn from_ms(mut ms: Vec<f64>) -> Timing {
        assert!(!ms.is_empty(), "a timing needs at least one run");
        ms.sort_by(f64::total_cmp);
        let n = ms.len();
        let median = if n % 2 == 1 { ms[n / 2] } else { 0.5 * (ms[n / 2 - 1] + ms[n / 2]) };
        Timing { runs: n, median_ms: median, min_ms: ms[0], max_ms: ms[n - 1] }
    }

    /// Every time times `factor` (per step, of runs of several steps).
    pub fn scale(&mut self, factor: f64) {
        self.median_ms *= factor;
        self.min_ms *= factor;
        self.max_ms *= factor;
    }
}

/// Runs `f` under `budget` and times each run on the wall clock; `f` must return only when its
/// work is finished (a GPU run waits for its submission).
pub fn time_runs(budget: &Budget, mut f: impl FnMut() -> Result<()>) -> Result<Timing> {
    let start = Instant::now();
    for _ in 0..budget.warmup {
        f()?;
    }
    time_samples(budget, start, || {
        let t = Instant::now();
        f()?;
        Ok(t.elapsed().as_secs_f64() * 1e3)
    })
}

/// Collects samples (ms) from `sample` under `budget`, whose clock started at `start`; the
/// caller has done the warm-up.
pub fn time_samples(
    budget: &Budget,
    start: Instant,
    mut sample: impl FnMut() -> Result<f64>,
) -> Result<Timing> {
    let mut ms = Vec::with_capacity(budget.repeats.max(1));
    while ms.len() < budget.repeats.max(1) {
        ms.push(sample()?);
        if start.elapsed().as_secs_f64() > budget.max_seconds {
            break;
        }
    }
    Ok(Timing::from_ms(ms))
}
