// The losses that replace 3D ground truth, forward and backward, in one kernel, and the
// deterministic reduction of their terms. The CPU twin is
// `cpu::loss_step::loss_forward_backward`, the ops of src/cpu/geometry.rs and src/cpu/loss.rs
// composed; the comments below name the op of each part. For one frame f with views i (m_fi =
// view_mask, n_f = sum_i m_fi) and joint j:
//   X = X_N sigma + mu                          (unnormalize, camera frame, mm)
//   W_i = R_i^T X_i                             (rotate_to_world)
//   Wbar = (1/n_f) sum_i m_fi W_i               (mean_pose, 0 for a frame without views)
//   xbar_i = K[0:2,0:2] p + K[0:2,2], p = Y_xy / max(depth, min_depth), Y = R_i (Wbar + r) + t_i
//                                               (reproject; depth = Y_z, or the root's in the
//                                                scaled orthographic stage)
//   L_M = sum m H(s (Wbar - W)) / N_M,  L_R = sum m v H(xbar - x) / N_R,  L_S = sum m v3 H(s (X - Xgt)) / N_S
//   (3D residuals in mm, s = params.length_scale: L_M, L_S in the length unit; L_R in px)
//   L = lambda L_M + (1 - lambda) L_R (weak) or L_S (strong)
//
// Shapes (F frames, V views, S = F*V samples frame-major, J joints, P = S*J):
//   x_n, dx_n (S, J, 3) = (S, 3J);  view_mask (F, V)
//   out_stats: mu (3J) at 0, sigma (3J) at sigma_offset
//   rig: rot (S, 3, 3) row-major at 0, trans (S, 3) at trans_offset, intr (S, 3, 3) at
//        intr_offset, root (F, 3) at root_offset
//   targets: x2d (S, J, 2) px at 0, vis (S, J) at vis_offset, target3d (S, J, 3) mm at
//            target3d_offset, target_w (S, J) at target_w_offset
//   partial (3, P): the weighted terms of L_M, L_R, L_S per (sample, joint);  terms (4): l_m, l_r, l, l_s
// Tensors share a binding so that `loss_forward_backward` binds 7 storage buffers: every adapter
// offers 8. The offsets are in the uniform (`gpu::kernels::loss::Packing` computes them). A
// masked view (view_mask = 0) is skipped, never read.

// Mirrors `LossParams` in src/gpu/kernels/loss.rs (a test checks the size).
struct LossParams {
    frames: u32,
    views: u32,
    joints: u32,
    projection: u32,        // 0 = scaled orthographic, 1 = perspective
    delta: f32,             // Huber threshold: px for L_R, length_unit for L_M and L_S
    min_depth: f32,         // depth guard, mm: depths below it (or behind the camera) are clamped to it
    detach_mean: u32,       // 1 = the mean pose is a constant target in L_M
    supervision: u32,       // 0 = weak (L = lambda L_M + (1 - lambda) L_R), 1 = strong (L = L_S)
    lambda: f32,
    inv_n_m: f32,           // 1 / N_M, or 0 when N_M = 0
    inv_n_r: f32,           // 1 / N_R, or 0
    inv_n_s: f32,           // 1 / N_S, or 0
    dl_m: f32,              // dL/dL_M of the step's supervision
    dl_r: f32,              // dL/dL_R
    dl_s: f32,              // dL/dL_S
    length_scale: f32,      // s of the 3D terms L_M, L_S: H(s r) on a residual r in mm (the unit's length of 1 mm)
    sigma_offset: u32,      // where each tensor starts in its binding, in floats (see the header)
    trans_offset: u32,
    intr_offset: u32,
    root_offset: u32,
    vis_offset: u32,
    target3d_offset: u32,
    target_w_offset: u32,
}

@group(0) @binding(0) var<uniform> params: LossParams;
@group(0) @binding(1) var<storage, read> x_n: array<f32>;
@group(0) @binding(2) var<storage, read> out_stats: array<f32>;
@group(0) @binding(3) var<storage, read> view_mask: array<f32>;
@group(0) @binding(4) var<storage, read> rig: array<f32>;
@group(0) @binding(5) var<storage, read> targets: array<f32>;
@group(0) @binding(6) var<storage, read_write> dx_n: array<f32>;
@group(0) @binding(7) var<storage, read_write> partial: array<f32>;

// Invocations per workgroup of `loss_forward_backward` (`gpu::kernels::loss::WG`).
override WG: u32 = 64u;

// Invocations are laid over a 2D grid of workgroups (see gpu::kernel::groups_1d).
fn element_index(gid: vec3<u32>, nwg: vec3<u32>) -> u32 {
    return gid.x + gid.y * nwg.x * WG;
}

// H(r) = r^2 / 2 for |r| <= delta, else delta (|r| - delta / 2)
fn huber(r: f32) -> f32 {
    let a = abs(r);
    if (a <= params.delta) {
        return 0.5 * r * r;
    }
    return params.delta * (a - 0.5 * params.delta);
}

// H'(r): the residual clipped to [-delta, delta]
fn huber_derivative(r: f32) -> f32 {
    return min(max(r, -params.delta), params.delta);
}

// The Huber of the 3D terms (L_M, L_S) of a residual r in mm: H(s r), in the length unit
fn huber_length(r: f32) -> f32 {
    return huber(params.length_scale * r);
}

// d/dr H(s r) = s H'(s r)
fn huber_length_derivative(r: f32) -> f32 {
    return params.length_scale * huber_derivative(params.length_scale * r);
}

// The 3D terms' Huber summed over a residual vector in mm, and its gradient.
fn huber3(r: vec3<f32>) -> f32 {
    return huber_length(r.x) + huber_length(r.y) + huber_length(r.z);
}

fn huber_derivative3(r: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(huber_length_derivative(r.x), huber_length_derivative(r.y), huber_length_derivative(r.z));
}

// The root of frame f (world, mm).
fn root(f: u32) -> vec3<f32> {
    let b = params.root_offset + f * 3u;
    return vec3<f32>(rig[b], rig[b + 1u], rig[b + 2u]);
}

// Row k of sample s's rotation R (world -> camera).
fn rot_row(s: u32, k: u32) -> vec3<f32> {
    let b = s * 9u + k * 3u;
    return vec3<f32>(rig[b], rig[b + 1u], rig[b + 2u]);
}

// R v
fn rot_apply(s: u32, v: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(dot(rot_row(s, 0u), v), dot(rot_row(s, 1u), v), dot(rot_row(s, 2u), v));
}

// R^T v
fn rot_apply_t(s: u32, v: vec3<f32>) -> vec3<f32> {
    return rot_row(s, 0u) * v.x + rot_row(s, 1u) * v.y + rot_row(s, 2u) * v.z;
}

// Camera coordinates Y = R a + t of world point a in sample s.
fn to_camera(s: u32, a: vec3<f32>) -> vec3<f32> {
    let t = params.trans_offset + s * 3u;
    return rot_apply(s, a) + vec3<f32>(rig[t], rig[t + 1u], rig[t + 2u]);
}

fn frame_views(f: u32) -> f32 {
    var n = 0.0;
    for (var i = 0u; i < params.views; i++) {
        n += view_mask[f * params.views + i];
    }
    return n;
}

// The depth to divide by: the perspective depth of the point, or the root's depth in the scaled
// orthographic stage.
fn projection_depth(s: u32, y: vec3<f32>) -> f32 {
    if (params.projection == 1u) {
        return y.z;
    }
    return to_camera(s, root(s / params.views)).z;
}

// X = X_N sigma + mu of joint j in sample s (camera frame).
fn camera_x(s: u32, j: u32) -> vec3<f32> {
    let e = (s * params.joints + j) * 3u;
    let c = j * 3u;
    let sg = params.sigma_offset + c;
    return vec3<f32>(x_n[e] * out_stats[sg] + out_stats[c], x_n[e + 1u] * out_stats[sg + 1u] + out_stats[c + 1u],
                     x_n[e + 2u] * out_stats[sg + 2u] + out_stats[c + 2u]);
}

// The 3D target of (sample, joint) pair p.
fn target3d(p: u32) -> vec3<f32> {
    let e = params.target3d_offset + p * 3u;
    return vec3<f32>(targets[e], targets[e + 1u], targets[e + 2u]);
}

// One invocation per (frame, joint) runs, for that joint in every view of the frame, the ops of
// the header one after the other, the consistency, re-projection and strong terms (written to
// `partial` for `reduce_terms`), and the backward of the step's supervision down to dX_N, which it
// writes (not accumulates): every element of (S, 3J), 0 for masked views. Nothing is stored in
// between; values needed twice are recomputed. Sums over views run in ascending view order.
@compute @workgroup_size(WG)
fn loss_forward_backward(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = element_index(gid, nwg);
    if (i >= params.frames * params.joints) { return; }
    let f = i / params.joints;
    let j = i % params.joints;
    let pairs = params.frames * params.views * params.joints;
    let weak = params.supervision == 0u;
    let nv = frame_views(f);

    // mean_pose_forward
    var sum = vec3<f32>(0.0);
    for (var v = 0u; v < params.views; v++) {
        let s = f * params.views + v;
        let m = view_mask[s];
        if (m == 0.0) { continue; }
        sum += m * rot_apply_t(s, camera_x(s, j));
    }
    var wbar = vec3<f32>(0.0);
    if (nv > 0.0) { wbar = sum / nv; }
    let a = wbar + root(f);

    // The three terms per view; for the weak step, dWbar from re-projection and consistency.
    let q_m = params.dl_m * params.inv_n_m;
    var dwbar_reproject = vec3<f32>(0.0);
    var dwbar_consistency = vec3<f32>(0.0);
    for (var v = 0u; v < params.views; v++) {
        let s = f * params.views + v;
        let p = s * params.joints + j;
        let m = view_mask[s];
        var t_m = 0.0;
        var t_r = 0.0;
        var t_s = 0.0;
        if (m != 0.0) {
            // consistency_forward
            let x = camera_x(s, j);
            let r = wbar - rot_apply_t(s, x);
            t_m = huber3(r) * m;
            // reproject_forward, then reprojection_loss_forward
            let y = to_camera(s, a);
            let depth = projection_depth(s, y);
            // The guard: `select` also sends a NaN depth to min_depth, as the CPU twin does.
            let clamped = !(depth >= params.min_depth);
            let z = select(depth, params.min_depth, clamped);
            let pp = y.xy / z;
            let k = params.intr_offset + s * 9u;
            let xbar = vec2<f32>(rig[k] * pp.x + rig[k + 1u] * pp.y + rig[k + 2u],
                                 rig[k + 3u] * pp.x + rig[k + 4u] * pp.y + rig[k + 5u]);
            let d2 = xbar - vec2<f32>(targets[p * 2u], targets[p * 2u + 1u]);
            let wt = m * targets[params.vis_offset + p];
            if (wt != 0.0) {
                t_r = wt * (huber(d2.x) + huber(d2.y));
            }
            // strong_loss_forward
            let wt3 = m * targets[params.target_w_offset + p];
            if (wt3 != 0.0) {
                t_s = huber3(x - target3d(p)) * wt3;
            }
            if (weak) {
                // reprojection_loss_backward, reproject_backward (a view with wt = 0 adds zero):
                // dp = K[0:2,0:2]^T dxbar; perspective dY = (dp / z, -(dp . Y_xy) / z^2) (no depth
                // term where the guard clamped z), orthographic dY = (dp / z, 0).
                if (wt != 0.0) {
                    let q = params.dl_r * params.inv_n_r * wt;
                    let dxbar = vec2<f32>(q * huber_derivative(d2.x), q * huber_derivative(d2.y));
                    let dp = vec2<f32>(rig[k] * dxbar.x + rig[k + 3u] * dxbar.y, rig[k + 1u] * dxbar.x + rig[k + 4u] * dxbar.y);
                    var dz = 0.0;
                    if (params.projection == 1u && !clamped) {
                        dz = -(dp.x * y.x + dp.y * y.y) / (z * z);
                    }
                    dwbar_reproject += rot_apply_t(s, vec3<f32>(dp / z, dz));
                }
                // consistency_backward, the mean's share
                dwbar_consistency += q_m * m * huber_derivative3(r);
            }
        }
        partial[p] = t_m;
        partial[pairs + p] = t_r;
        partial[2u * pairs + p] = t_s;
    }
    var dwbar = dwbar_reproject;
    if (params.detach_mean == 0u) {
        dwbar += dwbar_consistency;
    }

    // Down to dX_N, view by view.
    let c = params.sigma_offset + j * 3u;
    let sig = vec3<f32>(out_stats[c], out_stats[c + 1u], out_stats[c + 2u]);
    for (var v = 0u; v < params.views; v++) {
        let s = f * params.views + v;
        let p = s * params.joints + j;
        let m = view_mask[s];
        var g = vec3<f32>(0.0);
        if (m != 0.0) {
            let x = camera_x(s, j);
            if (weak) {
                // consistency_backward (the view's share), mean_pose_backward, rotate_to_world_backward
                let dw = -(q_m * m * huber_derivative3(wbar - rot_apply_t(s, x))) + m / nv * dwbar;
                g = rot_apply(s, dw);
            } else {
                // strong_loss_backward
                let wt3 = m * targets[params.target_w_offset + p];
                if (wt3 != 0.0) {
                    let q = params.dl_s * params.inv_n_s * wt3;
                    g = q * huber_derivative3(x - target3d(p));
                }
            }
        }
        // unnormalize_backward
        let d = g * sig;
        dx_n[p * 3u] = d.x;
        dx_n[p * 3u + 1u] = d.y;
        dx_n[p * 3u + 2u] = d.z;
    }
}

// `reduce_terms` reads what `loss_forward_backward` wrote under its own binding numbers, so that
// every binding keeps one access mode.
@group(0) @binding(8) var<storage, read> partial_in: array<f32>;
@group(0) @binding(9) var<storage, read_write> terms: array<f32>;

const REDUCE_WG: u32 = 256u;
var<workgroup> sums: array<vec3<f32>, REDUCE_WG>;

// terms = (l_m, l_r, l, l_s): one workgroup; each invocation sums a fixed strided subset of each
// row of `partial`, then a fixed-shape tree adds the 256 partial sums. Same order every run, no
// float atomics.
@compute @workgroup_size(256)
fn reduce_terms(@builtin(local_invocation_index) t: u32) {
    let n = params.frames * params.views * params.joints;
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
