//! Per-frame alignments of a predicted pose to its truth, for P-MPJPE and N-MPJPE.
//!
//! Both work in f64 on `J x 3` poses with a weight per joint (0 = joint not used). They never
//! fail: a degenerate pose (all joints at one point, fewer than three joints) gives scale 0, i.e.
//! every aligned joint lands on the truth's weighted centroid (P-MPJPE) or the origin (N-MPJPE),
//! which is the least-squares answer for such input and keeps the metric finite.

use nalgebra::{Matrix3, Vector3};

/// Similarity Procrustes (Umeyama 1991): the `s, R, b` minimising
/// `sum_j w_j |s R p_j + b - t_j|^2` with `R` a proper rotation (`det R = +1`).
///
/// With centred points `p'_j = p_j - mu_p`, `t'_j = t_j - mu_t` (weighted means),
/// `M = sum_j w_j t'_j p'_j^T = U D V^T`, `S = diag(1, 1, sign(det U det V))`:
/// `R = U S V^T`, `s = tr(D S) / sum_j w_j |p'_j|^2`, `b = mu_t - s R mu_p`.
/// `S` is the reflection fix: when the best orthogonal map is a reflection, the singular vector of
/// the smallest singular value is flipped, so a mirrored pose is *not* aligned away.
///
/// Returns the aligned prediction `s R p_j + b` for every joint.
pub fn procrustes_align(
    pred: &[Vector3<f64>],
    truth: &[Vector3<f64>],
    w: &[f64],
) -> Vec<Vector3<f64>> {
    // Joints of weight 0 are skipped, not multiplied by 0: their truth may be anything (NaN).
    let used = || pred.iter().zip(truth).zip(w).filter(|(_, &wj)| wj > 0.0);
    let wsum: f64 = used().map(|(_, &wj)| wj).sum();
    if wsum <= 0.0 {
        return pred.to_vec();
    }
    let mu_p = used().map(|((p, _), &wj)| p * wj).sum::<Vector3<f64>>() / wsum;
    let mu_t = used().map(|((_, t), &wj)| t * wj).sum::<Vector3<f64>>() / wsum;
    let mut m = Matrix3::zeros();
    let mut var_p = 0.0;
    for ((p, t), &wj) in used() {
        let (pc, tc) = (p - mu_p, t - mu_t);
        m += (tc * pc.transpose()) * wj;
        var_p += wj * pc.norm_squared();
    }
    // Relative threshold: a prediction collapsed to a point has no rotation to find.
    let scale_ref = mu_p.norm_squared().max(1.0) * wsum;
    if var_p <= 1e-18 * scale_ref {
        return pred.iter().map(|_| mu_t).collect();
    }
    let svd = m.svd(true, true);
    let (u, v_t) = (svd.u.expect("svd computes U"), svd.v_t.expect("svd computes V^T"));
    let mut d = svd.singular_values;
    let mut s_fix = Matrix3::identity();
    if (u.determinant() * v_t.determinant()) < 0.0 {
        // Flip the direction of the smallest singular value (nalgebra's `svd` sorts descending,
        // but find it explicitly rather than rely on that).
        let k = (0..3).min_by(|&a, &b| d[a].total_cmp(&d[b])).unwrap_or(2);
        s_fix[(k, k)] = -1.0;
        d[k] = -d[k];
    }
    let r = u * s_fix * v_t;
    let s = d.sum() / var_p;
    let b = mu_t - r * mu_p * s;
    pred.iter().map(|p| r * p * s + b).collect()
}

/// Least-squares scale (N-MPJPE, Rhodin et al. 2018): `s = sum_j w_j <p_j, t_j> / sum_j w_j |p_j|^2`
/// minimises `sum_j w_j |s p_j - t_j|^2`; poses are root-relative, so no translation. Returns `s`.
pub fn optimal_scale(pred: &[Vector3<f64>], truth: &[Vector3<f64>], w: &[f64]) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for ((p, t), &wj) in pred.iter().zip(truth).zip(w).filter(|(_, &wj)| wj > 0.0) {
        num += wj * p.dot(t);
        den += wj * p.norm_squared();
    }
    if den > 0.0 {
        num / den
    } else {
        0.0
    }
}
