//! Evaluation metrics of 3D pose predictions against ground truth, as the field computes them.
//!
//! Every metric is root-relative, in mm, over every joint except the root (the root is the origin
//! of both poses, so its error is 0 by construction and the paper leaves it out: Neck shows "-"
//! in its Table 3). Joints whose truth is missing (weight 0) are left out; a fractional weight
//! weighs the joint in every mean. Means pool all (frame, joint) pairs of a set, weighted:
//!
//! - MPJPE   `= sum w_fj |P_fj - T_fj| / sum w_fj`, the paper's error (Eq. "Delta", no alignment);
//! - P-MPJPE: the same after a per-frame similarity Procrustes alignment of `P_f` to `T_f`
//!   (rotation, scale, translation; a reflection is never allowed), see [`align`];
//! - N-MPJPE: after a per-frame least-squares scale of `P_f` to `T_f`;
//! - PCK@150: weighted fraction of joints with MPJPE error `<= 150 mm`; AUC: the mean PCK over the
//!   31 thresholds 0, 5, ..., 150 mm;
//! - per joint: the MPJPE of each joint;
//! - velocity and acceleration errors (mm/frame, mm/frame^2) between consecutive lifted frames
//!   of one track and the truth's motion, for frames added with [`Evaluator::add_in_track`]
//!   ([`motion`]).
//!
//! All of it per sequence and overall, and per camera when the caller names each view's camera
//! ([`Evaluator::add_view`]), so that a camera that lifts badly shows. The evaluator accumulates sums only, so it takes any number
//! of frames in any number of `add` calls.

mod accum;
pub mod align;
pub mod checkpoint;
pub mod evaluate;
pub mod joints;
pub mod motion;

use std::collections::BTreeMap;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use accum::Accum;
use motion::Motion;

pub mod reference;

pub use joints::{display_name, joint_key, paper_joint_order, COCO18_NAMES, PAPER_TABLE3_LABELS};

/// The PCK threshold the summary reports, mm.
pub const PCK_THRESHOLD_MM: f64 = 150.0;
/// Thresholds of the PCK curve whose mean is the AUC: 0, 5, ..., 150 mm.
pub const AUC_STEPS: usize = 31;

/// PCK curve thresholds, mm: `AUC_STEPS` values from 0 to `PCK_THRESHOLD_MM`.
pub fn pck_thresholds() -> Vec<f64> {
    (0..AUC_STEPS).map(|i| PCK_THRESHOLD_MM * i as f64 / (AUC_STEPS - 1) as f64).collect()
}

/// Metrics of one set of frames. `None` where nothing was counted (e.g. no truth at all).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// Frames added (each view of a multi-view frame counts as one).
    pub frames: usize,
    /// Frames skipped because their truth root was missing (no root-relative truth).
    pub frames_without_root: usize,
    /// Sum of the weights of the counted (frame, joint) pairs.
    pub joint_weight: f64,
    pub mpjpe: Option<f64>,
    pub p_mpjpe: Option<f64>,
    pub n_mpjpe: Option<f64>,
    /// Fraction in [0, 1] of joints within 150 mm.
    pub pck150: Option<f64>,
    /// Mean of `pck_curve`, in [0, 1].
    pub auc: Option<f64>,
    /// PCK at each of [`pck_thresholds`].  // (AUC_STEPS)
    pub pck_curve: Vec<f64>,
    /// MPJPE of each joint in the skeleton's order; `None` for the root and unseen joints.  // (J)
    pub per_joint: Vec<Option<f64>>,
    /// Sum of the weights behind each `per_joint` value (0 for the root and unseen joints), so
    /// that a group of joints can be pooled exactly ([`Metrics::group_mpjpe`]). Absent from an
    /// `eval.json` written before it existed: empty there.  // (J)
    #[serde(default)]
    pub per_joint_weight: Vec<f64>,
    /// Mean per-joint velocity error between consecutive frames of a track, mm/frame
    /// ([`motion`]); `None` without two consecutive frames of one track (and in an `eval.json`
    /// written before it existed).
    #[serde(default)]
    pub velocity_error: Option<f64>,
    /// Mean per-joint acceleration error over three consecutive frames, mm/frame^2.
    #[serde(default)]
    pub acceleration_error: Option<f64>,
}

impl Metrics {
    /// MPJPE pooled over the (frame, joint) pairs of the `joints` named by index, weighted as the
    /// overall MPJPE is: `sum_j W_j e_j / sum_j W_j` with `W_j` the joint's weight sum and `e_j`
    /// its MPJPE. `None` when none of them was measured (or the weights are unknown).
    pub fn group_mpjpe(&self, joints: &[usize]) -> Option<f64> {
        let (mut w, mut sum) = (0.0, 0.0);
        for &j in joints {
            if let (Some(Some(e)), Some(&wj)) =
                (self.per_joint.get(j), self.per_joint_weight.get(j))
            {
                w += wj;
                sum += wj * e;
            }
        }
        (w > 0.0).then(|| sum / w)
    }
}

/// What [`Evaluator::summary`] returns; serialises to the `eval.json` of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalSummary {
    /// Joint names in the skeleton's order.  // (J)
    pub joint_names: Vec<String>,
    pub root: usize,
    /// Thresholds of every `pck_curve`, mm.  // (AUC_STEPS)
    pub pck_thresholds_mm: Vec<f64>,
    pub overall: Metrics,
    /// Per sequence, by name.
    pub sequences: BTreeMap<String, Metrics>,
    /// Per camera, by name (the views of every sequence that camera filmed); empty when the
    /// caller named no cameras, and in an `eval.json` written before it existed.
    #[serde(default)]
    pub cameras: BTreeMap<String, Metrics>,
    /// Per person of the truth (`"<sequence> #<id>"`, the truth body's id) that a predicted
    /// person was matched to, when the reference is a truth whose bodies carry ids.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub people: BTreeMap<String, Metrics>,
    /// Views of predicted people matched to no truth body (not in any metric).
    #[serde(default)]
    pub unmatched_views: usize,
    /// Truth bodies in the evaluated frames that no predicted person was matched to.
    #[serde(default)]
    pub unmatched_truth: usize,
    /// Every frame's views fused into one pose (the mean of the views' lifts turned into the
    /// world, root-relative) against the world's reference, when the evaluation fused them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fused: Option<Metrics>,
}

impl EvalSummary {
    /// Rows of a per-joint table in the paper's order (see [`paper_joint_order`]): display name and
    /// error, `None` for the root.
    pub fn per_joint_table(&self) -> Vec<(String, Option<f64>)> {
        let names: Vec<&str> = self.joint_names.iter().map(String::as_str).collect();
        paper_joint_order(&names)
            .into_iter()
            .map(|j| (display_name(names[j]), self.overall.per_joint.get(j).copied().flatten()))
            .collect()
    }

    /// The worst camera's MPJPE over the best one's, with both names; `None` with fewer than two
    /// measured cameras.
    pub fn camera_spread(&self) -> Option<CameraSpread> {
        let measured: Vec<(&String, f64)> =
            self.cameras.iter().filter_map(|(n, m)| m.mpjpe.map(|e| (n, e))).collect();
        if measured.len() < 2 {
            return None;
        }
        let best = measured.iter().min_by(|a, b| a.1.total_cmp(&b.1))?;
        let worst = measured.iter().max_by(|a, b| a.1.total_cmp(&b.1))?;
        (best.1 > 0.0).then(|| CameraSpread {
            worst: worst.0.clone(),
            worst_mpjpe: worst.1,
            best: best.0.clone(),
            best_mpjpe: best.1,
        })
    }
}

/// The cameras of an evaluation that lift worst and best ([`EvalSummary::camera_spread`]).
#[derive(Debug, Clone, PartialEq)]
pub struct CameraSpread {
    pub worst: String,
    pub worst_mpjpe: f64,
    pub best: String,
    pub best_mpjpe: f64,
}

impl CameraSpread {
    /// Worst over best MPJPE (>= 1).
    pub fn ratio(&self) -> f64 {
        self.worst_mpjpe / self.best_mpjpe
    }
}

/// Accumulates predictions and truth frame by frame; see the module doc for the metrics.
#[derive(Debug, Clone)]
pub struct Evaluator {
    joint_names: Vec<String>,
    root: usize,
    sequences: BTreeMap<String, Accum>,
    cameras: BTreeMap<String, Accum>,
    motion: Motion,
}

impl Evaluator {
    /// `joint_names` in the skeleton's order; `root` indexes the root joint (Neck for the body).
    pub fn new(joint_names: &[&str], root: usize) -> Result<Self> {
        if joint_names.len() < 2 {
            return Err(Error::size(
                "evaluator joints",
                format!("need at least 2 joints, got {}", joint_names.len()),
            ));
        }
        if root >= joint_names.len() {
            return Err(Error::size(
                "evaluator root",
                format!("root index {root} but only {} joints", joint_names.len()),
            ));
        }
        Ok(Evaluator {
            joint_names: joint_names.iter().map(|s| s.to_string()).collect(),
            root,
            sequences: BTreeMap::new(),
            cameras: BTreeMap::new(),
            motion: Motion::default(),
        })
    }

    pub fn joints(&self) -> usize {
        self.joint_names.len()
    }

    /// Adds `N` frames of `sequence`.
    ///
    /// # Shapes
    /// - `pred`:    (N, J, 3) predicted 3D, mm (absolute or root-relative: the root is subtracted)
    /// - `truth`:   (N, J, 3) ground-truth 3D in the same frame, mm
    /// - `weights`: (N, J)    truth weights, >= 0 (0 = truth missing)
    ///
    /// A frame whose truth root has weight 0 cannot be made root-relative: it is skipped and
    /// counted in `frames_without_root`.
    pub fn add(
        &mut self,
        sequence: &str,
        pred: &[f32],
        truth: &[f32],
        weights: &[f32],
    ) -> Result<()> {
        self.add_to_sequence(sequence, pred, truth, weights).map(|_| ())
    }

    /// [`Evaluator::add`] of frames that `camera` filmed: they count for the sequence, overall and
    /// for the camera.
    pub fn add_view(
        &mut self,
        sequence: &str,
        camera: &str,
        pred: &[f32],
        truth: &[f32],
        weights: &[f32],
    ) -> Result<()> {
        let acc = self.add_to_sequence(sequence, pred, truth, weights)?;
        let joints = self.joints();
        self.cameras.entry(camera.to_string()).or_insert_with(|| Accum::new(joints)).merge(&acc);
        Ok(())
    }

    /// One frame (`pred`, `truth` (J, 3), `weights` (J) as in [`Evaluator::add`]) of the track
    /// named `track`, frame number `frame`: added as [`Evaluator::add_view`] does (`camera`
    /// given) or [`Evaluator::add`] (none), with its motion against the track's frames before it
    /// ([`motion`]). The frames of one track (per camera) must come in increasing number.
    // Which frame of which track (sequence, camera, track, frame number) and its three arrays,
    // as [`Evaluator::add_view`] takes them.
    #[allow(clippy::too_many_arguments)]
    pub fn add_in_track(
        &mut self,
        sequence: &str,
        camera: Option<&str>,
        track: &str,
        frame: u32,
        pred: &[f32],
        truth: &[f32],
        weights: &[f32],
    ) -> Result<()> {
        let j = self.joints();
        if weights.len() != j {
            return Err(Error::shape(
                format!("eval weights of one frame of `{sequence}`"),
                &[j],
                &[weights.len()],
            ));
        }
        let mut acc = self.accumulate(sequence, pred, truth, weights)?;
        let key = format!("{sequence}\u{1f}{}\u{1f}{track}", camera.unwrap_or(""));
        acc.motion = self.motion.add(&key, frame, pred, truth, weights, self.root);
        self.sequences.entry(sequence.to_string()).or_insert_with(|| Accum::new(j)).merge(&acc);
        if let Some(c) = camera {
            self.cameras.entry(c.to_string()).or_insert_with(|| Accum::new(j)).merge(&acc);
        }
        Ok(())
    }

    /// The frames' sums, added to the sequence's.
    fn add_to_sequence(
        &mut self,
        sequence: &str,
        pred: &[f32],
        truth: &[f32],
        weights: &[f32],
    ) -> Result<Accum> {
        let acc = self.accumulate(sequence, pred, truth, weights)?;
        let joints = self.joints();
        self.sequences
            .entry(sequence.to_string())
            .or_insert_with(|| Accum::new(joints))
            .merge(&acc);
        Ok(acc)
    }

    /// The sums of `N` frames (shapes as in [`Evaluator::add`]).
    fn accumulate(
        &self,
        sequence: &str,
        pred: &[f32],
        truth: &[f32],
        weights: &[f32],
    ) -> Result<Accum> {
        let j = self.joints();
        if !weights.len().is_multiple_of(j) {
            return Err(Error::size(
                "eval weights",
                format!("length {} is not a multiple of J = {j}", weights.len()),
            ));
        }
        let n = weights.len() / j;
        if pred.len() != n * j * 3 {
            return Err(Error::shape(
                format!("eval prediction of `{sequence}`"),
                &[n, j, 3],
                &[pred.len()],
            ));
        }
        if truth.len() != n * j * 3 {
            return Err(Error::shape(
                format!("eval truth of `{sequence}`"),
                &[n, j, 3],
                &[truth.len()],
            ));
        }
        let mut acc = Accum::new(j);
        for f in 0..n {
            self.add_frame(
                &mut acc,
                sequence,
                f,
                &pred[f * j * 3..][..j * 3],
                &truth[f * j * 3..][..j * 3],
                &weights[f * j..][..j],
            )?;
        }
        Ok(acc)
    }

    fn add_frame(
        &self,
        acc: &mut Accum,
        seq: &str,
        f: usize,
        pred: &[f32],
        truth: &[f32],
        w: &[f32],
    ) -> Result<()> {
        let j = self.joints();
        for (k, &wk) in w.iter().enumerate() {
            if !(wk.is_finite() && wk >= 0.0) {
                return Err(Error::NonFinite {
                    what: format!(
                        "eval weights of `{seq}` frame {f} joint {k} ({})",
                        self.joint_names[k]
                    ),
                    msg: format!("weight is {wk}, expected a finite value >= 0"),
                });
            }
            let used = k == self.root || wk > 0.0;
            let p = &pred[k * 3..k * 3 + 3];
            let t = &truth[k * 3..k * 3 + 3];
            if p.iter().any(|v| !v.is_finite()) || (used && t.iter().any(|v| !v.is_finite())) {
                let which = if p.iter().any(|v| !v.is_finite()) { "prediction" } else { "truth" };
                return Err(Error::NonFinite {
                    what: format!(
                        "eval {which} of `{seq}` frame {f} joint {k} ({})",
                        self.joint_names[k]
                    ),
                    msg: format!("pred {p:?}, truth {t:?}"),
                });
            }
        }
        acc.frames += 1;
        if w[self.root] <= 0.0 {
            acc.frames_without_root += 1;
            return Ok(());
        }
        let at = |x: &[f32], k: usize| {
            Vector3::new(x[k * 3] as f64, x[k * 3 + 1] as f64, x[k * 3 + 2] as f64)
        };
        let (p_root, t_root) = (at(pred, self.root), at(truth, self.root));
        let p: Vec<Vector3<f64>> = (0..j).map(|k| at(pred, k) - p_root).collect(); // (J, 3)
        let t: Vec<Vector3<f64>> = (0..j).map(|k| at(truth, k) - t_root).collect(); // (J, 3)
                                                                                    // Error weights: the root is left out (its error is 0 by construction).
        let we: Vec<f64> = (0..j).map(|k| if k == self.root { 0.0 } else { w[k] as f64 }).collect();
        // Alignment weights: the root takes part, as in the usual P-MPJPE code (all joints).
        let wa: Vec<f64> = (0..j).map(|k| if k == self.root { 1.0 } else { w[k] as f64 }).collect();
        let aligned = align::procrustes_align(&p, &t, &wa);
        let s = align::optimal_scale(&p, &t, &we);
        let thresholds = pck_thresholds();
        for k in 0..j {
            let wk = we[k];
            if wk <= 0.0 {
                continue;
            }
            let e = (p[k] - t[k]).norm();
            acc.weight += wk;
            acc.mpjpe += wk * e;
            acc.p_mpjpe += wk * (aligned[k] - t[k]).norm();
            acc.n_mpjpe += wk * (p[k] * s - t[k]).norm();
            for (c, &th) in acc.pck.iter_mut().zip(&thresholds) {
                if e <= th {
                    *c += wk;
                }
            }
            acc.joint_weight[k] += wk;
            acc.joint_err[k] += wk * e;
        }
        Ok(())
    }

    /// Metrics per sequence and over everything added so far.
    pub fn summary(&self) -> EvalSummary {
        let mut all = Accum::new(self.joints());
        for a in self.sequences.values() {
            all.merge(a);
        }
        EvalSummary {
            joint_names: self.joint_names.clone(),
            root: self.root,
            pck_thresholds_mm: pck_thresholds(),
            overall: all.metrics(),
            sequences: self.sequences.iter().map(|(k, a)| (k.clone(), a.metrics())).collect(),
            cameras: self.cameras.iter().map(|(k, a)| (k.clone(), a.metrics())).collect(),
            people: BTreeMap::new(),
            unmatched_views: 0,
            unmatched_truth: 0,
            fused: None,
        }
    }
}
