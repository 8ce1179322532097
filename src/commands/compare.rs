//! `mvlift compare`: trains the weakly- and the strongly-supervised model with the same
//! architecture and hyper-parameters and writes the paper's Table 2 (mean error, weak vs strong)
//! and Table 3 (per joint) side by side; with `[data] cross_rig`, also the "Cross-rig" table:
//! both models on held-out test sets filmed by other synthetic rigs.

use std::path::PathBuf;

use anyhow::{Context as _, Result};

use crate::backend_select::BackendArgs;
use crate::config::Config;
use crate::data::synth::RigKind;
use crate::eval::checkpoint::{evaluate_checkpoint, EvalRequest, SplitName};
use crate::loss_config::Supervision;
use crate::prepare::{cross_rig_config, cross_rig_dir, ensure_generated};
use crate::report::cross_rig::ratio;
use crate::report::{write_report, CrossRigRow, Plotter, ReportInput, RunResult};
use crate::train::run_dir::RunDir;
use crate::train::{table2_rows, train, TrainOptions, TrainOutcome};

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
    #[arg(long, value_parser = ["weak", "strong"])]
    pub only: Option<String>,
}

/// The in-rig row (each run's test split) and one row per `[data] cross_rig` rig: its held-out
/// test set generated (once, into [`cross_rig_dir`]) and every run's best checkpoint evaluated
/// on all of it, through `mvlift eval`'s own path.
pub fn cross_rig_rows(
    cfg: &Config,
    runs: &[&TrainOutcome],
    progress: bool,
) -> crate::Result<Vec<CrossRigRow>> {
    if cfg.data.cross_rig.is_empty() {
        return Ok(Vec::new());
    }
    let own = match cfg.data.source {
        crate::config::Source::Synthetic => cfg.data.synth.rig.name().to_string(),
        crate::config::Source::Panoptic => cfg.data.path.display().to_string(),
    };
    let tests: Vec<&crate::eval::EvalSummary> = runs.iter().map(|o| &o.test.summary).collect();
    let mut rows = vec![CrossRigRow::from_summaries(format!("test split ({own})"), &tests)];
    for &rig in &cfg.data.cross_rig {
        let dir = cross_rig_dir(cfg, rig);
        ensure_generated(&cross_rig_config(cfg, rig), &dir, progress, &mut Vec::new())?;
        let mut summaries = Vec::new();
        for o in runs {
            let req = EvalRequest {
                split: SplitName::All,
                data: Some(dir.clone()),
                backend: BackendArgs { threads: Some(cfg.train.threads), ..Default::default() },
                ..EvalRequest::new(RunDir::at(&o.run).best())
            };
            summaries.push(evaluate_checkpoint(&req)?.evaluation.summary);
        }
        rows.push(CrossRigRow::from_summaries(
            rig_label(rig),
            &summaries.iter().collect::<Vec<_>>(),
        ));
    }
    Ok(rows)
}

/// A cross-rig row's name: the rig, and "held out" for the dome (another seed's people).
fn rig_label(rig: RigKind) -> String {
    match rig {
        RigKind::Dome => "dome (held out)".into(),
        other => other.name().into(),
    }
}

/// What [`compare`] made: both trainings and the cross-rig rows (empty without `[data] cross_rig`).
pub struct Comparison {
    pub weak: TrainOutcome,
    pub strong: TrainOutcome,
    /// Runs in the order strong, weak (the report's columns).
    pub cross_rig: Vec<CrossRigRow>,
}

/// Trains both models, evaluates them across rigs and writes `out/report/`.
pub fn compare(cfg: &Config, out: &std::path::Path, bars: bool) -> crate::Result<Comparison> {
    let (mut outcomes, cross_rig) =
        train_and_report(cfg, out, bars, &[Supervision::Strong, Supervision::Weak])?;
    let weak = outcomes.pop().expect("two runs");
    let strong = outcomes.pop().expect("two runs");
    Ok(Comparison { cross_rig, weak, strong })
}

/// The report's column heading of a run.
fn label(sup: Supervision) -> &'static str {
    match sup {
        Supervision::Strong => "Strongly-supervised",
        Supervision::Weak => "Weakly-supervised",
    }
}

/// Trains one model per entry of `sups` (into `out/<weak|strong>`; the weak one first when both
/// are asked for, as `compare` always did), evaluates them across rigs and writes `out/report/`
/// with one column per run in the order of `sups`. Returns the outcomes in that order.
pub fn train_and_report(
    cfg: &Config,
    out: &std::path::Path,
    bars: bool,
    sups: &[Supervision],
) -> crate::Result<(Vec<TrainOutcome>, Vec<CrossRigRow>)> {
    let mut trained: Vec<(Supervision, TrainOutcome)> = Vec::new();
    for sup in [Supervision::Weak, Supervision::Strong].into_iter().filter(|s| sups.contains(s)) {
        let mut c = cfg.clone();
        c.loss.supervision = sup;
        let opts = TrainOptions {
            out: out.join(sup.name()),
            resume: false,
            progress: true,
            bars,
            stop_after_steps: None,
        };
        trained.push((sup, train(&c, &opts)?));
    }
    let outcomes: Vec<TrainOutcome> = sups
        .iter()
        .map(|s| {
            trained.iter().position(|(t, _)| t == s).map(|i| trained.remove(i).1).expect("trained")
        })
        .collect();
    let result = |sup: Supervision, o: &TrainOutcome| RunResult {
        label: label(sup).into(),
        supervision: sup,
        summary: o.test.summary.clone(),
        best_epoch: o.best_epoch,
        selected_on: o.selected_on,
    };
    let what = if sups.len() == 2 {
        "weakly- vs strongly-supervised".to_string()
    } else {
        format!("{}ly-supervised", sups[0].name())
    };
    let input = ReportInput {
        title: format!("mvlift: {what} ({})", cfg.data.skeleton.as_str()),
        table2_rows: table2_rows(cfg),
        runs: sups.iter().zip(&outcomes).map(|(s, o)| result(*s, o)).collect(),
        curves: sups
            .iter()
            .zip(&outcomes)
            .map(|(s, o)| (label(*s).to_string(), o.records.clone()))
            .collect(),
        frames: outcomes.last().expect("a run").test.samples.clone(),
        bones: cfg.data.skeleton.skeleton().bones,
        cross_rig: cross_rig_rows(cfg, &outcomes.iter().collect::<Vec<_>>(), bars)?,
        viewer: None,
    };
    write_report(out.join("report"), &input, &Plotter::new())?;
    Ok((outcomes, input.cross_rig))
}

/// Takes `out` for a comparison under the output rule ([`crate::files::outputs`]): new or empty,
/// or an earlier comparison that `--force` replaces; locked while this process writes it, and
/// marked as a comparison at once, so that `--force` can replace even a comparison that stopped
/// part-way.
fn claim_folder(
    out: &std::path::Path,
    force: bool,
    inputs: &[crate::files::outputs::Input],
) -> crate::Result<crate::files::lock::FileLock> {
    use crate::files::{lock, outputs};
    // checked once before anything is created in `out`, and again under its lock
    outputs::check_folder("--out", out, force, inputs, "compare", outputs::MARKER)?;
    std::fs::create_dir_all(out).map_err(|e| crate::Error::io(out, e))?;
    let path = out.join(lock::LOCK_FILE);
    let held = lock::try_lock(&path)?.ok_or_else(|| {
        crate::Error::refused(
            out,
            "--out",
            format!("is in use: {} is comparing in it", lock::holder(&path)),
        )
    })?;
    if outputs::check_folder("--out", out, force, inputs, "compare", outputs::MARKER)?
        == outputs::Folder::Replace
    {
        outputs::empty_folder(out)?;
    }
    outputs::write_marker(out, "compare")?;
    Ok(held)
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
    crate::commands::train::adopt_init_network(&mut cfg, args.config.as_deref())?;
    crate::interrupt::install().context("installing the Ctrl-C / SIGTERM handler")?;
    let out =
        args.out.clone().unwrap_or_else(|| crate::commands::train::default_run_dir("compare"));
    let mut inputs = crate::train::run_dir::run_inputs(&cfg);
    inputs.extend(crate::files::outputs::inputs(&[("--config", args.config.as_deref())]));
    let _lock = claim_folder(&out, args.force, &inputs)?;
    if let Some(only) = &args.only {
        let sup = if only == "weak" { Supervision::Weak } else { Supervision::Strong };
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
