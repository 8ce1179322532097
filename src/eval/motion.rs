//! Smoothness of lifted motion: how the lifts of consecutive frames of one track move, against
//! how the truth moves (VideoPose3D's MPJVE, and the acceleration error of the video lifting
//! literature).
//!
//! For frames `n - 1`, `n` (and `n + 1`) of one track seen by one camera (or fused over the
//! views), poses root-relative (`P_n`, `T_n`: (J, 3), mm), every joint but the root:
//!
//! ```text
//! velocity error      = sum_j w_j |(P_n - P_{n-1}) - (T_n - T_{n-1})| / sum_j w_j                 mm/frame
//! acceleration error  = sum_j w_j |(P_{n+1} - 2 P_n + P_{n-1}) - (T_{n+1} - 2 T_n + T_{n-1})| / sum_j w_j   mm/frame^2
//! ```
//!
//! pooled over every pair (triple) of consecutive frame numbers, `w_j` the smallest truth weight
//! of the joint over the frames taken. A frame whose truth root is missing, or that was not
//! lifted, breaks the chain: no pair or triple spans it. A lift that jitters from frame to frame
//! has a large acceleration error even when each frame's MPJPE is small.

use std::collections::HashMap;

/// Weighted sums of velocity and acceleration errors.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MotionSums {
    pub velocity_weight: f64,
    pub velocity: f64,
    pub acceleration_weight: f64,
    pub acceleration: f64,
}

impl MotionSums {
    pub fn merge(&mut self, o: &MotionSums) {
        self.velocity_weight += o.velocity_weight;
        self.velocity += o.velocity;
        self.acceleration_weight += o.acceleration_weight;
        self.acceleration += o.acceleration;
    }

    /// Mean velocity error, mm/frame; `None` without a pair of consecutive frames.
    pub fn velocity_error(&self) -> Option<f64> {
        (self.velocity_weight > 0.0).then(|| self.velocity / self.velocity_weight)
    }

    /// Mean acceleration error, mm/frame^2; `None` without three consecutive frames.
    pub fn acceleration_error(&self) -> Option<f64> {
        (self.acceleration_weight > 0.0).then(|| self.acceleration / self.acceleration_weight)
    }
}

/// One frame of a track: its number, root-relative prediction and truth (J, 3), truth weights
/// (J) with the root's set to 0.
#[derive(Debug, Clone)]
struct Seen {
    frame: u32,
    pred: Vec<[f64; 3]>,
    truth: Vec<[f64; 3]>,
    w: Vec<f64>,
}

/// The last two frames of every track (keyed by the caller), to difference against.
#[derive(Debug, Clone, Default)]
pub struct Motion {
    last: HashMap<String, [Option<Seen>; 2]>,
}

impl Motion {
    /// Frame `frame` of track `key`: `pred`, `truth` (J, 3) flat, mm (the root is subtracted
    /// here), `w` (J) truth weights, `root` the root joint. Frames of one track must come in
    /// increasing number. Returns what it adds to the sums (module docs).
    pub fn add(
        &mut self,
        key: &str,
        frame: u32,
        pred: &[f32],
        truth: &[f32],
        w: &[f32],
        root: usize,
    ) -> MotionSums {
        let hist = self.last.entry(key.to_string()).or_default();
        if w[root] <= 0.0 {
            *hist = [None, None];
            return MotionSums::default();
        }
        let rel = |x: &[f32]| -> Vec<[f64; 3]> {
            let r = &x[3 * root..3 * root + 3];
            x.chunks_exact(3).map(|p| [0, 1, 2].map(|c| p[c] as f64 - r[c] as f64)).collect()
        };
        let weights =
            w.iter().enumerate().map(|(j, &wj)| if j == root { 0.0 } else { wj as f64 }).collect();
        let now = Seen { frame, pred: rel(pred), truth: rel(truth), w: weights };
        let mut sums = MotionSums::default();
        let [older, prev] = std::mem::take(hist);
        let prev = prev.filter(|p| p.frame + 1 == frame);
        let older = older.filter(|o| prev.is_some() && o.frame + 2 == frame);
        if let Some(p) = &prev {
            for j in 0..now.w.len() {
                let wj = now.w[j].min(p.w[j]);
                if wj > 0.0 {
                    let e = norm3(|c| {
                        (now.pred[j][c] - p.pred[j][c]) - (now.truth[j][c] - p.truth[j][c])
                    });
                    sums.velocity_weight += wj;
                    sums.velocity += wj * e;
                }
            }
            if let Some(o) = &older {
                for j in 0..now.w.len() {
                    let wj = now.w[j].min(p.w[j]).min(o.w[j]);
                    if wj > 0.0 {
                        let accel = |x: &Seen, y: &Seen, z: &Seen, c: usize, truth: bool| {
                            let at = |s: &Seen| if truth { s.truth[j][c] } else { s.pred[j][c] };
                            at(x) - 2.0 * at(y) + at(z)
                        };
                        let e = norm3(|c| accel(&now, p, o, c, false) - accel(&now, p, o, c, true));
                        sums.acceleration_weight += wj;
                        sums.acceleration += wj * e;
                    }
                }
            }
        }
        *hist = [prev, Some(now)];
        sums
    }
}

fn norm3(f: impl Fn(usize) -> f64) -> f64 {
    (f(0) * f(0) + f(1) * f(1) + f(2) * f(2)).sqrt()
}
