//! Which views to believe for one joint (module docs of [`super`], step 1): every pair of views
//! whose rays meet at a usable parallax angle proposes the midpoint of its rays; each proposal's inliers
//! are the views that re-project within `outlier_px` of it; the proposal with the most inliers
//! wins, ties going to the lowest truncated residual `sum_i min(e_i, outlier_px)`.
//!
//! Confidences play no part here: a confident view that no other view agrees with is outvoted,
//! as a wrong detection with a normal-looking confidence must be.

use super::solve::{ray_midpoint, Obs};
use super::TriangulateOptions;

/// The inliers of the best two-view hypothesis (indices into `obs`, increasing), or `None`
/// when no pair of views has rays that meet at `min_ray_angle_deg` or more in front of both.
pub(super) fn best_inliers(obs: &[Obs], opts: &TriangulateOptions) -> Option<Vec<usize>> {
    // (inlier count, truncated residual, inliers)
    let mut best: Option<(usize, f64, Vec<usize>)> = None;
    let mut inliers = Vec::with_capacity(obs.len());
    for i in 0..obs.len() {
        for j in i + 1..obs.len() {
            if obs[i].parallax_deg(&obs[j]) < opts.min_ray_angle_deg {
                continue;
            }
            let Some(x) = ray_midpoint(&obs[i], &obs[j]) else { continue };
            inliers.clear();
            let mut robust = 0.0;
            for (k, o) in obs.iter().enumerate() {
                let e = o.error(&x).unwrap_or(f64::INFINITY);
                if e <= opts.outlier_px {
                    inliers.push(k);
                }
                robust += e.min(opts.outlier_px);
            }
            let better = match &best {
                None => true,
                Some((n, r, _)) => inliers.len() > *n || (inliers.len() == *n && robust < *r),
            };
            if better {
                best = Some((inliers.len(), robust, inliers.clone()));
            }
        }
    }
    best.map(|(_, _, inl)| inl)
}

/// The largest parallax angle (see `Obs::parallax_deg`) between any two of the views `kept`,
/// degrees in [0, 90].
pub(super) fn best_parallax_deg(obs: &[Obs], kept: &[usize]) -> f64 {
    let mut widest: f64 = 0.0;
    for (a, &i) in kept.iter().enumerate() {
        for &j in &kept[a + 1..] {
            widest = widest.max(obs[i].parallax_deg(&obs[j]));
        }
    }
    widest
}
