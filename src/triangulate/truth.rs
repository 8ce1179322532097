//! Error of a triangulation against the dataset's 3D truth, with the tail that matters for
//! training targets: the 99th percentile, the maximum, and the joints placed far off.

use serde::Serialize;

use crate::data::frame::Dataset;

/// A triangulated joint farther than this from the truth is counted as placed far off, mm.
pub const FAR_MM: f64 = 300.0;

/// A view whose detection lies within this of the truth's projection counts as a correct view
/// of that joint, px (about twice a real detector's median error of 6-14 px).
pub const CORRECT_VIEW_PX: f32 = 30.0;

/// Error of the triangulation against the dataset's 3D truth.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TruthError {
    /// Mean Euclidean distance over every joint present in both, mm.
    pub mean_mm: f64,
    /// Median of the same distances, mm.
    pub median_mm: f64,
    /// 99th percentile, mm.
    pub p99_mm: f64,
    /// Largest, mm.
    pub max_mm: f64,
    /// Joints farther than [`FAR_MM`] from the truth.
    pub far: usize,
    /// Of those, the ones that three or more correct views ([`CORRECT_VIEW_PX`]) saw.
    pub far_seen_by_3_correct: usize,
    /// Mean per joint, mm (`None` where no frame has the joint in both), (J).
    pub per_joint_mm: Vec<Option<f64>>,
    /// Number of joint comparisons.
    pub count: usize,
    /// Number of frames with truth.
    pub frames: usize,
}

/// Compares `triangulated` with `truth` over the whole dataset; `None` without any truth.
pub fn error_vs_truth(data: &Dataset) -> Option<TruthError> {
    let j = data.joints();
    let mut sum = vec![0.0f64; j];
    let mut n = vec![0usize; j];
    let mut all = Vec::new();
    let (mut frames, mut far, mut far_seen) = (0, 0, 0);
    for seq in &data.sequences {
        for f in &seq.frames {
            let (Some(t), Some(e)) = (&f.truth, &f.triangulated) else { continue };
            frames += 1;
            for k in 0..j {
                if !(t.has(k) && e.has(k)) {
                    continue;
                }
                let d = (t.joints[k] - e.joints[k]).length() as f64;
                sum[k] += d;
                n[k] += 1;
                all.push(d);
                if d > FAR_MM {
                    far += 1;
                    let correct = f
                        .views
                        .iter()
                        .filter(|v| v.vis[k] > 0.0)
                        .filter(|v| {
                            seq.cameras[v.camera]
                                .project_pinhole(t.joints[k])
                                .is_some_and(|p| (p - v.joints[k]).length() <= CORRECT_VIEW_PX)
                        })
                        .count();
                    far_seen += (correct >= 3) as usize;
                }
            }
        }
    }
    if all.is_empty() {
        return None;
    }
    all.sort_by(|a, b| a.total_cmp(b));
    Some(TruthError {
        mean_mm: all.iter().sum::<f64>() / all.len() as f64,
        median_mm: all[all.len() / 2],
        p99_mm: all[((all.len() as f64 * 0.99) as usize).min(all.len() - 1)],
        max_mm: all[all.len() - 1],
        far,
        far_seen_by_3_correct: far_seen,
        per_joint_mm: sum.iter().zip(&n).map(|(s, &c)| (c > 0).then(|| s / c as f64)).collect(),
        count: all.len(),
        frames,
    })
}
