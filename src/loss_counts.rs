//! The reduction counts of the losses (`N_M`, `N_R`, `N_S`) and the upstream gradient of each loss
//! term: the one definition that the CPU reference (`cpu::loss`) and the GPU host code
//! (`gpu::loss`) both call, so that neither backend imports the other.
//!
//! ```text
//! N_M = 3 J sum_f n_f          (n_f: real views of frame f)
//! N_R = 2 sum_s m_s sum_j v_sj (visibility-weighted)
//! N_S = 3 sum_s m_s sum_j v3_sj (3D-target-weighted)
//! ```
//! Each count is accumulated in `A` from batch values of type `E`: the CPU accumulates in its own
//! scalar type, the GPU host in f64 from the f32 batch (exact for any realistic batch).

use num_traits::Float;

use crate::loss_config::Supervision;

/// `1 / n`, or 0 when there is nothing to average (a loss over no terms is 0, not NaN).
pub fn inv_count<T: Float>(n: T) -> T {
    if n > T::zero() {
        T::one() / n
    } else {
        T::zero()
    }
}

/// `N_M = 3 J sum_f n_f`.  Shapes: `view_mask`: (F, V).
pub fn consistency_count<E: Copy, A: Float + From<E>>(view_mask: &[E], joints: usize) -> A {
    let views = view_mask.iter().fold(A::zero(), |n, &m| n + <A as From<E>>::from(m));
    count_of::<A>(3 * joints) * views
}

/// `N_R = 2 sum_s m_s sum_j v_sj`.  Shapes: `view_mask`: (F, V);  `vis`: (F, V, J).
pub fn reprojection_count<E: Copy, A: Float + From<E>>(
    view_mask: &[E],
    vis: &[E],
    joints: usize,
) -> A {
    count_of::<A>(2) * weighted_count(view_mask, vis, joints)
}

/// `N_S = 3 sum_s m_s sum_j v3_sj`.  Shapes: `view_mask`: (F, V);  `target_w`: (F, V, J).
pub fn strong_count<E: Copy, A: Float + From<E>>(
    view_mask: &[E],
    target_w: &[E],
    joints: usize,
) -> A {
    count_of::<A>(3) * weighted_count(view_mask, target_w, joints)
}

/// `sum_s m_s sum_j w_sj` over a batch, samples in order, joints in order.
fn weighted_count<E: Copy, A: Float + From<E>>(view_mask: &[E], weight: &[E], joints: usize) -> A {
    let mut n = A::zero();
    for (s, &m) in view_mask.iter().enumerate() {
        for j in 0..joints {
            n = n + <A as From<E>>::from(m) * <A as From<E>>::from(weight[s * joints + j]);
        }
    }
    n
}

/// A small integer factor of a count, exactly.
fn count_of<A: Float>(k: usize) -> A {
    <A as num_traits::NumCast>::from(k).expect("a count factor is a small integer")
}

/// `L = lambda L_M + (1 - lambda) L_R`: `(dL/dL_M, dL/dL_R) = (lambda dl, (1 - lambda) dl)`.
pub fn total_backward<T: Float>(lambda: T, dl: T) -> (T, T) {
    (lambda * dl, (T::one() - lambda) * dl)
}

/// `(dL/dL_M, dL/dL_R, dL/dL_S)` for `dL/dL = 1`: weak supervision optimises
/// `lambda L_M + (1 - lambda) L_R`, strong supervision `L_S`.
pub fn term_gradients<T: Float>(supervision: Supervision, lambda: T) -> (T, T, T) {
    match supervision {
        Supervision::Weak => {
            let (dl_m, dl_r) = total_backward(lambda, T::one());
            (dl_m, dl_r, T::zero())
        }
        Supervision::Strong => (T::zero(), T::zero(), T::one()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_follow_their_formulas() {
        // 2 frames x 2 views, the last view padding; 3 joints.
        let mask = [1.0f32, 1.0, 1.0, 0.0];
        let vis = [1.0f32, 0.0, 1.0, 1.0, 1.0, 1.0, 0.5, 0.5, 0.5, 1.0, 1.0, 1.0];
        assert_eq!(consistency_count::<f32, f64>(&mask, 3), 27.0);
        assert_eq!(reprojection_count::<f32, f64>(&mask, &vis, 3), 2.0 * (2.0 + 3.0 + 1.5));
        assert_eq!(strong_count::<f32, f32>(&mask, &vis, 3), 3.0 * 6.5);
        assert_eq!(inv_count(0.0f64), 0.0);
        assert_eq!(inv_count(4.0f32), 0.25);
    }

    #[test]
    fn term_gradients_weight_the_optimised_terms() {
        assert_eq!(term_gradients(Supervision::Weak, 0.75f32), (0.75, 0.25, 0.0));
        assert_eq!(term_gradients(Supervision::Strong, 0.75f32), (0.0, 0.0, 1.0));
    }
}
