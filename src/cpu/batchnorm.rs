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
    for f in 0..h {
        let mut s = 0.0f32;
        for b in 0..rows {
            s += x[b * h + f];
        }
        let mean = s / rows as f32;
        let mut ss = 0.0f32;
        for b in 0..rows {
            let d = x[b * h + f] - mean;
            ss += d * d;
        }
        let var = ss / rows as f32;
        let invstd = 1.0 / (var + eps).sqrt();
        for b in 0..rows {
            let i = b * h + f;
            xhat[i] = (x[i] - mean) * invstd;
            y[i] = gamma[f] * xhat[i] + beta[f];
        }
        stats[f] = mean;
        stats[h + f] = invstd;
        let unbiased = if rows > 1 { ss / (rows - 1) as f32 } else { var };
        running[f] = (1.0 - momentum) * running[f] + momentum * mean;
        running[h + f] = (1.0 - momentum) * running[h + f] + momentum * unbiased;
    }
}

/// Evaluation forward with the running averages.
#[allow(clippy::too_many_arguments)]
pub fn batchnorm_forward_eval(x: &[f32], gamma: &[f32], beta: &[f32], running: &[f32], rows: usize, h: usize, eps: f32, y: &mut [f32]) {
    for f in 0..h {
        let invstd = 1.0 / (running[h + f] + eps).sqrt();
        for b in 0..rows {
            let i = b * h + f;
            y[i] = gamma[f] * (x[i] - running[f]) * invstd + beta[f];
        }
    }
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
    for f in 0..h {
        let (mut sum_dy, mut sum_dy_xhat) = (0.0f32, 0.0f32);
        for b in 0..rows {
            let i = b * h + f;
            sum_dy += dy[i];
            sum_dy_xhat += dy[i] * xhat[i];
        }
        dgamma[f] = sum_dy_xhat;
        dbeta[f] = sum_dy;
        let k = gamma[f] * stats[h + f] / n;
        for b in 0..rows {
            let i = b * h + f;
            dx[i] = k * (n * dy[i] - sum_dy - xhat[i] * sum_dy_xhat);
        }
    }
}
