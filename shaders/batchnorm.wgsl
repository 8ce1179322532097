// Batch normalisation over the batch dimension fused with ReLU and inverted dropout: one pass
// forward (z -> a) and one pass backward (da -> dz) per hidden layer, one invocation per feature
// (columns of a row-major (B, H) matrix: neighbouring invocations read neighbouring addresses).
// The CPU twins are the separate ops `cpu::batchnorm` and `cpu::activation`; these kernels
// compute the same values in the same order.
//
// Training, the statistics over the real rows only (m_b = row_mask[b] in {0, 1}, 0 for a padding
// view; n = sum_b m_b >= 1):
//             mean_f = (1/n) sum_b m_b z_bf,  var_f = (1/n) sum_b m_b (z_bf - mean_f)^2,
//             xhat = (z - mean) / sqrt(var + eps) on every row,  y = gamma xhat + beta,
//             a = relu(y) keep / (1 - p),
//             running_mean = (1 - mom) running_mean + mom mean,
//             running_var  = (1 - mom) running_var  + mom var * n / (n - 1)   (unbiased, as PyTorch)
// Frozen training (dims.frozen = 1): the running averages normalise, as in evaluation, and stay
//             as they are: stats = [running_mean; 1 / sqrt(running_var + eps)], xhat, y and a as
//             above; the backward has only the direct path, dz = gamma invstd dy on every row
// Evaluation: a = relu(gamma (z - running_mean) / sqrt(running_var + eps) + beta)   (no dropout)
// Backward:   dy = da [y > 0] keep / (1 - p), computed as da / (1 - p) where a > 0 and 0 elsewhere
//             (a > 0 exactly when y > 0 and the element is kept, since 1 / (1 - p) >= 1), so y
//             is never stored; xhat = (z - mean) invstd again from z and the saved statistics
//             (the forward's f32 expression, so the forward's bits), so xhat is not stored either;
//             dgamma = sum_b dy xhat,  dbeta = sum_b dy   (every row),
//             dz = gamma invstd / n (n dy - m (sum_b dy + xhat sum_b dy xhat)), i.e. the first
//             form on a real row and gamma invstd / n (n dy) on a padding row
// The keep mask comes from a counter-based hash of (seed, step, layer, element b H + f), which
// the CPU twin (src/model.rs `dropout_hash`) computes bit for bit, so both backends drop the
// same elements.
//
// Shapes: z, a, da, dz (B, H); row_mask (B); gamma, beta, dgamma, dbeta (H), each pair in one
//         binding (`affine`, `dparams`: the second `beta_offset` floats after the first, as in the
//         parameter buffer); stats (2, H) = [mean; invstd] of the last training pass;
//         running (2, H) = [mean; var]; skip, hsum (B, H) at the end of a residual block. Every
//         entry point binds at most 8 storage buffers, the number every adapter offers.

struct BatchnormDims {
    rows: u32,         // B
    features: u32,     // H
    eps: f32,
    momentum: f32,
    beta_offset: u32,  // where beta starts in `affine` and dbeta in `dparams`, in floats
    frozen: u32,       // 1: training normalises with the running averages and keeps them
    residual: u32,     // 1: the last layer of a residual block, also writing hsum = a + skip
    _pad: u32,
}

// Bound in training only: evaluation applies no dropout and binds no dropout uniform.
struct DropoutUniform {
    layer: u32,      // which dropout layer, part of the hash counter
    threshold: u32,  // an element is dropped when hash < threshold = p * 2^32
    scale: f32,      // 1 / (1 - p)
    _pad: u32,
}

struct StepUniform {
    seed: u32,
    step: u32,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(0) var<uniform> dims: BatchnormDims;
@group(0) @binding(1) var<uniform> dropout: DropoutUniform;
@group(0) @binding(2) var<uniform> step: StepUniform;

// Invocations per workgroup, one per feature (`gpu::kernels::batchnorm::WG`).
override WG: u32 = 64u;

// The finaliser of a 32-bit integer hash (lowbias32): a bijection with good avalanche.
fn mix32(v: u32) -> u32 {
    var h = v;
    h ^= h >> 16u;
    h *= 0x7feb352du;
    h ^= h >> 15u;
    h *= 0x846ca68bu;
    h ^= h >> 16u;
    return h;
}

fn dropout_hash(seed: u32, step_index: u32, layer: u32, element: u32) -> u32 {
    var h = mix32(seed ^ 0x9e3779b9u);
    h = mix32(h ^ step_index);
    h = mix32(h ^ (layer * 0x85ebca6bu));
    return mix32(h ^ element);
}

// The multiplier of element i in training: scale where kept, 0 where dropped.
fn keep_scale(i: u32) -> f32 {
    if (dropout_hash(step.seed, step.step, dropout.layer, i) < dropout.threshold) { return 0.0; }
    return dropout.scale;
}

@group(0) @binding(3) var<storage, read> z: array<f32>;
// gamma at [0, H), beta at [beta_offset, beta_offset + H).
@group(0) @binding(4) var<storage, read> affine: array<f32>;
@group(0) @binding(7) var<storage, read_write> stats: array<f32>;
@group(0) @binding(8) var<storage, read_write> running: array<f32>;
@group(0) @binding(9) var<storage, read_write> a: array<f32>;
// 1 for a real row, 0 for a padding view (B): read by the training forward and the backward.
@group(0) @binding(20) var<storage, read> row_mask: array<f32>;

// The number of real rows, n >= 1 (the host rejects a batch without one).
fn real_rows() -> f32 {
    var n = 0.0;
    for (var b = 0u; b < dims.rows; b++) {
        if (row_mask[b] != 0.0) { n += 1.0; }
    }
    return n;
}

// The statistics of feature f over the batch's real rows, written to `stats` with the running averages
// updated; returns (mean, invstd, gamma, beta), what each element of f needs (loaded once: a load
// in a loop is a loop over the lanes on llvmpipe).
fn train_statistics(f: u32) -> vec4<f32> {
    let h = dims.features;
    let bsz = dims.rows;
    if (dims.frozen != 0u) {
        let frozen_invstd = 1.0 / sqrt(running[h + f] + dims.eps);
        stats[f] = running[f];
        stats[h + f] = frozen_invstd;
        return vec4<f32>(running[f], frozen_invstd, affine[f], affine[dims.beta_offset + f]);
    }
    let n = real_rows();
    var s = 0.0;
    for (var b = 0u; b < bsz; b++) {
        if (row_mask[b] != 0.0) { s += z[b * h + f]; }
    }
    let mean = s / n;
    var ss = 0.0;
    for (var b = 0u; b < bsz; b++) {
        if (row_mask[b] != 0.0) {
            let d = z[b * h + f] - mean;
            ss += d * d;
        }
    }
    let variance = ss / n;
    let invstd = 1.0 / sqrt(variance + dims.eps);
    stats[f] = mean;
    stats[h + f] = invstd;
    var unbiased = variance;
    if (n > 1.0) { unbiased = ss / (n - 1.0); }
    let mom = dims.momentum;
    running[f] = (1.0 - mom) * running[f] + mom * mean;
    running[h + f] = (1.0 - mom) * running[h + f] + mom * unbiased;
    return vec4<f32>(mean, invstd, affine[f], affine[dims.beta_offset + f]);
}

// Element i in training, with p = train_statistics(its feature): a.
fn train_activation(i: u32, p: vec4<f32>) -> f32 {
    let xh = (z[i] - p.x) * p.y;
    return max(p.z * xh + p.w, 0.0) * keep_scale(i);
}

// The last layer of a residual block also writes the block's output h_{k+1} = a + h_k
// (`residual_forward`, fused: `dims.residual = 1`): skip = h_k, hsum = h_{k+1}, both (B, H). Both
// forwards bind them always (another layer binds stand-ins that it neither reads nor writes).
@group(0) @binding(18) var<storage, read> skip: array<f32>;
@group(0) @binding(19) var<storage, read_write> hsum: array<f32>;

// Element i's activation v of the forward: a = v, and at the end of a block h_{k+1} = v + h_k.
fn store_forward(i: u32, v: f32) {
    a[i] = v;
    if (dims.residual != 0u) { hsum[i] = v + skip[i]; }
}

@compute @workgroup_size(WG)
fn batchnorm_forward_train(@builtin(global_invocation_id) gid: vec3<u32>) {
    let f = gid.x;
    let h = dims.features;
    if (f >= h) { return; }
    let p = train_statistics(f);
    for (var b = 0u; b < dims.rows; b++) {
        let i = b * h + f;
        store_forward(i, train_activation(i, p));
    }
}

// Entry points that only read what training wrote use their own binding numbers (10 and up), so
// every binding keeps one access mode: evaluation binds 0, 3, 4, 9, 10, 18 and 19 (no dropout
// uniform: it applies none); training binds 0-4, 7-9 and 18-20; backward binds 0, 1, 3, 4, 11,
// 12, 14-16 and 20.
@group(0) @binding(10) var<storage, read> running_in: array<f32>;

// (mean, invstd, gamma, beta) of feature f in evaluation.
fn eval_statistics(f: u32) -> vec4<f32> {
    let invstd = 1.0 / sqrt(running_in[dims.features + f] + dims.eps);
    return vec4<f32>(running_in[f], invstd, affine[f], affine[dims.beta_offset + f]);
}

// Element i in evaluation, with p = eval_statistics(its feature): a.
fn eval_activation(i: u32, p: vec4<f32>) -> f32 {
    return max(p.z * (z[i] - p.x) * p.y + p.w, 0.0);
}

@compute @workgroup_size(WG)
fn batchnorm_forward_eval(@builtin(global_invocation_id) gid: vec3<u32>) {
    let f = gid.x;
    let h = dims.features;
    if (f >= h) { return; }
    let p = eval_statistics(f);
    for (var b = 0u; b < dims.rows; b++) {
        let i = b * h + f;
        store_forward(i, eval_activation(i, p));
    }
}

@group(0) @binding(11) var<storage, read> da: array<f32>;
@group(0) @binding(12) var<storage, read> a_in: array<f32>;
@group(0) @binding(14) var<storage, read> stats_in: array<f32>;
@group(0) @binding(15) var<storage, read_write> dz: array<f32>;
// dgamma at [0, H) and dbeta at [beta_offset, beta_offset + H): one binding for both (they lie
// in that order in the gradient buffer), so the pass binds 8 storage buffers with the row mask.
@group(0) @binding(16) var<storage, read_write> dparams: array<f32>;

// The gradient at y of element i (see the header).
fn dy_at(i: u32) -> f32 {
    return select(0.0, da[i] * dropout.scale, a_in[i] > 0.0);
}

@compute @workgroup_size(WG)
fn batchnorm_backward(@builtin(global_invocation_id) gid: vec3<u32>) {
    let f = gid.x;
    let h = dims.features;
    let bsz = dims.rows;
    if (f >= h) { return; }
    let mean = stats_in[f];
    let invstd = stats_in[h + f];
    var sum_dy = 0.0;
    var sum_dy_xhat = 0.0;
    for (var b = 0u; b < bsz; b++) {
        let i = b * h + f;
        let d = dy_at(i);
        sum_dy += d;
        sum_dy_xhat += d * ((z[i] - mean) * invstd);
    }
    dparams[f] = sum_dy_xhat;
    dparams[dims.beta_offset + f] = sum_dy;
    let n = real_rows();
    let k = affine[f] * invstd / n;
    for (var b = 0u; b < bsz; b++) {
        let i = b * h + f;
        if (row_mask[b] != 0.0 && dims.frozen == 0u) {
            let xh = (z[i] - mean) * invstd;
            dz[i] = k * (n * dy_at(i) - sum_dy - xh * sum_dy_xhat);
        } else {
            // A padding row does not move the statistics, nor does any row of a frozen batch
            // norm: only the direct path remains.
            dz[i] = k * (n * dy_at(i));
        }
    }
}
