//! Batch normalisation over the batch dimension of a (B, H) matrix.
//!
//! Training: the statistics are over the batch's real rows only: with row weights m_b in {0, 1}
//! (`row_mask`, the batch's `view_mask`; `None`: every row is real) and n = sum m_b >= 1,
//! `mean = sum m x / n`, `var = sum m (x - mean)^2 / n`; every row, padding included, is
//! normalised with them: `xhat = (x - mean) / sqrt(var + eps)`, `y = gamma xhat + beta`. The
//! running averages move by `momentum` towards the mean and the unbiased variance
//! `sum m (x - mean)^2 / (n - 1)` (PyTorch's convention, with B replaced by n). Evaluation uses
//! the running averages.
//! Frozen (training a trained network on small, homogeneous batches: `Backend::set_frozen_batchnorm`):
//! the training forward normalises with the running averages, `xhat = (x - rmean) / sqrt(rvar +
//! eps)`, as evaluation does, and leaves them unchanged; per feature it is a fixed affine map, so
//! its backward is `dgamma = sum dy xhat`, `dbeta = sum dy`, `dx = gamma invstd dy` on every row.
//! Backward (sums over every row): `dgamma = sum dy xhat`, `dbeta = sum dy`,
//! `dx = gamma invstd / n (n dy - m (sum dy + xhat sum dy xhat))`, computed as
//! `gamma invstd / n (n dy - sum dy - xhat sum dy xhat)` on a real row and `gamma invstd dy` on a
//! padding row (docs/maths.md derives it).
//!
//! # Shapes
//! x, y, xhat, dy, dx (B, H); row_mask (B); gamma, beta, dgamma, dbeta (H);
//! stats (2, H) = [mean; invstd]; running (2, H) = [mean; var].

use crate::cpu::par::{for_element_blocks, for_row_blocks, for_row_blocks_of};
use crate::model::{BN_EPS, BN_MOMENTUM};

/// One batch norm's sizes and constants: `rows` (B) of `h` (H) features, `eps`, and the
/// running averages' `momentum` (read by the training forward only).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BatchNorm {
    pub rows: usize,
    pub h: usize,
    pub eps: f32,
    pub momentum: f32,
}

impl BatchNorm {
    /// `rows` x `h` with the network's constants ([`BN_EPS`], [`BN_MOMENTUM`]).
    pub fn new(rows: usize, h: usize) -> Self {
        BatchNorm { rows, h, eps: BN_EPS, momentum: BN_MOMENTUM }
    }
}

/// gamma and beta (H each).
#[derive(Debug, Clone, Copy)]
pub struct Affine<'a> {
    pub gamma: &'a [f32],
    pub beta: &'a [f32],
}

/// What a training forward writes for its backward: y, xhat (B, H) and stats (2, H) =
/// [mean; invstd].
pub struct Normalised<'a> {
    pub y: &'a mut [f32],
    pub xhat: &'a mut [f32],
    pub stats: &'a mut [f32],
}

/// What a backward writes: dx (B, H), dgamma and dbeta (H).
pub struct BnGrads<'a> {
    pub dx: &'a mut [f32],
    pub dgamma: &'a mut [f32],
    pub dbeta: &'a mut [f32],
}

// Every per-feature sum runs over the rows in row order, whichever thread holds the feature, so
// the statistics do not depend on the thread count (`cpu::par`). The loops go row by row so that
// they read the (B, H) buffers in memory order.

/// Whether row `b` is a real row of `row_mask` (B) (`None`: every row is).
fn is_real(row_mask: Option<&[f32]>, b: usize) -> bool {
    row_mask.is_none_or(|m| m[b] != 0.0)
}

/// The number of real rows of `row_mask` (B), as the divisor of the statistics. Panics on a batch
/// without one (the backends reject it first, `backend::check_row_mask`).
fn real_rows(row_mask: Option<&[f32]>, rows: usize) -> usize {
    let n = (0..rows).filter(|&b| is_real(row_mask, b)).count();
    assert!(n > 0, "batch norm over {rows} rows of which none is a real row");
    n
}

/// `sum[f] = sum over the rows b that `keep` of term(p[b, f], q[b, f], c[f])` for every feature
/// f, in row order; p, q (B, H), c (H). A term that needs fewer inputs ignores the rest (callers
/// pass `p` again).
fn feature_sums(
    bn: BatchNorm,
    keep: impl Fn(usize) -> bool + Sync,
    (p, q, c): (&[f32], &[f32], &[f32]),
    sum: &mut [f32],
    term: impl Fn(f32, f32, f32) -> f32 + Sync,
) {
    let BatchNorm { rows, h, .. } = bn;
    for_element_blocks(sum, 2 * rows, |first, sum| {
        sum.fill(0.0);
        let c = &c[first..][..sum.len()];
        for b in (0..rows).filter(|&b| keep(b)) {
            // Row slices zipped, so the loop over features vectorises (each sum still runs over
            // the rows in order).
            let (p, q) = (&p[b * h + first..][..sum.len()], &q[b * h + first..][..sum.len()]);
            for (((s, &p), &q), &c) in sum.iter_mut().zip(p).zip(q).zip(c) {
                *s += term(p, q, c);
            }
        }
    });
}

/// Training forward with the statistics of the rows that `row_mask` marks real (`None`: every
/// row); writes `out` and updates `running`.
pub fn batchnorm_forward_train(
    bn: BatchNorm,
    x: &[f32],
    row_mask: Option<&[f32]>,
    affine: Affine,
    out: Normalised,
    running: &mut [f32],
) {
    let BatchNorm { rows, h, eps, momentum } = bn;
    let stats = out.stats;
    let n = real_rows(row_mask, rows);
    let real = |b| is_real(row_mask, b);
    let mut mean = vec![0.0f32; h];
    feature_sums(bn, real, (x, x, affine.gamma), &mut mean, |x, _, _| x);
    for m in &mut mean {
        *m /= n as f32;
    }
    let mut ss = vec![0.0f32; h];
    feature_sums(bn, real, (x, x, &mean), &mut ss, |x, _, mean| {
        let d = x - mean;
        d * d
    });
    for f in 0..h {
        let var = ss[f] / n as f32;
        stats[f] = mean[f];
        stats[h + f] = 1.0 / (var + eps).sqrt();
        let unbiased = if n > 1 { ss[f] / (n - 1) as f32 } else { var };
        running[f] = (1.0 - momentum) * running[f] + momentum * mean[f];
        running[h + f] = (1.0 - momentum) * running[h + f] + momentum * unbiased;
    }
    normalise(bn, x, affine, stats, out.y, out.xhat);
}

/// `xhat = (x - mean) invstd`, `y = gamma xhat + beta` on every row, with `stats` (2, H) =
/// [mean; invstd]: the training forwards' last pass.
fn normalise(
    bn: BatchNorm,
    x: &[f32],
    Affine { gamma, beta }: Affine,
    stats: &[f32],
    y: &mut [f32],
    xhat: &mut [f32],
) {
    let BatchNorm { rows, h, .. } = bn;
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
pub fn batchnorm_forward_eval(
    bn: BatchNorm,
    x: &[f32],
    Affine { gamma, beta }: Affine,
    running: &[f32],
    y: &mut [f32],
) {
    let BatchNorm { rows, h, eps, .. } = bn;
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

/// Frozen training forward: the running averages normalise (as in evaluation) and stay as they
/// are; writes `out` (its stats the running mean and `1 / sqrt(rvar + eps)`), as
/// [`batchnorm_forward_train`] does, for [`batchnorm_backward_frozen`].
pub fn batchnorm_forward_frozen(
    bn: BatchNorm,
    x: &[f32],
    affine: Affine,
    running: &[f32],
    out: Normalised,
) {
    let BatchNorm { h, eps, .. } = bn;
    let stats = out.stats;
    for f in 0..h {
        stats[f] = running[f];
        stats[h + f] = 1.0 / (running[h + f] + eps).sqrt();
    }
    normalise(bn, x, affine, stats, out.y, out.xhat);
}

/// Backward of [`batchnorm_forward_frozen`]: `dx = gamma invstd dy` on every row (the statistics
/// do not depend on the batch), `dgamma = sum dy xhat`, `dbeta = sum dy`.
pub fn batchnorm_backward_frozen(
    bn: BatchNorm,
    dy: &[f32],
    xhat: &[f32],
    gamma: &[f32],
    stats: &[f32],
    grads: BnGrads,
) {
    let (BatchNorm { rows, h, .. }, BnGrads { dx, dgamma, dbeta }) = (bn, grads);
    feature_sums(bn, |_| true, (dy, dy, gamma), dbeta, |dy, _, _| dy);
    feature_sums(bn, |_| true, (dy, xhat, gamma), dgamma, |dy, xhat, _| dy * xhat);
    let k: Vec<f32> = (0..h).map(|f| gamma[f] * stats[h + f]).collect();
    for_row_blocks(&mut dx[..rows * h], h, 2 * h, |first, dx| {
        for (r, dx) in dx.chunks_exact_mut(h).enumerate() {
            let dy = &dy[(first + r) * h..][..h];
            for f in 0..h {
                dx[f] = k[f] * dy[f];
            }
        }
    });
}

/// Backward of the training forward with the same `row_mask`.
pub fn batchnorm_backward(
    bn: BatchNorm,
    dy: &[f32],
    row_mask: Option<&[f32]>,
    xhat: &[f32],
    gamma: &[f32],
    stats: &[f32],
    grads: BnGrads,
) {
    let (BatchNorm { rows, h, .. }, BnGrads { dx, dgamma, dbeta }) = (bn, grads);
    let n = real_rows(row_mask, rows) as f32;
    feature_sums(bn, |_| true, (dy, dy, gamma), dbeta, |dy, _, _| dy);
    feature_sums(bn, |_| true, (dy, xhat, gamma), dgamma, |dy, xhat, _| dy * xhat);
    let (sum_dy, sum_dy_xhat) = (&*dbeta, &*dgamma);
    let k: Vec<f32> = (0..h).map(|f| gamma[f] * stats[h + f] / n).collect();
    for_row_blocks(&mut dx[..rows * h], h, 5 * h, |first, dx| {
        for (r, dx) in dx.chunks_exact_mut(h).enumerate() {
            let i = (first + r) * h;
            let (dy, xhat) = (&dy[i..][..h], &xhat[i..][..h]);
            if is_real(row_mask, first + r) {
                for f in 0..h {
                    dx[f] = k[f] * (n * dy[f] - sum_dy[f] - xhat[f] * sum_dy_xhat[f]);
                }
            } else {
                // A padding row does not move the statistics: only the direct path remains.
                for f in 0..h {
                    dx[f] = k[f] * (n * dy[f]);
                }
            }
        }
    });
}
