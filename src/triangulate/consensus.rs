//! Which views to believe for one joint (module docs of [`super`], step 1): every pair of views
//! whose rays meet at a usable parallax angle proposes the midpoint of its rays; each proposal's inliers
//! are the views that re-project within `outlier_px` of it; the proposal with the most inliers
//! wins, ties going to the lowest truncated residual `sum_i min(e_i, outlier_px)` -- unless the
//! tied hypotheses have different inliers that place the joint far apart, in which case the
//! joint is ambiguous and missing (with four cameras in two opposite pairs, three views of which
//! one is wrong can fit as well as the three right ones).
//!
//! Confidences play no part here: a confident view that no other view agrees with is outvoted,
//! as a wrong detection with a normal-looking confidence must be.

use super::solve::{linear, ray_midpoint, Obs, Weights};
use super::TriangulateOptions;

/// What the hypotheses say about one joint.
pub(super) enum Vote {
    /// The inliers of the best hypothesis (indices into `obs`, increasing).
    Inliers(Vec<usize>),
    /// No pair of views has rays that meet at `min_ray_angle_deg` or more in front of both.
    NoPair,
    /// Two hypotheses with as many inliers as any other, and different inliers, place the joint
    /// more than `AMBIGUOUS_MM` apart: the views support two answers, so neither is believed.
    Ambiguous,
}

/// Two equally supported answers farther apart than this make a joint ambiguous, mm: the error
/// that `truth::FAR_MM` counts as a joint placed far off. (150 mm lost twice as many joints on
/// the 4-camera bench, half of them good, for 7 % fewer far ones: docs/triangulation.md.)
pub(super) const AMBIGUOUS_MM: f64 = 300.0;

/// The vote of every usable pair of views (module docs above).
pub(super) fn best_inliers(obs: &[Obs], opts: &TriangulateOptions) -> Vote {
    // (inlier count, truncated residual, inliers) of every hypothesis with the top count
    let mut top: Vec<(f64, Vec<usize>)> = Vec::new();
    let mut top_count = 0;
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
            if inliers.len() > top_count {
                top_count = inliers.len();
                top.clear();
            }
            if inliers.len() == top_count {
                match top.iter_mut().find(|(_, inl)| *inl == inliers) {
                    Some(same) => same.0 = same.0.min(robust),
                    None => top.push((robust, inliers.clone())),
                }
            }
            if top_count == obs.len() && top.len() == 1 {
                // every view agrees: no other hypothesis can have more support or other inliers
                // (the residual tie-break would only pick among midpoints of the same views)
                return Vote::Inliers(top.pop().expect("one hypothesis").1);
            }
        }
    }
    if top.is_empty() {
        return Vote::NoPair;
    }
    if top.len() > 1 {
        // different inlier sets with the same support: do they give the same joint?
        let points: Vec<_> = top
            .iter()
            .filter_map(|(_, inl)| {
                linear(&inl.iter().map(|&k| &obs[k]).collect::<Vec<_>>(), Weights::Equal)
            })
            .collect();
        let spread = points
            .iter()
            .flat_map(|a| points.iter().map(move |b| (a - b).norm()))
            .fold(0.0, f64::max);
        if spread > AMBIGUOUS_MM {
            return Vote::Ambiguous;
        }
    }
    let best = top.into_iter().min_by(|a, b| a.0.total_cmp(&b.0)).expect("top is not empty");
    Vote::Inliers(best.1)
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
