//! `mvlift compare`'s library half: trains the weakly- and the strongly-supervised model (or
//! one of them) with the same config, evaluates both across rigs with `[data] cross_rig`, and
//! writes the combined report; the command prints the tables.

use std::path::Path;

use crate::backend_select::BackendArgs;
use crate::config::Config;
use crate::data::synth::RigKind;
use crate::error::Result;
use crate::eval::checkpoint::{evaluate_checkpoint, EvalRequest, SplitName};
use crate::loss_config::Supervision;
use crate::prepare::{cross_rig_config, cross_rig_dir, ensure_generated};
use crate::report::{write_report, CrossRigRow, Plotter, ReportInput, RunResult};
use crate::train::run_dir::RunDir;
use crate::train::{table2_rows, train, TrainOptions, TrainOutcome};

/// The in-rig row (each run's test split) and one row per `[data] cross_rig` rig: its held-out
/// test set generated (once, into [`cross_rig_dir`]) and every run's best checkpoint evaluated
/// on all of it, through `mvlift eval`'s own path.
pub fn cross_rig_rows(
    cfg: &Config,
    runs: &[&TrainOutcome],
    progress: bool,
) -> Result<Vec<CrossRigRow>> {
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
pub fn compare(cfg: &Config, out: &Path, bars: bool) -> Result<Comparison> {
    let (mut outcomes, cross_rig) =
        train_and_report(cfg, out, bars, &[Supervision::Strong, Supervision::Weak])?;
    let weak = outcomes.pop().expect("two runs");
    let strong = outcomes.pop().expect("two runs");
    Ok(Comparison { cross_rig, weak, strong })
}

/// The report's column heading of a run.
pub fn label(sup: Supervision) -> &'static str {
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
    out: &Path,
    bars: bool,
    sups: &[Supervision],
) -> Result<(Vec<TrainOutcome>, Vec<CrossRigRow>)> {
    let mut trained: Vec<(Supervision, TrainOutcome)> = Vec::new();
    for sup in [Supervision::Weak, Supervision::Strong].into_iter().filter(|s| sups.contains(s)) {
        let mut c = cfg.clone();
        c.loss.supervision = sup;
        let opts = TrainOptions::new(out.join(sup.name()), true, bars);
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
