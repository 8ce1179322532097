//! Loss curves and per-joint error bars.

use std::path::Path;

use plotters::prelude::*;

use super::canvas::{color, plot_err, render_png, Area, Plotter};
use super::metrics::{train_curve, val_curve, MetricRecord, Point};
use crate::error::{Error, Result};

/// Size of `loss_curves.png`, px.
pub const LOSS_CURVES_SIZE: (u32, u32) = (1200, 900);

/// Height of the title + legend strip of `per_joint.png`, px.
const PER_JOINT_HEADER: u32 = 50;

/// Height of one joint's group of bars in `per_joint.png`, px, for `runs` runs.
fn joint_row_px(runs: usize) -> u32 {
    16 * runs.max(1) as u32 + 12
}

/// Size of `per_joint.png` for `joints` rows and `runs` runs, px.
pub fn per_joint_size(joints: usize, runs: usize) -> (u32, u32) {
    (1000, PER_JOINT_HEADER + 100 + joints as u32 * joint_row_px(runs))
}

/// The loss terms a run may log, with their legend names.
type Term = fn(&MetricRecord) -> Option<f64>;
const TERMS: [(&str, Term); 4] =
    [("L", |r| r.l), ("L_M", |r| r.l_m), ("L_R", |r| r.l_r), ("L_S", |r| r.l_s)];

/// Axis labels and descriptions when there is a font, no text at all otherwise.
fn style_mesh<X, Y, DB>(
    p: &Plotter,
    mesh: &mut plotters::chart::MeshStyle<'_, '_, X, Y, DB>,
    x_desc: &str,
) where
    X: plotters::coord::ranged1d::Ranged,
    Y: plotters::coord::ranged1d::Ranged,
    DB: DrawingBackend,
{
    if p.text {
        mesh.x_desc(x_desc).label_style(font(p, 16)).axis_desc_style(font(p, 18));
    } else {
        mesh.x_labels(0).y_labels(0);
    }
}

/// A tick label with as many decimals as its size needs: 250, 12.5, 0.125.
fn short_number(v: f64) -> String {
    let a = v.abs();
    if a >= 100.0 {
        format!("{v:.0}")
    } else if a >= 10.0 {
        format!("{v:.1}")
    } else if a >= 1.0 {
        format!("{v:.2}")
    } else {
        format!("{v:.3}")
    }
}

fn font(p: &Plotter, size: u32) -> TextStyle<'static> {
    debug_assert!(p.text);
    ("sans-serif", size).into_font().color(&BLACK)
}

impl Plotter {
    /// `loss_curves.png`: top, every training loss term of every run on a log scale; bottom, the
    /// validation MPJPE per epoch. `runs` are (label, records) pairs, e.g. ("weak", ...).
    pub fn loss_curves(
        &self,
        path: impl AsRef<Path>,
        runs: &[(&str, &[MetricRecord])],
    ) -> Result<()> {
        let path = path.as_ref();
        let mut train: Vec<(String, Vec<Point>)> = Vec::new();
        for (label, records) in runs {
            for (term, get) in TERMS {
                let c: Vec<Point> =
                    train_curve(records, get).into_iter().filter(|p| p.1 > 0.0).collect();
                if !c.is_empty() {
                    train.push((format!("{label}: {term}"), c));
                }
            }
        }
        let val: Vec<(String, Vec<Point>)> = runs
            .iter()
            .map(|(label, records)| (format!("{label}: val MPJPE"), val_curve(records)))
            .filter(|(_, c)| !c.is_empty())
            .collect();
        if train.is_empty() && val.is_empty() {
            return Err(Error::data(path, "metrics", "no finite loss or validation value to plot"));
        }
        let x_max =
            train.iter().chain(&val).flat_map(|(_, c)| c.iter().map(|p| p.0)).fold(1.0, f64::max);
        render_png(path, LOSS_CURVES_SIZE, |root| {
            let (top, bottom) = root.split_vertically(LOSS_CURVES_SIZE.1 * 55 / 100);
            self.curve_panel(
                path,
                &top,
                "Training loss terms (log scale; Huber: L_M, L_S in [loss] length_unit, L_R in px)",
                &train,
                x_max,
                true,
                0,
            )?;
            self.curve_panel(
                path,
                &bottom,
                "Validation MPJPE (mm)",
                &val,
                x_max,
                false,
                train.len(),
            )
        })
    }

    /// One panel of curves; `log_y` for the loss terms, whose scales differ by orders of magnitude.
    // A private drawing step called twice above; its arguments are that panel's data and
    // settings, none of which the two calls share.
    #[allow(clippy::too_many_arguments)]
    fn curve_panel(
        &self,
        path: &Path,
        area: &Area,
        title: &str,
        curves: &[(String, Vec<Point>)],
        x_max: f64,
        log_y: bool,
        color_offset: usize,
    ) -> Result<()> {
        let e = |err| plot_err(path, err);
        let ys = curves.iter().flat_map(|(_, c)| c.iter().map(|p| p.1));
        let (lo, hi) =
            ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), y| (lo.min(y), hi.max(y)));
        let mut b = ChartBuilder::on(area);
        b.margin(20)
            .x_label_area_size(if self.text { 45 } else { 10 })
            .y_label_area_size(if self.text { 80 } else { 10 });
        if self.text {
            b.caption(title, font(self, 24));
        }
        if curves.is_empty() {
            // Nothing logged for this panel (e.g. no validation yet): an empty, titled frame.
            let mut chart = b.build_cartesian_2d(0.0..x_max, 0.0..1.0).map_err(e)?;
            let mut mesh = chart.configure_mesh();
            style_mesh(self, &mut mesh, "epoch");
            mesh.draw().map_err(e)?;
            return Ok(());
        }
        if log_y {
            let range = (lo * 0.8)..(hi * 1.25);
            let mut chart = b.build_cartesian_2d(0.0..x_max, range.log_scale()).map_err(e)?;
            let mut mesh = chart.configure_mesh();
            style_mesh(self, &mut mesh, "epoch");
            if !self.text {
                // A log axis draws its decade labels whatever the label count: leave it out.
                mesh.disable_y_mesh().disable_y_axis();
            }
            mesh.y_label_formatter(&|v| short_number(*v)).draw().map_err(e)?;
            for (i, (label, c)) in curves.iter().enumerate() {
                let col = color(color_offset + i);
                let s = chart
                    .draw_series(LineSeries::new(c.iter().copied(), col.stroke_width(2)))
                    .map_err(e)?;
                s.label(label.clone()).legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 20, y)], col.stroke_width(3))
                });
            }
            if self.text {
                chart
                    .configure_series_labels()
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK)
                    .label_font(font(self, 16))
                    .draw()
                    .map_err(e)?;
            }
        } else {
            let pad = ((hi - lo) * 0.1).max(1.0);
            let mut chart =
                b.build_cartesian_2d(0.0..x_max, (lo - pad).max(0.0)..(hi + pad)).map_err(e)?;
            let mut mesh = chart.configure_mesh();
            style_mesh(self, &mut mesh, "epoch");
            mesh.y_label_formatter(&|v| format!("{v:.0}")).draw().map_err(e)?;
            for (i, (label, c)) in curves.iter().enumerate() {
                let col = color(color_offset + i);
                let s = chart
                    .draw_series(LineSeries::new(c.iter().copied(), col.stroke_width(2)))
                    .map_err(e)?;
                s.label(label.clone()).legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 20, y)], col.stroke_width(3))
                });
                chart.draw_series(c.iter().map(|&p| Circle::new(p, 4, col.filled()))).map_err(e)?;
            }
            if self.text {
                chart
                    .configure_series_labels()
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK)
                    .label_font(font(self, 16))
                    .draw()
                    .map_err(e)?;
            }
        }
        Ok(())
    }

    /// `per_joint.png`: horizontal bars of each joint's mean error, one bar per run, joints top to
    /// bottom in the given order (the paper's Table 3 order). `joints` are display names; each run
    /// is (label, errors in the same order, `None` = not measured: the row is still drawn).
    pub fn per_joint_errors(
        &self,
        path: impl AsRef<Path>,
        joints: &[String],
        runs: &[(&str, &[Option<f64>])],
    ) -> Result<()> {
        let path = path.as_ref();
        for (label, errs) in runs {
            if errs.len() != joints.len() {
                return Err(Error::shape(
                    format!("per-joint errors of run `{label}`"),
                    &[joints.len()],
                    &[errs.len()],
                ));
            }
        }
        if joints.is_empty() || runs.is_empty() {
            return Err(Error::size("per-joint plot", "needs at least one joint and one run"));
        }
        let max = runs
            .iter()
            .flat_map(|(_, e)| e.iter().flatten().copied())
            .filter(|v| v.is_finite())
            .fold(1.0, f64::max);
        let size = per_joint_size(joints.len(), runs.len());
        let n = joints.len() as f64;
        render_png(path, size, |root| {
            let e = |err| plot_err(path, err);
            // Title and legend in a strip of their own, so the legend never hides a bar.
            let (header, body) = root.split_vertically(PER_JOINT_HEADER);
            if self.text {
                header
                    .draw(&Text::new("Mean error per joint (mm)", (20, 12), font(self, 24)))
                    .map_err(e)?;
                let mut x = 380;
                for (r, (label, _)) in runs.iter().enumerate() {
                    header
                        .draw(&Rectangle::new([(x, 16), (x + 18, 32)], color(r).filled()))
                        .map_err(e)?;
                    header
                        .draw(&Text::new(label.to_string(), (x + 24, 15), font(self, 16)))
                        .map_err(e)?;
                    x += 40 + 9 * label.len() as i32;
                }
            }
            let mut b = ChartBuilder::on(&body);
            b.margin(20)
                .margin_top(5)
                .x_label_area_size(if self.text { 45 } else { 10 })
                .y_label_area_size(if self.text { 130 } else { 10 });
            let mut chart = b.build_cartesian_2d(0.0..max * 1.15, 0.0..n).map_err(e)?;
            let mut mesh = chart.configure_mesh();
            mesh.disable_y_mesh().y_labels(0);
            if self.text {
                mesh.x_desc("mm").label_style(font(self, 16)).axis_desc_style(font(self, 18));
            } else {
                mesh.x_labels(0);
            }
            mesh.draw().map_err(e)?;
            let bar = 0.8 / runs.len() as f64; // bar thickness in row units
            for (r, (_, errs)) in runs.iter().enumerate() {
                let col = color(r);
                for (i, v) in errs.iter().enumerate() {
                    let Some(v) = v.filter(|v| v.is_finite()) else { continue };
                    // Row i is drawn from the top: its band is [n - i - 1, n - i].
                    let top = n - i as f64 - 0.1 - r as f64 * bar;
                    chart
                        .draw_series([Rectangle::new([(0.0, top - bar), (v, top)], col.filled())])
                        .map_err(e)?;
                    if self.text {
                        let at = chart.backend_coord(&(v, top - bar / 2.0));
                        root.draw(&Text::new(
                            format!("{v:.1}"),
                            (at.0 + 4, at.1 - 7),
                            font(self, 13),
                        ))
                        .map_err(e)?;
                    }
                }
            }
            if self.text {
                for (i, name) in joints.iter().enumerate() {
                    let at = chart.backend_coord(&(0.0, n - i as f64 - 0.5));
                    let style = font(self, 15).pos(plotters::style::text_anchor::Pos::new(
                        plotters::style::text_anchor::HPos::Right,
                        plotters::style::text_anchor::VPos::Center,
                    ));
                    root.draw(&Text::new(name.clone(), (at.0 - 8, at.1), style)).map_err(e)?;
                }
            }
            Ok(())
        })
    }
}
