//! `results.md`: the tables of a report, in Markdown.
//!
//! - overall metrics of every run (MPJPE, P-MPJPE, N-MPJPE, PCK@150, AUC);
//! - motion and fusion: each run's velocity and acceleration errors between consecutive frames,
//!   single view and with every frame's views fused in the world (`eval::motion`);
//! - the paper's Table 2: mean error of each run side by side, one row for the skeleton;
//! - the paper's Table 3: per-joint error of each run side by side, in the paper's joint order,
//!   the root shown as "-", the best value of each row in bold;
//! - per sequence: frames and MPJPE / P-MPJPE of each run;
//! - per camera: views and MPJPE of each run, and the worst camera over the best, so that a camera
//!   that lifts badly shows.

use std::collections::BTreeSet;
use std::fmt::Write as _;

use crate::config::Supervision;
use crate::error::{Error, Result};
use crate::eval::reference::Reference;
use crate::eval::{EvalSummary, Metrics};

/// The evaluation of one trained model on the test set.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// Column heading, e.g. "Strongly-supervised".
    pub label: String,
    pub supervision: Supervision,
    pub summary: EvalSummary,
    /// Epoch (0-based) of the checkpoint evaluated, chosen by validation MPJPE.
    pub best_epoch: Option<usize>,
    /// What that validation MPJPE was measured against.
    pub selected_on: Reference,
}

/// Millimetres with two decimals, "-" when not measured.
pub(super) fn mm(v: Option<f64>) -> String {
    v.map_or_else(|| "-".to_string(), |v| format!("{v:.2}"))
}

/// A fraction as a percentage with one decimal.
pub(super) fn pct(v: Option<f64>) -> String {
    v.map_or_else(|| "-".to_string(), |v| format!("{:.1}", 100.0 * v))
}

/// Cells of one row, with the lowest value in bold when more than one run has a value.
fn row_with_best(values: &[Option<f64>]) -> Vec<String> {
    let cells: Vec<String> = values.iter().map(|&v| mm(v)).collect();
    let present: Vec<f64> = values.iter().flatten().copied().collect();
    if present.len() < 2 {
        return cells;
    }
    let best = present.iter().copied().fold(f64::INFINITY, f64::min);
    values
        .iter()
        .zip(cells)
        .map(|(v, c)| if *v == Some(best) { format!("**{c}**") } else { c })
        .collect()
}

/// A Markdown table: the first `left` columns (names) left-aligned, the numbers right-aligned.
pub(super) fn table(out: &mut String, left: usize, header: &[String], rows: &[Vec<String>]) {
    let _ = writeln!(out, "| {} |", header.join(" | "));
    let _ = writeln!(
        out,
        "|{}",
        (0..header.len()).map(|i| if i < left { " --- |" } else { " ---: |" }).collect::<String>()
    );
    for r in rows {
        let _ = writeln!(out, "| {} |", r.join(" | "));
    }
    out.push('\n');
}

/// Renders `results.md`. `table2_rows` are the Table 2 rows (label, joints pooled; see
/// `SkeletonKind::table2_groups`); the runs must share one skeleton. `images` are (caption, file name) pairs linked at the end.
pub fn results_markdown(
    title: &str,
    table2_rows: &[(String, Vec<usize>)],
    runs: &[RunResult],
    images: &[(&str, &str)],
) -> Result<String> {
    let first = runs
        .first()
        .ok_or_else(|| Error::size("report runs", "needs at least one evaluated run"))?;
    for r in runs {
        if r.summary.joint_names != first.summary.joint_names
            || r.summary.root != first.summary.root
        {
            return Err(Error::data(
                "results.md",
                format!("runs.{}", r.label),
                format!(
                    "joints differ from run `{}`: runs in one report must share a skeleton",
                    first.label
                ),
            ));
        }
    }
    let labels: Vec<String> = runs.iter().map(|r| r.label.clone()).collect();
    let mut out = String::new();
    let _ = writeln!(out, "# {title}\n");
    let root = &first.summary.joint_names[first.summary.root];
    let _ = writeln!(
        out,
        "Errors in mm on the test set, root-relative (root: {root}, excluded), without alignment unless \
         named: P-MPJPE after a per-frame similarity Procrustes alignment, N-MPJPE after a per-frame \
         least-squares scale. PCK@150 and AUC (thresholds 0-150 mm) in %.\n"
    );

    let _ = writeln!(out, "## Overall\n");
    let header: Vec<String> = [
        "Run",
        "Supervision",
        "MPJPE",
        "P-MPJPE",
        "N-MPJPE",
        "PCK@150",
        "AUC",
        "Frames",
        "Best epoch (validated on)",
    ]
    .map(String::from)
    .to_vec();
    let rows: Vec<Vec<String>> = runs
        .iter()
        .map(|r| {
            let m = &r.summary.overall;
            vec![
                r.label.clone(),
                r.supervision.name().to_string(),
                mm(m.mpjpe),
                mm(m.p_mpjpe),
                mm(m.n_mpjpe),
                pct(m.pck150),
                pct(m.auc),
                m.frames.to_string(),
                format!(
                    "{} ({})",
                    r.best_epoch.map_or_else(|| "-".to_string(), |e| e.to_string()),
                    r.selected_on.name()
                ),
            ]
        })
        .collect();
    table(&mut out, 2, &header, &rows);
    motion(&mut out, runs);

    let _ = writeln!(out, "## Mean error (paper, Table 2)\n");
    let mut header = vec![String::new()];
    header.extend(labels.iter().cloned());
    let rows: Vec<Vec<String>> = table2_rows
        .iter()
        .map(|(label, joints)| {
            let mut row = vec![label.clone()];
            row.extend(row_with_best(
                &runs.iter().map(|r| r.summary.overall.group_mpjpe(joints)).collect::<Vec<_>>(),
            ));
            row
        })
        .collect();
    table(&mut out, 1, &header, &rows);

    let _ = writeln!(out, "## Per joint (paper, Table 3)\n");
    let mut header = vec!["Joint".to_string()];
    header.extend(labels.iter().cloned());
    let tables: Vec<Vec<(String, Option<f64>)>> =
        runs.iter().map(|r| r.summary.per_joint_table()).collect();
    let rows: Vec<Vec<String>> = (0..tables[0].len())
        .map(|i| {
            let mut row = vec![tables[0][i].0.clone()];
            row.extend(row_with_best(&tables.iter().map(|t| t[i].1).collect::<Vec<_>>()));
            row
        })
        .collect();
    table(&mut out, 1, &header, &rows);

    let _ = writeln!(out, "## Per sequence\n");
    let names: BTreeSet<&String> = runs.iter().flat_map(|r| r.summary.sequences.keys()).collect();
    let mut header = vec!["Sequence".to_string(), "Frames".to_string()];
    header.extend(labels.iter().map(|l| format!("{l} MPJPE")));
    header.extend(labels.iter().map(|l| format!("{l} P-MPJPE")));
    let rows: Vec<Vec<String>> = names
        .iter()
        .map(|name| {
            let per: Vec<Option<&Metrics>> =
                runs.iter().map(|r| r.summary.sequences.get(*name)).collect();
            let frames = per.iter().flatten().map(|m| m.frames).max().unwrap_or(0);
            let mut row = vec![name.to_string(), frames.to_string()];
            row.extend(row_with_best(
                &per.iter().map(|m| m.and_then(|m| m.mpjpe)).collect::<Vec<_>>(),
            ));
            row.extend(row_with_best(
                &per.iter().map(|m| m.and_then(|m| m.p_mpjpe)).collect::<Vec<_>>(),
            ));
            row
        })
        .collect();
    table(&mut out, 1, &header, &rows);

    per_camera(&mut out, runs, &labels);

    if !images.is_empty() {
        let _ = writeln!(out, "## Plots\n");
        for (caption, file) in images {
            let _ = writeln!(out, "![{caption}]({file})\n");
        }
    }
    Ok(out)
}

/// The "Motion and fusion" section: per run, single view and fused.
fn motion(out: &mut String, runs: &[RunResult]) {
    let _ = writeln!(out, "## Motion and fusion\n");
    let _ = writeln!(
        out,
        "Velocity and acceleration errors: how the lifts of consecutive frames of one track move \
         against how the truth moves, per joint, mm/frame and mm/frame² (a jittery lift has a large \
         acceleration error). Fused: every frame's views turned into the world and averaged.\n"
    );
    let header: Vec<String> =
        ["Run", "Lift", "MPJPE", "P-MPJPE", "Velocity error", "Acceleration error"]
            .map(String::from)
            .to_vec();
    let mut rows = Vec::new();
    for r in runs {
        let single = Some(&r.summary.overall);
        for (lift, m) in [("single view", single), ("fused", r.summary.fused.as_ref())] {
            let Some(m) = m else { continue };
            rows.push(vec![
                r.label.clone(),
                lift.to_string(),
                mm(m.mpjpe),
                mm(m.p_mpjpe),
                mm(m.velocity_error),
                mm(m.acceleration_error),
            ]);
        }
    }
    table(out, 2, &header, &rows);
}

/// The "Per camera" section (left out when no run measured cameras).
fn per_camera(out: &mut String, runs: &[RunResult], labels: &[String]) {
    let names: BTreeSet<&String> = runs.iter().flat_map(|r| r.summary.cameras.keys()).collect();
    if names.is_empty() {
        return;
    }
    let _ = writeln!(out, "## Per camera\n");
    let _ = writeln!(out, "Every test view lifted alone, grouped by the camera that filmed it (the same people in every camera).\n");
    let mut header = vec!["Camera".to_string(), "Views".to_string()];
    header.extend(labels.iter().map(|l| format!("{l} MPJPE")));
    let mut rows: Vec<Vec<String>> = names
        .iter()
        .map(|name| {
            let per: Vec<Option<&Metrics>> =
                runs.iter().map(|r| r.summary.cameras.get(*name)).collect();
            let views = per.iter().flatten().map(|m| m.frames).max().unwrap_or(0);
            let mut row = vec![name.to_string(), views.to_string()];
            row.extend(per.iter().map(|m| mm(m.and_then(|m| m.mpjpe))));
            row
        })
        .collect();
    let mut spread = vec!["worst / best".to_string(), String::new()];
    spread.extend(runs.iter().map(|r| {
        r.summary.camera_spread().map_or_else(
            || "-".to_string(),
            |c| format!("{:.3} ({} / {})", c.ratio(), c.worst, c.best),
        )
    }));
    rows.push(spread);
    table(out, 1, &header, &rows);
}
