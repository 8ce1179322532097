// Batch normalisation over the batch dimension, one invocation per feature (columns of a
// row-major (B, H) matrix: neighbouring invocations read neighbouring addresses).
//
// Training:   mean_f = (1/B) sum_b x_bf,  var_f = (1/B) sum_b (x_bf - mean_f)^2,
//             xhat = (x - mean) / sqrt(var + eps),  y = gamma xhat + beta,
//             running_mean = (1 - mom) running_mean + mom mean,
//             running_var  = (1 - mom) running_var  + mom var * B / (B - 1)   (unbiased, as PyTorch)
// Evaluation: y = gamma (x - running_mean) / sqrt(running_var + eps) + beta
// Backward:   dgamma = sum_b dy xhat,  dbeta = sum_b dy,
//             dx = gamma invstd / B (B dy - sum_b dy - xhat sum_b dy xhat)
//
// Shapes: x, y, xhat, dy, dx (B, H); gamma, beta, dgamma, dbeta (H);
//         stats (2, H) = [mean; invstd] of the last training pass; running (2, H) = [mean; var]

struct Dims {
    rows: u32,      // B
    features: u32,  // H
    eps: f32,
    momentum: f32,
}

@group(0) @binding(0) var<uniform> dims: Dims;
@group(0) @binding(1) var<storage, read> x: array<f32>;
@group(0) @binding(2) var<storage, read> gamma: array<f32>;
@group(0) @binding(3) var<storage, read> beta: array<f32>;
@group(0) @binding(4) var<storage, read_write> y: array<f32>;
@group(0) @binding(5) var<storage, read_write> xhat: array<f32>;
@group(0) @binding(6) var<storage, read_write> stats: array<f32>;
@group(0) @binding(7) var<storage, read_write> running: array<f32>;

@compute @workgroup_size(64)
fn batchnorm_forward_train(@builtin(global_invocation_id) gid: vec3<u32>) {
    let f = gid.x;
    let h = dims.features;
    let bsz = dims.rows;
    if (f >= h) { return; }
    var s = 0.0;
    for (var b = 0u; b < bsz; b++) { s += x[b * h + f]; }
    let mean = s / f32(bsz);
    var ss = 0.0;
    for (var b = 0u; b < bsz; b++) {
        let d = x[b * h + f] - mean;
        ss += d * d;
    }
    let variance = ss / f32(bsz);
    let invstd = 1.0 / sqrt(variance + dims.eps);
    let g = gamma[f];
    let bt = beta[f];
    for (var b = 0u; b < bsz; b++) {
        let i = b * h + f;
        let xh = (x[i] - mean) * invstd;
        xhat[i] = xh;
        y[i] = g * xh + bt;
    }
    stats[f] = mean;
    stats[h + f] = invstd;
    var unbiased = variance;
    if (bsz > 1u) { unbiased = ss / f32(bsz - 1u); }
    let mom = dims.momentum;
    running[f] = (1.0 - mom) * running[f] + mom * mean;
    running[h + f] = (1.0 - mom) * running[h + f] + mom * unbiased;
}

// Entry points that only read what training wrote use their own binding numbers (8 and up), so
// every binding keeps one access mode: evaluation binds 0-4 and 8; backward binds 0, 2 and 9-14.
@group(0) @binding(8) var<storage, read> running_in: array<f32>;

@compute @workgroup_size(64)
fn batchnorm_forward_eval(@builtin(global_invocation_id) gid: vec3<u32>) {
    let f = gid.x;
    let h = dims.features;
    if (f >= h) { return; }
    let invstd = 1.0 / sqrt(running_in[h + f] + dims.eps);
    let mean = running_in[f];
    let g = gamma[f];
    let bt = beta[f];
    for (var b = 0u; b < dims.rows; b++) {
        let i = b * h + f;
        y[i] = g * (x[i] - mean) * invstd + bt;
    }
}

@group(0) @binding(9) var<storage, read> dy: array<f32>;
@group(0) @binding(10) var<storage, read> xhat_in: array<f32>;
@group(0) @binding(11) var<storage, read> stats_in: array<f32>;
@group(0) @binding(12) var<storage, read_write> dx: array<f32>;
@group(0) @binding(13) var<storage, read_write> dgamma: array<f32>;
@group(0) @binding(14) var<storage, read_write> dbeta: array<f32>;

@compute @workgroup_size(64)
fn batchnorm_backward(@builtin(global_invocation_id) gid: vec3<u32>) {
    let f = gid.x;
    let h = dims.features;
    let bsz = dims.rows;
    if (f >= h) { return; }
    var sum_dy = 0.0;
    var sum_dy_xhat = 0.0;
    for (var b = 0u; b < bsz; b++) {
        let i = b * h + f;
        sum_dy += dy[i];
        sum_dy_xhat += dy[i] * xhat_in[i];
    }
    dgamma[f] = sum_dy_xhat;
    dbeta[f] = sum_dy;
    let n = f32(bsz);
    let k = gamma[f] * stats_in[h + f] / n;
    for (var b = 0u; b < bsz; b++) {
        let i = b * h + f;
        dx[i] = k * (n * dy[i] - sum_dy - xhat_in[i] * sum_dy_xhat);
    }
}
