//! Batch normalisation over the batch dimension of a (B, H) matrix.
//!
//! Training: `xhat = (x - mean) / sqrt(var + eps)` with the batch's mean and biased variance,
//! `y = gamma xhat + beta`; the running averages move by `momentum` towards the batch mean and the
//! unbiased variance (PyTorch's convention). Evaluation uses the running averages.
//! Backward: `dgamma = sum dy xhat`, `dbeta = sum dy`,
//! `dx = gamma invstd / B (B dy - sum dy - xhat sum dy xhat)`.
//!
//! # Shapes
//! x, y, xhat, dy, dx (B, H); gamma, beta, dgamma, dbeta (H); stats (2, H) = [mean; invstd];
//! running (2, H) = [mean; var].

use crate::cpu::par::{for_element_blocks, for_row_blocks, for_row_blocks_of};

// Every per-feature sum runs over the rows in row order, whichever thread holds the feature, so
// the statistics do not depend on the thread count (`cpu::par`). The loops go row by row so that
// they read the (B, H) buffers in memory order.

/// `sum[f] = sum over rows b of term(p[b, f], q[b, f], c[f])` for every feature f, in row order;
/// p, q (B, H), c (H). A term that needs fewer inputs ignores the rest (callers pass `p` again).
fn feature_sums(rows: usize, h: usize, p: &[f32], q: &[f32], c: &[f32], sum: &mut [f32], term: impl Fn(f32, f32, f32) -> f32 + Sync) {
    for_element_blocks(sum, 2 * rows, |first, sum| {
        sum.fill(0.0);
        let c = &c[first..][..sum.len()];
        for b in 0..rows {
            // Row slices zipped, so the loop over features vectorises (each sum still runs over
            // the rows in order).
            let (p, q) = (&p[b * h + first..][..sum.len()], &q[b * h + first..][..sum.len()]);
            for (((s, &p), &q), &c) in sum.iter_mut().zip(p).zip(q).zip(c) {
                *s += term(p, q, c);
            }
        }
    });
}

/// Training forward; writes `y`, `xhat`, `stats` and updates `running`.
#[allow(clippy::too_many_arguments)]
pub fn batchnorm_forward_train(
    x: &[f32],
    gamma: &[f32],
    beta: &[f32],
    rows: usize,
    h: usize,
    eps: f32,
    momentum: f32,
    y: &mut [f32],
    xhat: &mut [f32],
    stats: &mut [f32],
    running: &mut [f32],
) {
    let mut mean = vec![0.0f32; h];
    feature_sums(rows, h, x, x, gamma, &mut mean, |x, _, _| x);
    for m in &mut mean {
        *m /= rows as f32;
    }
    let mut ss = vec![0.0f32; h];
    feature_sums(rows, h, x, x, &mean, &mut ss, |x, _, mean| {
        let d = x - mean;
        d * d
    });
    for f in 0..h {
        let var = ss[f] / rows as f32;
        stats[f] = mean[f];
        stats[h + f] = 1.0 / (var + eps).sqrt();
        let unbiased = if rows > 1 { ss[f] / (rows - 1) as f32 } else { var };
        running[f] = (1.0 - momentum) * running[f] + momentum * mean[f];
        running[h + f] = (1.0 - momentum) * running[h + f] + momentum * unbiased;
    }
    let stats = &*stats;
    for_row_blocks_of([&mut y[..rows * h], &mut xhat[..rows * h]], h, 4 * h, |first, [y, xhat]| {
        for (r, (y, xhat)) in y.chunks_exact_mut(h).zip(xhat.chunks_exact_mut(h)).enumerate() {
            let x = &x[(first + r) * h..][..h];
            for f in 0..h {
                xhat[f] = (x[f] - stats[f]) * stats[h + f];
                y[f] = gamma[f] * xhat[f] + beta[f];
            }
        }
    });
}

/// Evaluation forward with the running averages.
#[allow(clippy::too_many_arguments)]
pub fn batchnorm_forward_eval(x: &[f32], gamma: &[f32], beta: &[f32], running: &[f32], rows: usize, h: usize, eps: f32, y: &mut [f32]) {
    let invstd: Vec<f32> = (0..h).map(|f| 1.0 / (running[h + f] + eps).sqrt()).collect();
    for_row_blocks(&mut y[..rows * h], h, 4 * h, |first, y| {
        for (r, y) in y.chunks_exact_mut(h).enumerate() {
            let x = &x[(first + r) * h..][..h];
            for f in 0..h {
                y[f] = gamma[f] * (x[f] - running[f]) * invstd[f] + beta[f];
            }
        }
    });
}

/// Backward of the training forward.
#[allow(clippy::too_many_arguments)]
pub fn batchnorm_backward(
    dy: &[f32],
    xhat: &[f32],
    gamma: &[f32],
    stats: &[f32],
    rows: usize,
    h: usize,
    dx: &mut [f32],
    dgamma: &mut [f32],
    dbeta: &mut [f32],
) {
    let n = rows as f32;
    feature_sums(rows, h, dy, dy, gamma, dbeta, |dy, _, _| dy);
    feature_sums(rows, h, dy, xhat, gamma, dgamma, |dy, xhat, _| dy * xhat);
    let (sum_dy, sum_dy_xhat) = (&*dbeta, &*dgamma);
    let k: Vec<f32> = (0..h).map(|f| gamma[f] * stats[h + f] / n).collect();
    for_row_blocks(&mut dx[..rows * h], h, 5 * h, |first, dx| {
        for (r, dx) in dx.chunks_exact_mut(h).enumerate() {
            let i = (first + r) * h;
            let (dy, xhat) = (&dy[i..][..h], &xhat[i..][..h]);
            for f in 0..h {
                dx[f] = k[f] * (n * dy[f] - sum_dy[f] - xhat[f] * sum_dy_xhat[f]);
            }
        }
    });
}
