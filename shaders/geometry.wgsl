// Multi-view geometry of the weak losses: un-normalisation, rotation to the world frame, the mean
// pose over a frame's views, re-projection into every view. Forward and backward side by side;
// the CPU twins are in src/cpu/geometry.rs with the same names. Backwards accumulate (+=) into the
// gradient of their input, which the caller clears once per step.
//
// Shapes (F frames, V views, S = F*V samples frame-major, J joints):
//   x_n, x, dx_n, dx, w, dw (S, J, 3) = (S, 3J);  mu, sigma (3J);  view_mask (F, V)
//   rot, intr (S, 3, 3) row-major;  trans (S, 3);  root (F, 3);  wbar, dwbar (F, J, 3)
//   xbar, dxbar (S, J, 2)
// A masked view (view_mask = 0) is skipped, never read.
// `loss_common.wgsl` comes first in the compiled source: the `LossParams` uniform (binding 0) and Huber.

@group(0) @binding(1) var<storage, read> x_n: array<f32>;
@group(0) @binding(2) var<storage, read> mu: array<f32>;
@group(0) @binding(3) var<storage, read> sigma: array<f32>;
@group(0) @binding(4) var<storage, read> view_mask: array<f32>;
@group(0) @binding(5) var<storage, read> rot: array<f32>;
@group(0) @binding(6) var<storage, read> trans: array<f32>;
@group(0) @binding(7) var<storage, read> intr: array<f32>;
@group(0) @binding(8) var<storage, read> root: array<f32>;
@group(0) @binding(9) var<storage, read> x_in: array<f32>;
@group(0) @binding(10) var<storage, read> w_in: array<f32>;
@group(0) @binding(11) var<storage, read> wbar_in: array<f32>;
@group(0) @binding(12) var<storage, read> dx_in: array<f32>;
@group(0) @binding(13) var<storage, read> dw_in: array<f32>;
@group(0) @binding(14) var<storage, read> dwbar_in: array<f32>;
@group(0) @binding(15) var<storage, read> dxbar_in: array<f32>;
@group(0) @binding(16) var<storage, read_write> x_out: array<f32>;
@group(0) @binding(17) var<storage, read_write> w_out: array<f32>;
@group(0) @binding(18) var<storage, read_write> wbar_out: array<f32>;
@group(0) @binding(19) var<storage, read_write> xbar_out: array<f32>;
@group(0) @binding(20) var<storage, read_write> dx_n_acc: array<f32>;
@group(0) @binding(21) var<storage, read_write> dx_acc: array<f32>;
@group(0) @binding(22) var<storage, read_write> dw_acc: array<f32>;
@group(0) @binding(23) var<storage, read_write> dwbar_acc: array<f32>;

// Invocations per workgroup of every element-wise entry point (`gpu::loss::ops::WG`).
override WG: u32 = 64u;

// Invocations are laid over a 2D grid of workgroups (see gpu::kernel::groups_1d).
fn element_index(gid: vec3<u32>, nwg: vec3<u32>) -> u32 {
    return gid.x + gid.y * nwg.x * WG;
}

// 3-vectors starting at flat index e (WGSL passes no storage pointers to functions portably).
fn x_at(e: u32) -> vec3<f32> { return vec3<f32>(x_in[e], x_in[e + 1u], x_in[e + 2u]); }
fn w_at(e: u32) -> vec3<f32> { return vec3<f32>(w_in[e], w_in[e + 1u], w_in[e + 2u]); }
fn wbar_at(e: u32) -> vec3<f32> { return vec3<f32>(wbar_in[e], wbar_in[e + 1u], wbar_in[e + 2u]); }
fn dw_at(e: u32) -> vec3<f32> { return vec3<f32>(dw_in[e], dw_in[e + 1u], dw_in[e + 2u]); }
fn dwbar_at(e: u32) -> vec3<f32> { return vec3<f32>(dwbar_in[e], dwbar_in[e + 1u], dwbar_in[e + 2u]); }
fn root_at(f: u32) -> vec3<f32> { return vec3<f32>(root[f * 3u], root[f * 3u + 1u], root[f * 3u + 2u]); }

// Row k of sample s's rotation R (world -> camera).
fn rot_row(s: u32, k: u32) -> vec3<f32> {
    let b = s * 9u + k * 3u;
    return vec3<f32>(rot[b], rot[b + 1u], rot[b + 2u]);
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
    return rot_apply(s, a) + vec3<f32>(trans[s * 3u], trans[s * 3u + 1u], trans[s * 3u + 2u]);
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
    let f = s / params.views;
    return to_camera(s, root_at(f)).z;
}

// X = X_N * sigma + mu, one thread per coordinate of (S, 3J).
@compute @workgroup_size(WG)
fn unnormalize_forward(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = element_index(gid, nwg);
    let d = 3u * params.joints;
    if (i >= params.frames * params.views * d) { return; }
    x_out[i] = x_n[i] * sigma[i % d] + mu[i % d];
}

// dX_N += dX * sigma
@compute @workgroup_size(WG)
fn unnormalize_backward(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = element_index(gid, nwg);
    let d = 3u * params.joints;
    if (i >= params.frames * params.views * d) { return; }
    dx_n_acc[i] += dx_in[i] * sigma[i % d];
}

// W = R^T X, one thread per (sample, joint).
@compute @workgroup_size(WG)
fn rotate_to_world_forward(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = element_index(gid, nwg);
    if (i >= params.frames * params.views * params.joints) { return; }
    let w = rot_apply_t(i / params.joints, x_at(i * 3u));
    w_out[i * 3u] = w.x;
    w_out[i * 3u + 1u] = w.y;
    w_out[i * 3u + 2u] = w.z;
}

// dX += R dW
@compute @workgroup_size(WG)
fn rotate_to_world_backward(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = element_index(gid, nwg);
    if (i >= params.frames * params.views * params.joints) { return; }
    let g = rot_apply(i / params.joints, dw_at(i * 3u));
    dx_acc[i * 3u] += g.x;
    dx_acc[i * 3u + 1u] += g.y;
    dx_acc[i * 3u + 2u] += g.z;
}

// Wbar_fj = (1/n_f) sum_i m_fi W_fij (0 for a frame without views), one thread per (frame, joint).
@compute @workgroup_size(WG)
fn mean_pose_forward(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = element_index(gid, nwg);
    if (i >= params.frames * params.joints) { return; }
    let f = i / params.joints;
    let j = i % params.joints;
    var sum = vec3<f32>(0.0);
    for (var v = 0u; v < params.views; v++) {
        let m = view_mask[f * params.views + v];
        if (m == 0.0) { continue; }
        sum += m * w_at(((f * params.views + v) * params.joints + j) * 3u);
    }
    let n = frame_views(f);
    var mean = vec3<f32>(0.0);
    if (n > 0.0) { mean = sum / n; }
    wbar_out[i * 3u] = mean.x;
    wbar_out[i * 3u + 1u] = mean.y;
    wbar_out[i * 3u + 2u] = mean.z;
}

// dW_fij += (m_fi / n_f) dWbar_fj, one thread per (sample, joint).
@compute @workgroup_size(WG)
fn mean_pose_backward(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = element_index(gid, nwg);
    if (i >= params.frames * params.views * params.joints) { return; }
    let s = i / params.joints;
    let j = i % params.joints;
    let m = view_mask[s];
    if (m == 0.0) { return; }
    let f = s / params.views;
    let g = m / frame_views(f) * dwbar_at((f * params.joints + j) * 3u);
    dw_acc[i * 3u] += g.x;
    dw_acc[i * 3u + 1u] += g.y;
    dw_acc[i * 3u + 2u] += g.z;
}

// xbar = K[0:2,0:2] p + K[0:2,2] with p = (Y_x, Y_y) / max(depth, min_depth), Y = R (Wbar + r) + t;
// 0 for a masked view. One thread per (sample, joint).
@compute @workgroup_size(WG)
fn reproject_forward(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = element_index(gid, nwg);
    if (i >= params.frames * params.views * params.joints) { return; }
    let s = i / params.joints;
    let j = i % params.joints;
    if (view_mask[s] == 0.0) {
        xbar_out[i * 2u] = 0.0;
        xbar_out[i * 2u + 1u] = 0.0;
        return;
    }
    let f = s / params.views;
    let y = to_camera(s, wbar_at((f * params.joints + j) * 3u) + root_at(f));
    let depth = projection_depth(s, y);
    // The guard: `select` also sends a NaN depth to min_depth, as the CPU twin does.
    let z = select(params.min_depth, depth, depth >= params.min_depth);
    let p = y.xy / z;
    let k = s * 9u;
    xbar_out[i * 2u] = intr[k] * p.x + intr[k + 1u] * p.y + intr[k + 2u];
    xbar_out[i * 2u + 1u] = intr[k + 3u] * p.x + intr[k + 4u] * p.y + intr[k + 5u];
}

// dWbar_j += sum_i R_i^T dY_ij, dp = K[0:2,0:2]^T dxbar; perspective dY = (dp / z, -(dp . Y_xy) / z^2)
// (no depth term where the guard clamped z), orthographic dY = (dp / z_i, 0). One thread per
// (frame, joint), so the sum over views needs no atomics.
@compute @workgroup_size(WG)
fn reproject_backward(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = element_index(gid, nwg);
    if (i >= params.frames * params.joints) { return; }
    let f = i / params.joints;
    let j = i % params.joints;
    let a = wbar_at(i * 3u) + root_at(f);
    var acc = vec3<f32>(0.0);
    for (var v = 0u; v < params.views; v++) {
        let s = f * params.views + v;
        if (view_mask[s] == 0.0) { continue; }
        let o = (s * params.joints + j) * 2u;
        let k = s * 9u;
        let dp = vec2<f32>(intr[k] * dxbar_in[o] + intr[k + 3u] * dxbar_in[o + 1u],
                           intr[k + 1u] * dxbar_in[o] + intr[k + 4u] * dxbar_in[o + 1u]);
        let y = to_camera(s, a);
        let depth = projection_depth(s, y);
        let clamped = !(depth >= params.min_depth);
        let z = select(depth, params.min_depth, clamped);
        var dz = 0.0;
        if (params.projection == 1u && !clamped) {
            dz = -(dp.x * y.x + dp.y * y.y) / (z * z);
        }
        acc += rot_apply_t(s, vec3<f32>(dp / z, dz));
    }
    dwbar_acc[i * 3u] += acc.x;
    dwbar_acc[i * 3u + 1u] += acc.y;
    dwbar_acc[i * 3u + 2u] += acc.z;
}

// ---- The whole loss of a frame's joint in one pass ----------------------------------------------
//
// `frame_loss`: one invocation per (frame, joint) runs, for that joint in every view of the frame,
// what the op kernels above and in `loss.wgsl` run one after the other: un-normalise, rotate to
// the world, the mean over views, the consistency, re-projection and strong terms (written to
// `partial_out` for `reduce_terms`), and the backward of the step's supervision down to dX_N,
// which it writes (not accumulates): every element of (S, 3J), 0 for masked views. Nothing is
// stored in between; values needed twice are recomputed. Each sum runs in the order of the op
// kernels (views ascending, components x, y, z), so the result is theirs up to FMA contraction.
// Bindings: 0-8 and 20 as above, plus the loss inputs and the partial terms below. The training
// step uses it where the device allows 14 storage buffers per stage (`gpu::loss`).

@group(0) @binding(24) var<storage, read> x2d_in: array<f32>;
@group(0) @binding(25) var<storage, read> vis_in: array<f32>;
@group(0) @binding(26) var<storage, read> target3d_in: array<f32>;
@group(0) @binding(27) var<storage, read> target_w_in: array<f32>;
@group(0) @binding(28) var<storage, read_write> partial_out: array<f32>;

// X = X_N sigma + mu of joint j in sample s (camera frame).
fn camera_x(s: u32, j: u32) -> vec3<f32> {
    let e = (s * params.joints + j) * 3u;
    let c = j * 3u;
    return vec3<f32>(x_n[e] * sigma[c] + mu[c], x_n[e + 1u] * sigma[c + 1u] + mu[c + 1u],
                     x_n[e + 2u] * sigma[c + 2u] + mu[c + 2u]);
}

// The 3D terms' Huber (L_M, L_S) summed over a residual vector in mm, in the length unit.
fn huber3(r: vec3<f32>) -> f32 {
    return huber_length(r.x) + huber_length(r.y) + huber_length(r.z);
}

fn huber_derivative3(r: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(huber_length_derivative(r.x), huber_length_derivative(r.y), huber_length_derivative(r.z));
}

@compute @workgroup_size(WG)
fn frame_loss(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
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
    let a = wbar + root_at(f);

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
            let x = camera_x(s, j);
            let r = wbar - rot_apply_t(s, x);
            t_m = huber3(r) * m;
            // reproject_forward, then reprojection_loss_forward
            let y = to_camera(s, a);
            let depth = projection_depth(s, y);
            let clamped = !(depth >= params.min_depth);
            let z = select(depth, params.min_depth, clamped);
            let pp = y.xy / z;
            let k = s * 9u;
            let xbar = vec2<f32>(intr[k] * pp.x + intr[k + 1u] * pp.y + intr[k + 2u],
                                 intr[k + 3u] * pp.x + intr[k + 4u] * pp.y + intr[k + 5u]);
            let d2 = xbar - vec2<f32>(x2d_in[p * 2u], x2d_in[p * 2u + 1u]);
            let wt = m * vis_in[p];
            if (wt != 0.0) {
                t_r = wt * (huber(d2.x) + huber(d2.y));
            }
            // strong_loss_forward
            let wt3 = m * target_w_in[p];
            if (wt3 != 0.0) {
                let e = p * 3u;
                t_s = huber3(x - vec3<f32>(target3d_in[e], target3d_in[e + 1u], target3d_in[e + 2u])) * wt3;
            }
            if (weak) {
                // reprojection_loss_backward, reproject_backward (a view with wt = 0 adds zero)
                if (wt != 0.0) {
                    let q = params.dl_r * params.inv_n_r * wt;
                    let dxbar = vec2<f32>(q * huber_derivative(d2.x), q * huber_derivative(d2.y));
                    let dp = vec2<f32>(intr[k] * dxbar.x + intr[k + 3u] * dxbar.y, intr[k + 1u] * dxbar.x + intr[k + 4u] * dxbar.y);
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
        partial_out[p] = t_m;
        partial_out[pairs + p] = t_r;
        partial_out[2u * pairs + p] = t_s;
    }
    var dwbar = dwbar_reproject;
    if (params.detach_mean == 0u) {
        dwbar += dwbar_consistency;
    }

    // Down to dX_N, view by view.
    let c = j * 3u;
    let sig = vec3<f32>(sigma[c], sigma[c + 1u], sigma[c + 2u]);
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
                let wt3 = m * target_w_in[p];
                if (wt3 != 0.0) {
                    let e = p * 3u;
                    let q = params.dl_s * params.inv_n_s * wt3;
                    g = q * huber_derivative3(x - vec3<f32>(target3d_in[e], target3d_in[e + 1u], target3d_in[e + 2u]));
                }
            }
        }
        // unnormalize_backward
        let d = g * sig;
        dx_n_acc[p * 3u] = d.x;
        dx_n_acc[p * 3u + 1u] = d.y;
        dx_n_acc[p * 3u + 2u] = d.z;
    }
}
