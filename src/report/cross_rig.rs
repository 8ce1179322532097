//! The "Cross-rig" table of `results.md`: every trained model on the test split of its own rig
//! and on held-out test sets filmed by other synthetic rigs (`[data] cross_rig`), with the ratio
//! of each rig's MPJPE to the in-rig one, and the worst camera's MPJPE over the best one's on
//! that rig (the same people seen by every camera: how evenly the rig's cameras lift).

use std::fmt::Write as _;

use super::tables::{mm, pct, table};
use crate::eval::{EvalSummary, Metrics};

/// One row of the table: a dataset and each run's overall metrics on it, in the runs' order.
#[derive(Debug, Clone)]
pub struct CrossRigRow {
    /// e.g. "test split (dome)" or "studio4".
    pub rig: String,
    pub metrics: Vec<Metrics>,
    /// Per run, the worst camera's MPJPE over the best one's (`EvalSummary::camera_spread`);
    /// `None` with fewer than two cameras, or empty when not measured.
    pub camera_ratio: Vec<Option<f64>>,
}

impl CrossRigRow {
    /// The row of a dataset from each run's evaluation of it.
    pub fn from_summaries(rig: impl Into<String>, summaries: &[&EvalSummary]) -> CrossRigRow {
        CrossRigRow {
            rig: rig.into(),
            metrics: summaries.iter().map(|s| s.overall.clone()).collect(),
            camera_ratio: summaries.iter().map(|s| s.camera_spread().map(|c| c.ratio())).collect(),
        }
    }
}

/// `cross / in-rig` MPJPE with three decimals, "-" when either is missing.
pub fn ratio(cross: Option<f64>, in_rig: Option<f64>) -> String {
    match (cross, in_rig) {
        (Some(c), Some(i)) if i > 0.0 => format!("{:.3}", c / i),
        _ => "-".to_string(),
    }
}

/// The section, `rows[0]` being the in-rig test split; `labels` name the runs (columns).
pub fn cross_rig_markdown(labels: &[String], rows: &[CrossRigRow]) -> String {
    let mut out = String::new();
    let Some(in_rig) = rows.first() else { return out };
    let _ = writeln!(out, "## Cross-rig\n");
    let _ = writeln!(
        out,
        "Each model on its own test split (first row) and on held-out synthetic test sets filmed by \
         other rigs (all views, single-view lifting; other people, from another generator seed). \
         x in-rig: MPJPE over the first row's. worst / best camera: the MPJPE of the camera that \
         lifts worst over the best one's, on the same people.\n"
    );
    let mut header = vec!["Rig".to_string(), "Frames".to_string()];
    for l in labels {
        header.extend(
            ["MPJPE", "P-MPJPE", "N-MPJPE", "PCK@150", "x in-rig", "worst / best camera"]
                .map(|m| format!("{l} {m}")),
        );
    }
    let body: Vec<Vec<String>> = rows
        .iter()
        .map(|r| {
            let frames = r.metrics.iter().map(|m| m.frames).max().unwrap_or(0);
            let mut row = vec![r.rig.clone(), frames.to_string()];
            for (k, (m, i)) in r.metrics.iter().zip(&in_rig.metrics).enumerate() {
                let cams = r
                    .camera_ratio
                    .get(k)
                    .copied()
                    .flatten()
                    .map_or_else(|| "-".to_string(), |x| format!("{x:.3}"));
                row.extend([
                    mm(m.mpjpe),
                    mm(m.p_mpjpe),
                    mm(m.n_mpjpe),
                    pct(m.pck150),
                    ratio(m.mpjpe, i.mpjpe),
                    cams,
                ]);
            }
            row
        })
        .collect();
    table(&mut out, 1, &header, &body);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ratio_is_against_the_first_row() {
        let m = |e: f64| Metrics {
            frames: 5,
            frames_without_root: 0,
            joint_weight: 1.0,
            mpjpe: Some(e),
            p_mpjpe: None,
            n_mpjpe: None,
            pck150: None,
            auc: None,
            pck_curve: Vec::new(),
            per_joint: Vec::new(),
            per_joint_weight: Vec::new(),
            velocity_error: None,
            acceleration_error: None,
        };
        let rows = vec![
            CrossRigRow {
                rig: "test split (dome)".into(),
                metrics: vec![m(50.0), m(40.0)],
                camera_ratio: vec![Some(1.25), None],
            },
            CrossRigRow {
                rig: "studio4".into(),
                metrics: vec![m(65.0), m(60.0)],
                camera_ratio: Vec::new(),
            },
        ];
        let text = cross_rig_markdown(&["Strong".into(), "Weak".into()], &rows);
        assert!(text.contains("## Cross-rig"), "{text}");
        assert!(text.contains("| test split (dome) | 5 | 50.00 | - | - | - | 1.000 | 1.250 | 40.00 | - | - | - | 1.000 | - |"), "{text}");
        assert!(
            text.contains(
                "| studio4 | 5 | 65.00 | - | - | - | 1.300 | - | 60.00 | - | - | - | 1.500 | - |"
            ),
            "{text}"
        );
        assert!(cross_rig_markdown(&["Strong".into()], &[]).is_empty());
    }
}
