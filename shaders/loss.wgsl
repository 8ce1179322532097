// The losses that replace 3D ground truth: Huber, the multi-view consistency loss L_M, the
// re-projection loss L_R, the strong baseline L_S, and the deterministic reduction of their terms.
// Forward and backward side by side; CPU twins in src/cpu/loss.rs with the same names. A forward
// writes one weighted term per (sample, joint) into a row of `partial`; `reduce_terms` sums each row
// in a fixed order (no float atomics) and divides by its count:
//   L_M = sum m H(s (Wbar - W)) / N_M,  L_R = sum m v H(xbar - x) / N_R,  L_S = sum m v3 H(s (X - Xgt)) / N_S
//   (3D residuals in mm, s = params.length_scale: L_M, L_S in the length unit; L_R in px)
//   L = lambda L_M + (1 - lambda) L_R (weak) or L_S (strong)
// Backwards accumulate (+=) into the gradient of their input.
//
// Shapes (F frames, V views, S = F*V samples frame-major, J joints, n = S*J):
//   view_mask (F, V);  vis, target_w (S, J);  w, dw, x, dx, target3d (S, J, 3);  wbar, dwbar (F, J, 3)
//   xbar, dxbar, x2d (S, J, 2);  partial (3, n): rows L_M, L_R, L_S;  terms (4): l_m, l_r, l, l_s
//   Huber kernels: r, dy, y, dr (count)
// `loss_common.wgsl` comes first in the compiled source: the `LossParams` uniform (binding 0) and Huber.

@group(0) @binding(1) var<storage, read> view_mask: array<f32>;
@group(0) @binding(2) var<storage, read> vis: array<f32>;
@group(0) @binding(3) var<storage, read> target_w: array<f32>;
@group(0) @binding(4) var<storage, read> w_in: array<f32>;
@group(0) @binding(5) var<storage, read> wbar_in: array<f32>;
@group(0) @binding(6) var<storage, read> xbar_in: array<f32>;
@group(0) @binding(7) var<storage, read> x2d: array<f32>;
@group(0) @binding(8) var<storage, read> x_in: array<f32>;
@group(0) @binding(9) var<storage, read> target3d: array<f32>;
@group(0) @binding(10) var<storage, read> partial_in: array<f32>;
@group(0) @binding(11) var<storage, read_write> partial: array<f32>;
@group(0) @binding(12) var<storage, read_write> terms: array<f32>;
@group(0) @binding(13) var<storage, read_write> dw_acc: array<f32>;
@group(0) @binding(14) var<storage, read_write> dwbar_acc: array<f32>;
@group(0) @binding(15) var<storage, read_write> dxbar_acc: array<f32>;
@group(0) @binding(16) var<storage, read_write> dx_acc: array<f32>;
@group(0) @binding(17) var<storage, read> r_in: array<f32>;
@group(0) @binding(18) var<storage, read> dy_in: array<f32>;
@group(0) @binding(19) var<storage, read_write> y_out: array<f32>;
@group(0) @binding(20) var<storage, read_write> dr_acc: array<f32>;

// Invocations per workgroup of every element-wise entry point (`gpu::loss::ops::WG`).
override WG: u32 = 64u;
const REDUCE_WG: u32 = 256u;

fn element_index(gid: vec3<u32>, nwg: vec3<u32>) -> u32 {
    return gid.x + gid.y * nwg.x * WG;
}

fn pairs() -> u32 {
    return params.frames * params.views * params.joints;
}

// y = H(r) elementwise
@compute @workgroup_size(WG)
fn huber_forward(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = element_index(gid, nwg);
    if (i >= params.count) { return; }
    y_out[i] = huber(r_in[i]);
}

// dr += dy H'(r) elementwise
@compute @workgroup_size(WG)
fn huber_backward(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = element_index(gid, nwg);
    if (i >= params.count) { return; }
    dr_acc[i] += dy_in[i] * huber_derivative(r_in[i]);
}

// partial[0][s, j] = m_s sum_c H(s (Wbar_fjc - W_sjc)), one thread per (sample, joint).
@compute @workgroup_size(WG)
fn consistency_forward(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = element_index(gid, nwg);
    if (i >= pairs()) { return; }
    let s = i / params.joints;
    let m = view_mask[s];
    var term = 0.0;
    if (m != 0.0) {
        let eb = ((s / params.views) * params.joints + i % params.joints) * 3u;
        for (var c = 0u; c < 3u; c++) {
            term += huber_length(wbar_in[eb + c] - w_in[i * 3u + c]);
        }
        term *= m;
    }
    partial[i] = term;
}

// With g = d/dr H(s r) at r = Wbar - W and q = dl_m / N_M: dW_ij += -q m_i g_ij, and unless detach_mean
// dWbar_j += q sum_i m_i g_ij (mean_pose_backward carries it to the views). One thread per
// (frame, joint): the sum over views needs no atomics.
@compute @workgroup_size(WG)
fn consistency_backward(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = element_index(gid, nwg);
    if (i >= params.frames * params.joints) { return; }
    let f = i / params.joints;
    let j = i % params.joints;
    let q = params.dl_m * params.inv_n_m;
    var acc = vec3<f32>(0.0);
    for (var v = 0u; v < params.views; v++) {
        let s = f * params.views + v;
        let m = view_mask[s];
        if (m == 0.0) { continue; }
        let e = (s * params.joints + j) * 3u;
        for (var c = 0u; c < 3u; c++) {
            let g = q * m * huber_length_derivative(wbar_in[i * 3u + c] - w_in[e + c]);
            dw_acc[e + c] -= g;
            acc[c] += g;
        }
    }
    if (params.detach_mean == 0u) {
        dwbar_acc[i * 3u] += acc.x;
        dwbar_acc[i * 3u + 1u] += acc.y;
        dwbar_acc[i * 3u + 2u] += acc.z;
    }
}

// partial[1][s, j] = m_s v_sj sum_c H(xbar_sjc - x_sjc), one thread per (sample, joint).
@compute @workgroup_size(WG)
fn reprojection_loss_forward(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = element_index(gid, nwg);
    if (i >= pairs()) { return; }
    let wt = view_mask[i / params.joints] * vis[i];
    var term = 0.0;
    if (wt != 0.0) {
        term = wt * (huber(xbar_in[i * 2u] - x2d[i * 2u]) + huber(xbar_in[i * 2u + 1u] - x2d[i * 2u + 1u]));
    }
    partial[pairs() + i] = term;
}

// dxbar += (dl_r / N_R) m v H'(xbar - x)
@compute @workgroup_size(WG)
fn reprojection_loss_backward(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = element_index(gid, nwg);
    if (i >= pairs()) { return; }
    let wt = view_mask[i / params.joints] * vis[i];
    if (wt == 0.0) { return; }
    let q = params.dl_r * params.inv_n_r * wt;
    for (var c = 0u; c < 2u; c++) {
        dxbar_acc[i * 2u + c] += q * huber_derivative(xbar_in[i * 2u + c] - x2d[i * 2u + c]);
    }
}

// partial[2][s, j] = m_s v3_sj sum_c H(s (X_sjc - Xgt_sjc))
@compute @workgroup_size(WG)
fn strong_loss_forward(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = element_index(gid, nwg);
    if (i >= pairs()) { return; }
    let wt = view_mask[i / params.joints] * target_w[i];
    var term = 0.0;
    if (wt != 0.0) {
        for (var c = 0u; c < 3u; c++) {
            term += huber_length(x_in[i * 3u + c] - target3d[i * 3u + c]);
        }
        term *= wt;
    }
    partial[2u * pairs() + i] = term;
}

// dX += (dl_s / N_S) m v3 s H'(s (X - Xgt))
@compute @workgroup_size(WG)
fn strong_loss_backward(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = element_index(gid, nwg);
    if (i >= pairs()) { return; }
    let wt = view_mask[i / params.joints] * target_w[i];
    if (wt == 0.0) { return; }
    let q = params.dl_s * params.inv_n_s * wt;
    for (var c = 0u; c < 3u; c++) {
        dx_acc[i * 3u + c] += q * huber_length_derivative(x_in[i * 3u + c] - target3d[i * 3u + c]);
    }
}

var<workgroup> sums: array<vec3<f32>, REDUCE_WG>;

// terms = (l_m, l_r, l, l_s): one workgroup; each invocation sums a fixed strided subset of each
// row of `partial`, then a fixed-shape tree adds the 256 partial sums. Same order every run.
@compute @workgroup_size(256)
fn reduce_terms(@builtin(local_invocation_index) t: u32) {
    let n = pairs();
    var acc = vec3<f32>(0.0);
    for (var k = t; k < n; k += REDUCE_WG) {
        acc += vec3<f32>(partial_in[k], partial_in[n + k], partial_in[2u * n + k]);
    }
    sums[t] = acc;
    workgroupBarrier();
    for (var stride = REDUCE_WG / 2u; stride > 0u; stride /= 2u) {
        if (t < stride) {
            sums[t] += sums[t + stride];
        }
        workgroupBarrier();
    }
    if (t == 0u) {
        let l_m = sums[0].x * params.inv_n_m;
        let l_r = sums[0].y * params.inv_n_r;
        let l_s = sums[0].z * params.inv_n_s;
        terms[0] = l_m;
        terms[1] = l_r;
        terms[2] = select(params.lambda * l_m + (1.0 - params.lambda) * l_r, l_s, params.supervision == 1u);
        terms[3] = l_s;
    }
}
