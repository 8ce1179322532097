//! The weighted sums behind [`Metrics`]: what an [`super::Evaluator`] accumulates per sequence
//! and per camera, merged into the overall sums.

use super::motion::MotionSums;
use super::{Metrics, AUC_STEPS};

/// Weighted sums of one set of frames (a sequence, or everything).
#[derive(Debug, Clone)]
pub(super) struct Accum {
    pub(super) frames: usize,
    pub(super) frames_without_root: usize,
    /// `sum w` over counted (frame, joint) pairs.
    pub(super) weight: f64,
    pub(super) mpjpe: f64,
    pub(super) p_mpjpe: f64,
    pub(super) n_mpjpe: f64,
    /// `sum w [e <= threshold_k]` per PCK threshold.  // (AUC_STEPS)
    pub(super) pck: Vec<f64>,
    /// `sum w` and `sum w e` per joint.  // (J), (J)
    pub(super) joint_weight: Vec<f64>,
    pub(super) joint_err: Vec<f64>,
    pub(super) motion: MotionSums,
}

impl Accum {
    pub(super) fn new(joints: usize) -> Self {
        Accum {
            frames: 0,
            frames_without_root: 0,
            weight: 0.0,
            mpjpe: 0.0,
            p_mpjpe: 0.0,
            n_mpjpe: 0.0,
            pck: vec![0.0; AUC_STEPS],
            joint_weight: vec![0.0; joints],
            joint_err: vec![0.0; joints],
            motion: MotionSums::default(),
        }
    }

    pub(super) fn merge(&mut self, o: &Accum) {
        self.frames += o.frames;
        self.frames_without_root += o.frames_without_root;
        self.weight += o.weight;
        self.mpjpe += o.mpjpe;
        self.p_mpjpe += o.p_mpjpe;
        self.n_mpjpe += o.n_mpjpe;
        for (a, b) in self.pck.iter_mut().zip(&o.pck) {
            *a += b;
        }
        for j in 0..self.joint_err.len() {
            self.joint_weight[j] += o.joint_weight[j];
            self.joint_err[j] += o.joint_err[j];
        }
        self.motion.merge(&o.motion);
    }

    pub(super) fn metrics(&self) -> Metrics {
        let mean = |s: f64| if self.weight > 0.0 { Some(s / self.weight) } else { None };
        let curve: Vec<f64> = self.pck.iter().map(|&c| mean(c).unwrap_or(0.0)).collect();
        Metrics {
            frames: self.frames,
            frames_without_root: self.frames_without_root,
            joint_weight: self.weight,
            mpjpe: mean(self.mpjpe),
            p_mpjpe: mean(self.p_mpjpe),
            n_mpjpe: mean(self.n_mpjpe),
            pck150: mean(self.pck[AUC_STEPS - 1]),
            auc: if self.weight > 0.0 {
                Some(curve.iter().sum::<f64>() / AUC_STEPS as f64)
            } else {
                None
            },
            pck_curve: curve,
            per_joint: (0..self.joint_err.len())
                .map(|j| {
                    (self.joint_weight[j] > 0.0).then(|| self.joint_err[j] / self.joint_weight[j])
                })
                .collect(),
            per_joint_weight: self.joint_weight.clone(),
            velocity_error: self.motion.velocity_error(),
            acceleration_error: self.motion.acceleration_error(),
        }
    }
}
