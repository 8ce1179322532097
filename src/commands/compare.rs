//! `mvlift compare`: trains the weakly- and the strongly-supervised model with the same
//! architecture and hyper-parameters and writes the paper's Table 2 (mean error, weak vs strong)
//! and Table 3 (per joint) side by side; with `[data] cross_rig`, also the "Cross-rig" table:
//! both models on held-out test sets filmed by other synthetic rigs ([`crate::train::compare`]).

use std::path::PathBuf;

use anyhow::{Context as _, Result};

use crate::backend_select::BackendArgs;
use crate::files::outputs::claim_folder;
use crate::loss_config::Supervision;
use crate::report::cross_rig::ratio;
use crate::train::compare::{compare, label, train_and_report, Comparison};
use crate::train::table2_rows;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Config file; its loss.supervision is ignored (both are trained).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Overrides of the config's train.backend, adapter and threads.
    #[command(flatten)]
    pub backend: BackendArgs,
    /// The detector's keypoint set (overrides the config's data.keypoints).
    #[arg(long, value_enum)]
    pub keypoints: Option<crate::keypoint_sets::KeypointSet>,
    /// Folder for the two runs (weak/, strong/) and the combined report/ (default
    /// runs/compare-<time>); new or empty.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replace an earlier comparison in --out (one holding its mvlift-output.json; any other
    /// folder is never deleted).
    #[arg(long)]
    pub force: bool,
    /// Only log lines, no progress bars.
    #[arg(long)]
    pub quiet: bool,
    /// Train only this model (its column alone in the report and the Cross-rig table): for
    /// sweeps that need one of the two, in half the time.
    #[arg(long, value_enum)]
    pub only: Option<Supervision>,
}

pub fn run(args: Args) -> Result<()> {
    let mut cfg = crate::commands::train::load_config_with(
        args.config.as_ref(),
        None,
        &args.backend,
        |cfg| {
            if let Some(k) = args.keypoints {
                cfg.data.keypoints = Some(k);
            }
        },
    )?;
    crate::commands::train::adopt_init(&mut cfg, args.config.as_deref())?;
    crate::interrupt::install().context("installing the Ctrl-C / SIGTERM handler")?;
    let out =
        args.out.clone().unwrap_or_else(|| crate::train::run_dir::RunDir::default_path("compare"));
    let mut inputs = crate::train::run_dir::run_inputs(&cfg);
    inputs.extend(crate::files::outputs::inputs(&[("--config", args.config.as_deref())]));
    let _lock = claim_folder("--out", &out, args.force, &inputs, "compare")?;
    if let Some(sup) = args.only {
        let (outcomes, cross_rig) = crate::threads::install(cfg.train.threads, || {
            train_and_report(&cfg, &out, !args.quiet, &[sup])
        })
        .and_then(|r| r)
        .with_context(|| format!("training into {}", out.display()))?;
        let f = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.2}"));
        println!();
        let m = &outcomes[0].test.summary;
        println!(
            "{}: test MPJPE {} mm, velocity {} mm/frame, acceleration {} mm/frame^2; fused MPJPE {} mm, acceleration {}",
            label(sup),
            f(m.overall.mpjpe),
            f(m.overall.velocity_error),
            f(m.overall.acceleration_error),
            f(m.fused.as_ref().and_then(|x| x.mpjpe)),
            f(m.fused.as_ref().and_then(|x| x.acceleration_error))
        );
        for r in &cross_rig {
            println!(
                "  {:<24} {:>12} {:>8}",
                r.rig,
                f(r.metrics[0].mpjpe),
                ratio(r.metrics[0].mpjpe, cross_rig[0].metrics[0].mpjpe)
            );
        }
        println!("report: {}", out.join("report/results.md").display());
        return Ok(());
    }
    let Comparison { weak, strong, cross_rig } =
        crate::threads::install(cfg.train.threads, || compare(&cfg, &out, !args.quiet))
            .and_then(|r| r)
            .with_context(|| format!("comparing into {}", out.display()))?;
    println!();
    println!("Table 2: mean per-joint error on the test split (mm)");
    println!("  {:<16} {:>12} {:>12} {:>10}", "", "strong", "weak", "weak/strong");
    let f = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.2}"));
    for (label, joints) in table2_rows(&cfg) {
        let (w, s) = (
            weak.test.summary.overall.group_mpjpe(&joints),
            strong.test.summary.overall.group_mpjpe(&joints),
        );
        println!("  {:<16} {:>12} {:>12} {:>10}", label, f(s), f(w), ratio(w, s));
    }
    let (s, w) = (&strong.test.summary, &weak.test.summary);
    let fused = |m: &crate::eval::EvalSummary, get: fn(&crate::eval::Metrics) -> Option<f64>| {
        m.fused.as_ref().and_then(get)
    };
    let rows: [(&str, Option<f64>, Option<f64>); 6] = [
        ("P-MPJPE", s.overall.p_mpjpe, w.overall.p_mpjpe),
        ("velocity /frame", s.overall.velocity_error, w.overall.velocity_error),
        ("accel. /frame^2", s.overall.acceleration_error, w.overall.acceleration_error),
        ("fused MPJPE", fused(s, |m| m.mpjpe), fused(w, |m| m.mpjpe)),
        ("fused velocity", fused(s, |m| m.velocity_error), fused(w, |m| m.velocity_error)),
        ("fused accel.", fused(s, |m| m.acceleration_error), fused(w, |m| m.acceleration_error)),
    ];
    for (name, sv, wv) in rows {
        println!("  {:<16} {:>12} {:>12} {:>10}", name, f(sv), f(wv), ratio(wv, sv));
    }
    println!("Table 3: per joint (mm)");
    for ((name, s), (_, w)) in
        strong.test.summary.per_joint_table().into_iter().zip(weak.test.summary.per_joint_table())
    {
        println!("  {:<16} {:>12} {:>12}", name, f(s), f(w));
    }
    if let Some(in_rig) = cross_rig.first() {
        println!("Cross-rig: MPJPE (mm) on each rig's held-out test set, x in-rig");
        println!("  {:<24} {:>12} {:>8} {:>12} {:>8}", "", "strong", "x", "weak", "x");
        for r in &cross_rig {
            let x = |i: usize| ratio(r.metrics[i].mpjpe, in_rig.metrics[i].mpjpe);
            println!(
                "  {:<24} {:>12} {:>8} {:>12} {:>8}",
                r.rig,
                f(r.metrics[0].mpjpe),
                x(0),
                f(r.metrics[1].mpjpe),
                x(1)
            );
        }
    }
    println!("report: {}", out.join("report/results.md").display());
    Ok(())
}
