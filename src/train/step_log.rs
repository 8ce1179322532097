//! One log step of training: the losses read back from the backend (the only read-back inside an
//! epoch), the `metrics.jsonl` record, the terminal line and the progress bar.

use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};

use crate::backend::AdamHyper;
use crate::loss_config::{LossTerms, Projection};
use crate::report::{MetricRecord, Split};

/// The config spelling of a projection, as `metrics.jsonl` records it.
pub fn projection_name(p: Projection) -> &'static str {
    match p {
        Projection::Orthographic => "orthographic",
        Projection::Perspective => "perspective",
    }
}

/// The steps since the last log line: their throughput is what the next line reports.
pub struct LogWindow {
    start: Instant,
    steps: u64,
    samples: usize,
}

impl LogWindow {
    /// A window that starts now.
    pub fn start() -> LogWindow {
        LogWindow { start: Instant::now(), steps: 0, samples: 0 }
    }

    pub fn add_step(&mut self, samples: usize) {
        self.steps += 1;
        self.samples += samples;
    }

    fn secs(&self) -> f64 {
        self.start.elapsed().as_secs_f64().max(1e-9)
    }
    fn ms_per_step(&self) -> f64 {
        1e3 * self.secs() / self.steps.max(1) as f64
    }
    fn samples_per_s(&self) -> f64 {
        self.samples as f64 / self.secs()
    }
}

/// Where a log line is taken: the epoch (0-based), the optimiser step, the hyper-parameters in use.
pub struct LogAt<'a> {
    pub epoch: usize,
    pub step: u64,
    pub hp: &'a AdamHyper,
    pub projection: Projection,
    /// Seconds since this process started training (a resumed run counts from its resume).
    pub elapsed_s: f64,
}

/// The `metrics.jsonl` record of a log step.
pub fn train_record(t: &LossTerms, at: &LogAt, window: &LogWindow) -> MetricRecord {
    MetricRecord {
        epoch: at.epoch,
        step: at.step,
        split: Split::Train,
        l_m: Some(t.l_m as f64),
        l_r: Some(t.l_r as f64),
        l: Some(t.l as f64),
        l_s: Some(t.l_s as f64),
        lr: Some(at.hp.lr as f64),
        samples_per_s: Some(window.samples_per_s()),
        ms_per_step: Some(window.ms_per_step()),
        projection: Some(projection_name(at.projection).into()),
        elapsed_s: Some(at.elapsed_s),
        ..MetricRecord::default()
    }
}

/// The fixed-width terminal line of a log step.
pub fn train_line(t: &LossTerms, at: &LogAt, window: &LogWindow) -> String {
    format!(
        "epoch {:>3} step {:>7} | L {:>9.3} L_M {:>9.3} L_R {:>9.3} L_S {:>9.3} | lr {:.2e} | {:>7.1} ms/step {:>8.0} samples/s",
        at.epoch + 1,
        at.step,
        t.l,
        t.l_m,
        t.l_r,
        t.l_s,
        at.hp.lr,
        window.ms_per_step(),
        window.samples_per_s()
    )
}

/// The bar's short message after a log step.
pub fn bar_message(t: &LossTerms, window: &LogWindow) -> String {
    format!("L {:.3} | {:.0} samples/s", t.l, window.samples_per_s())
}

/// A progress bar over the `batches` of epoch `epoch` (0-based).
pub fn epoch_bar(epoch: usize, batches: usize) -> ProgressBar {
    let b = ProgressBar::new(batches as u64);
    b.set_style(
        ProgressStyle::with_template("epoch {prefix:>3} [{bar:30}] {pos}/{len} {msg}")
            .expect("template is valid")
            .progress_chars("=> "),
    );
    b.set_prefix(format!("{}", epoch + 1));
    b
}
