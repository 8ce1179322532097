//! `mvlift compare`: trains the weakly- and the strongly-supervised model with the same
//! architecture and hyper-parameters and writes the paper's Table 2 (mean error, weak vs strong)
//! and Table 3 (per joint) side by side.

use std::path::PathBuf;

use anyhow::{Context as _, Result};

use crate::commands::backend_args::BackendArgs;
use crate::config::Config;
use crate::loss_config::Supervision;
use crate::report::{write_report, Plotter, ReportInput, RunResult};
use crate::train::{table2_rows, train, TrainOptions, TrainOutcome};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Config file; its loss.supervision is ignored (both are trained).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Overrides of the config's train.backend, adapter and threads.
    #[command(flatten)]
    pub backend: BackendArgs,
    /// Folder for the two runs (weak/, strong/) and the combined report/ (default runs/compare-<time>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Only log lines, no progress bars.
    #[arg(long)]
    pub quiet: bool,
}

/// Trains both models and writes `out/report/`; returns (weak, strong).
pub fn compare(cfg: &Config, out: &std::path::Path, bars: bool) -> crate::Result<(TrainOutcome, TrainOutcome)> {
    let mut outcomes = Vec::new();
    for sup in [Supervision::Weak, Supervision::Strong] {
        let mut c = cfg.clone();
        c.loss.supervision = sup;
        let opts = TrainOptions { out: out.join(sup.name()), resume: false, progress: true, bars, stop_after_steps: None };
        outcomes.push(train(&c, &opts)?);
    }
    let strong = outcomes.pop().expect("two runs");
    let weak = outcomes.pop().expect("two runs");
    let result = |label: &str, sup, o: &TrainOutcome| RunResult { label: label.into(), supervision: sup, summary: o.test.summary.clone(), best_epoch: o.best_epoch, selected_on: o.selected_on };
    let input = ReportInput {
        title: format!("mvlift: weakly- vs strongly-supervised ({})", cfg.data.skeleton.as_str()),
        table2_rows: table2_rows(cfg),
        runs: vec![result("Strongly-supervised", Supervision::Strong, &strong), result("Weakly-supervised", Supervision::Weak, &weak)],
        curves: vec![("Strongly-supervised".into(), strong.records.clone()), ("Weakly-supervised".into(), weak.records.clone())],
        frames: weak.test.samples.clone(),
        bones: cfg.data.skeleton.skeleton().bones,
    };
    write_report(out.join("report"), &input, &Plotter::new())?;
    Ok((weak, strong))
}

pub fn run(args: Args) -> Result<()> {
    let cfg = crate::commands::train::load_config(args.config.as_ref(), None, &args.backend)?;
    let out = args.out.clone().unwrap_or_else(|| crate::commands::train::default_run_dir("compare"));
    if out.join("report").join("results.md").exists() {
        anyhow::bail!("{} already holds a comparison; choose another --out", out.display());
    }
    let (weak, strong) = crate::threads::install(cfg.train.threads, || compare(&cfg, &out, !args.quiet)).and_then(|r| r).with_context(|| format!("comparing into {}", out.display()))?;
    println!();
    println!("Table 2: mean per-joint error on the test split (mm)");
    println!("  {:<16} {:>12} {:>12} {:>10}", "", "strong", "weak", "weak/strong");
    let f = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.2}"));
    for (label, joints) in table2_rows(&cfg) {
        let (w, s) = (weak.test.summary.overall.group_mpjpe(&joints), strong.test.summary.overall.group_mpjpe(&joints));
        let ratio = match (w, s) {
            (Some(w), Some(s)) if s > 0.0 => format!("{:.3}", w / s),
            _ => "-".into(),
        };
        println!("  {:<16} {:>12} {:>12} {:>10}", label, f(s), f(w), ratio);
    }
    println!("  {:<16} {:>12} {:>12}", "P-MPJPE", f(strong.test.summary.overall.p_mpjpe), f(weak.test.summary.overall.p_mpjpe));
    println!("Table 3: per joint (mm)");
    for ((name, s), (_, w)) in strong.test.summary.per_joint_table().into_iter().zip(weak.test.summary.per_joint_table()) {
        println!("  {:<16} {:>12} {:>12}", name, f(s), f(w));
    }
    println!("report: {}", out.join("report/results.md").display());
    Ok(())
}
