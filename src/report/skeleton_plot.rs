//! Test frames drawn as 3D skeletons: prediction over truth, from two viewpoints.
//!
//! Poses are root-relative camera-frame 3D (x right, y down, z away from the camera, mm). Each
//! frame gets two orthographic views with the same scale on both axes: the camera's own view
//! (x across, -y up) and a side view (z across, -y up) where depth errors show.

use std::path::Path;

use plotters::prelude::*;

use super::canvas::{plot_err, render_png, Plotter};
use crate::error::{Error, Result};

/// One frame to draw.
///
/// # Shapes
/// - `pred`:    (J, 3) predicted root-relative 3D, mm
/// - `truth`:   (J, 3) ground truth, mm
/// - `truth_w`: (J)    truth weights (0 = missing: its bones are not drawn)
#[derive(Debug, Clone)]
pub struct SkeletonFrame {
    /// Shown above the frame, e.g. "seq_03 frame 120 view 4 (MPJPE 54 mm)".
    pub title: String,
    pub pred: Vec<f32>,
    pub truth: Vec<f32>,
    pub truth_w: Vec<f32>,
}

/// Side of one view panel, px.
const PANEL: u32 = 420;
/// Height of the legend strip at the top, px.
const HEADER: u32 = 40;

/// Size of `skeletons.png` for `frames` frames (one row of two views each), px.
pub fn skeleton_figure_size(frames: usize) -> (u32, u32) {
    (2 * PANEL, HEADER + frames as u32 * PANEL)
}

const TRUTH: RGBColor = RGBColor(120, 120, 120);
const PRED: RGBColor = RGBColor(214, 39, 40);

impl Plotter {
    /// `skeletons.png`: each frame as a row of two views, truth (grey, thick) under the
    /// prediction (red). `bones` are joint index pairs, e.g. from the skeleton's bone list.
    pub fn skeletons(
        &self,
        path: impl AsRef<Path>,
        frames: &[SkeletonFrame],
        bones: &[(usize, usize)],
    ) -> Result<()> {
        let path = path.as_ref();
        if frames.is_empty() {
            return Err(Error::size("skeleton plot", "needs at least one frame"));
        }
        let j = frames[0].truth_w.len();
        for (i, f) in frames.iter().enumerate() {
            if f.truth_w.len() != j || f.pred.len() != 3 * j || f.truth.len() != 3 * j {
                return Err(Error::shape(
                    format!("skeleton frame {i} ({}) pred / truth / truth_w", f.title),
                    &[3 * j, 3 * j, j],
                    &[f.pred.len(), f.truth.len(), f.truth_w.len()],
                ));
            }
            if f.pred.iter().any(|v| !v.is_finite()) {
                return Err(Error::NonFinite {
                    what: format!("skeleton frame {i} ({}) prediction", f.title),
                    msg: "NaN or infinity".into(),
                });
            }
        }
        if let Some(&(a, b)) = bones.iter().find(|&&(a, b)| a >= j || b >= j) {
            return Err(Error::size(
                "skeleton bones",
                format!("bone ({a}, {b}) but frames have {j} joints"),
            ));
        }
        render_png(path, skeleton_figure_size(frames.len()), |root| {
            let e = |err| plot_err(path, err);
            let (header, body) = root.split_vertically(HEADER);
            if self.text {
                let f = ("sans-serif", 18).into_font();
                header
                    .draw(&PathElement::new([(20, 20), (50, 20)], TRUTH.stroke_width(6)))
                    .map_err(e)?;
                header.draw(&Text::new("truth", (58, 11), f.clone())).map_err(e)?;
                header
                    .draw(&PathElement::new([(130, 20), (160, 20)], PRED.stroke_width(2)))
                    .map_err(e)?;
                header
                    .draw(&Text::new("prediction (root-relative, mm)", (168, 11), f))
                    .map_err(e)?;
            }
            let rows = body.split_evenly((frames.len(), 2));
            for (k, frame) in frames.iter().enumerate() {
                // One scale for both views of a frame: the bounding box of every valid joint of
                // truth and prediction, its centre per axis and its largest half-side.
                let mut lo = [f64::INFINITY; 3];
                let mut hi = [f64::NEG_INFINITY; 3];
                for i in 0..j {
                    let t = if frame.truth_w[i] > 0.0 {
                        Some(&frame.truth[i * 3..i * 3 + 3])
                    } else {
                        None
                    };
                    for p in std::iter::once(&frame.pred[i * 3..i * 3 + 3]).chain(t) {
                        for c in 0..3 {
                            if p[c].is_finite() {
                                lo[c] = lo[c].min(p[c] as f64);
                                hi[c] = hi[c].max(p[c] as f64);
                            }
                        }
                    }
                }
                let centre: Vec<f64> = (0..3).map(|c| 0.5 * (lo[c] + hi[c])).collect();
                let half = (0..3).map(|c| 0.5 * (hi[c] - lo[c])).fold(100.0, f64::max) * 1.1;
                // (horizontal axis, label): x across in the camera view, z across in the side view.
                for (v, (axis, name)) in
                    [(0usize, "camera view (x, -y)"), (2usize, "side view (z, -y)")]
                        .into_iter()
                        .enumerate()
                {
                    let area = &rows[k * 2 + v];
                    let mut b = ChartBuilder::on(area);
                    b.margin(12);
                    if self.text {
                        b.caption(format!("{} - {name}", frame.title), ("sans-serif", 15));
                    }
                    let (cx, cy) = (centre[axis], -centre[1]);
                    let mut chart = b
                        .build_cartesian_2d((cx - half)..(cx + half), (cy - half)..(cy + half))
                        .map_err(e)?;
                    chart
                        .configure_mesh()
                        .x_labels(0)
                        .y_labels(0)
                        .light_line_style(WHITE)
                        .bold_line_style(RGBColor(235, 235, 235))
                        .draw()
                        .map_err(e)?;
                    let at = |pose: &[f32], i: usize| {
                        (pose[i * 3 + axis] as f64, -(pose[i * 3 + 1] as f64))
                    };
                    let truth_bones = bones
                        .iter()
                        .filter(|&&(a, b)| frame.truth_w[a] > 0.0 && frame.truth_w[b] > 0.0);
                    chart
                        .draw_series(truth_bones.map(|&(a, b)| {
                            PathElement::new(
                                [at(&frame.truth, a), at(&frame.truth, b)],
                                TRUTH.stroke_width(6),
                            )
                        }))
                        .map_err(e)?;
                    chart
                        .draw_series(bones.iter().map(|&(a, b)| {
                            PathElement::new(
                                [at(&frame.pred, a), at(&frame.pred, b)],
                                PRED.stroke_width(2),
                            )
                        }))
                        .map_err(e)?;
                    chart
                        .draw_series(
                            (0..j).map(|i| Circle::new(at(&frame.pred, i), 3, PRED.filled())),
                        )
                        .map_err(e)?;
                }
            }
            Ok(())
        })
    }
}
