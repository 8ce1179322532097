//! Reports of a run: `metrics.jsonl` records, `results.md` tables, PNG plots.
//!
//! Nothing here trains or loads data: the trainer hands over metric records, evaluation summaries
//! and a few predicted frames, and [`write_report`] turns them into a `report/` folder.

pub mod canvas;
pub mod cross_rig;
pub mod metrics;
pub mod plots;
pub mod skeleton_plot;
pub mod tables;

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::files::atomic::write_atomically;

pub use canvas::Plotter;
pub use cross_rig::{cross_rig_markdown, CrossRigRow};
pub use metrics::{read_metrics_jsonl, train_curve, val_curve, MetricRecord, Split};
pub use plots::{per_joint_size, LOSS_CURVES_SIZE};
pub use skeleton_plot::{skeleton_figure_size, SkeletonFrame};
pub use tables::{results_markdown, RunResult};

/// File names inside the report folder.
pub const RESULTS_MD: &str = "results.md";
pub const LOSS_CURVES_PNG: &str = "loss_curves.png";
pub const PER_JOINT_PNG: &str = "per_joint.png";
pub const SKELETONS_PNG: &str = "skeletons.png";

/// Everything a report shows. Any part may be empty: its table or plot is then left out.
#[derive(Debug, Clone, Default)]
pub struct ReportInput {
    pub title: String,
    /// Rows of the Table 2 style table: a label ("Body", "Hands", "Body and Hands") and the
    /// joints (indices) its mean error pools (`SkeletonKind::table2_groups`).
    pub table2_rows: Vec<(String, Vec<usize>)>,
    /// Test-set evaluations, one per trained model (e.g. strong and weak).
    pub runs: Vec<RunResult>,
    /// (label, `metrics.jsonl` records) per training run, for the loss curves.
    pub curves: Vec<(String, Vec<MetricRecord>)>,
    /// A few test frames to draw, and the skeleton's bones as joint index pairs.
    pub frames: Vec<SkeletonFrame>,
    pub bones: Vec<(usize, usize)>,
    /// The "Cross-rig" table (`[data] cross_rig`): the in-rig test split first, then each rig,
    /// one metrics entry per run in the order of `runs`; empty: no table.
    pub cross_rig: Vec<CrossRigRow>,
    /// The file name of the run's 3D viewer beside the report (`mvlift view`'s page of the test
    /// split), linked from `results.md`; `None`: no viewer.
    pub viewer: Option<String>,
}

/// What [`write_report`] wrote.
#[derive(Debug, Clone)]
pub struct ReportFiles {
    pub results_md: Option<PathBuf>,
    pub plots: Vec<PathBuf>,
}

/// Writes the plots, then `results.md` linking them, into `dir` (created if needed). Every file
/// is written atomically, and `results.md` last, so its presence means the report is complete.
pub fn write_report(
    dir: impl AsRef<Path>,
    input: &ReportInput,
    plotter: &Plotter,
) -> Result<ReportFiles> {
    let dir = dir.as_ref();
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let mut plots = Vec::new();
    let mut images: Vec<(&str, &str)> = Vec::new();

    if !input.curves.is_empty() {
        let runs: Vec<(&str, &[MetricRecord])> =
            input.curves.iter().map(|(l, r)| (l.as_str(), r.as_slice())).collect();
        let path = dir.join(LOSS_CURVES_PNG);
        plotter.loss_curves(&path, &runs)?;
        plots.push(path);
        images.push(("Loss terms and validation MPJPE per epoch", LOSS_CURVES_PNG));
    }
    if !input.runs.is_empty() {
        let tables: Vec<Vec<(String, Option<f64>)>> =
            input.runs.iter().map(|r| r.summary.per_joint_table()).collect();
        // Rows with a value in some run: the root and unmeasured joints have no bar to draw.
        let keep: Vec<usize> = (0..tables[0].len())
            .filter(|&i| tables.iter().any(|t| t.get(i).is_some_and(|x| x.1.is_some())))
            .collect();
        if !keep.is_empty() {
            let joints: Vec<String> = keep.iter().map(|&i| tables[0][i].0.clone()).collect();
            let errs: Vec<Vec<Option<f64>>> = tables
                .iter()
                .map(|t| keep.iter().map(|&i| t.get(i).and_then(|x| x.1)).collect())
                .collect();
            let runs: Vec<(&str, &[Option<f64>])> = input
                .runs
                .iter()
                .zip(&errs)
                .map(|(r, e)| (r.label.as_str(), e.as_slice()))
                .collect();
            let path = dir.join(PER_JOINT_PNG);
            plotter.per_joint_errors(&path, &joints, &runs)?;
            plots.push(path);
            images.push(("Mean error per joint", PER_JOINT_PNG));
        }
    }
    if !input.frames.is_empty() {
        let path = dir.join(SKELETONS_PNG);
        plotter.skeletons(&path, &input.frames, &input.bones)?;
        plots.push(path);
        images.push(("Test frames: prediction over truth", SKELETONS_PNG));
    }
    let results_md = if input.runs.is_empty() {
        None
    } else {
        let mut text = results_markdown(&input.title, &input.table2_rows, &input.runs, &images)?;
        let labels: Vec<String> = input.runs.iter().map(|r| r.label.clone()).collect();
        // after the per-sequence table, before the plots
        let at = text.find("## Plots\n").unwrap_or(text.len());
        text.insert_str(at, &cross_rig_markdown(&labels, &input.cross_rig));
        if let Some(file) = &input.viewer {
            let at = text.find("## Plots\n").unwrap_or(text.len());
            text.insert_str(at, &format!("## 3D viewer\n\n[{file}]({file}): the test split in 3D, one self-contained page to open in a browser: the cameras, every person, each camera's lift and its error against the reference, frame by frame.\n\n"));
        }
        let path = dir.join(RESULTS_MD);
        write_atomically(&path, |w| w.write_all(text.as_bytes()).map_err(|e| Error::io(&path, e)))?;
        Some(path)
    };
    Ok(ReportFiles { results_md, plots })
}
