// Linear layers: Y = X W^T + b and its gradients, as one register-blocked product
//   C (M, N) = sum_k A(m, k) B(k, n)
// whose operands are read through strides, so forward, input gradient and weight gradient share
// one tile loop.
//
// Tiling (chosen per adapter through the override constants, see `gpu::kernels::linear::LinearTile`):
// each invocation computes a TM x 4 block of C, TM rows by one vec4 of columns; a workgroup is a
// single row of WG_X invocations, so all its invocations share the same TM rows of A: every load
// of A is the same address across a workgroup, leaving one lane-varying load of B per 4 x TM
// fused multiply-adds. (Mesa 22.3's llvmpipe does not turn those uniform loads into one scalar
// load inside a loop, so on CPU adapters the textured kernels of `linear_tex.wgsl` run instead;
// this is the kernel of every other adapter.) No workgroup memory and no barriers. The grid is
// walked with grid-stride loops, so any dispatch size computes all of C (the
// network dispatches exactly one tile per invocation). Out-of-range rows and columns are clamped
// on load (always valid memory) and skipped on store, so no size has to be a multiple of the tile.
//
// Shapes (row-major):
//   X (B, in), W (out, in), W^T (in, out), b (out), Y (B, out), dY (B, out), dX (B, in), dW (out, in),
//   db (out)

struct LinearDims {
    rows: u32,     // B
    in_dim: u32,   // in
    out_dim: u32,  // out
    _pad: u32,
}

@group(0) @binding(0) var<uniform> dims: LinearDims;
@group(0) @binding(1) var<storage, read> lhs: array<f32>;
@group(0) @binding(2) var<storage, read> rhs: array<f32>;
@group(0) @binding(3) var<storage, read> bias: array<f32>;
@group(0) @binding(4) var<storage, read_write> result: array<f32>;

// Rows of C per invocation, 1 to MAX_TM.
override TM: u32 = 8u;
// Invocations per workgroup, all along the columns of C.
override WG_X: u32 = 64u;
const MAX_TM: u32 = 8u;
// Workgroup sizes of the transpose and the bias gradient (`gpu::kernels::linear`).
override TRANSPOSE_WG: u32 = 256u;
override BIAS_WG: u32 = 64u;
// Columns of C per invocation: one vec4 accumulator per row.
const TN: u32 = 4u;

// The TM x 4 block of C starting at (m0, n0); A(m, k) = lhs[m * a_sm + k * a_sk],
// B(k, n) = rhs[k * b_sk + n * b_sn].
fn product_tile(m0: u32, n0: u32, m: u32, n: u32, k: u32,
                a_sm: u32, a_sk: u32, b_sk: u32, b_sn: u32) -> array<vec4<f32>, MAX_TM> {
    var acc: array<vec4<f32>, MAX_TM>;
    var a_base: array<u32, MAX_TM>;
    for (var r = 0u; r < TM; r++) {
        a_base[r] = min(m0 + r, m - 1u) * a_sm;
    }
    let b_base = vec4<u32>(min(n0, n - 1u), min(n0 + 1u, n - 1u), min(n0 + 2u, n - 1u),
                           min(n0 + 3u, n - 1u)) * b_sn;
    for (var kk = 0u; kk < k; kk++) {
        let bo = kk * b_sk;
        let bv = vec4<f32>(rhs[bo + b_base.x], rhs[bo + b_base.y], rhs[bo + b_base.z], rhs[bo + b_base.w]);
        let ao = kk * a_sk;
        for (var r = 0u; r < TM; r++) {
            acc[r] = fma(vec4<f32>(lhs[a_base[r] + ao]), bv, acc[r]);
        }
    }
    return acc;
}

fn store_tile(m0: u32, n0: u32, m: u32, n: u32, acc: array<vec4<f32>, MAX_TM>, add: vec4<f32>) {
    for (var r = 0u; r < TM; r++) {
        let row = m0 + r;
        if (row >= m) { break; }
        let v = acc[r] + add;
        for (var c = 0u; c < TN; c++) {
            let col = n0 + c;
            if (col < n) { result[row * n + col] = v[c]; }
        }
    }
}

// Y (B, out) = X (B, in) W^T + b, reading W^T (in, out) as made by `linear_transpose`, so that
// neighbouring invocations read neighbouring columns (W itself would put them `in` floats apart).
//   lhs = X, rhs = W^T, bias = b, result = Y
@compute @workgroup_size(WG_X)
fn linear_forward(@builtin(workgroup_id) wid: vec3<u32>, @builtin(global_invocation_id) gid: vec3<u32>,
                  @builtin(num_workgroups) nwg: vec3<u32>) {
    let m = dims.rows;
    let n = dims.out_dim;
    for (var m0 = wid.y * TM; m0 < m; m0 += nwg.y * TM) {
        for (var n0 = gid.x * TN; n0 < n; n0 += nwg.x * WG_X * TN) {
            let acc = product_tile(m0, n0, m, n, dims.in_dim, dims.in_dim, 1u, dims.out_dim, 1u);
            var bv: vec4<f32>;
            for (var c = 0u; c < TN; c++) { bv[c] = bias[min(n0 + c, n - 1u)]; }
            store_tile(m0, n0, m, n, acc, bv);
        }
    }
}

// W^T (in, out) from W (out, in): lhs = W, result = W^T; one invocation per element of W^T,
// laid over a 2D grid of TRANSPOSE_WG-wide workgroups (i = gid.x + gid.y * TRANSPOSE_WG * num_workgroups.x).
@compute @workgroup_size(TRANSPOSE_WG)
fn linear_transpose(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let i = gid.x + gid.y * nwg.x * TRANSPOSE_WG;
    if (i >= dims.in_dim * dims.out_dim) { return; }
    let r = i / dims.out_dim;  // input feature
    let c = i % dims.out_dim;  // output feature
    result[i] = lhs[c * dims.in_dim + r];
}

// dX (B, in) = dY (B, out) W (out, in).   lhs = dY, rhs = W, result = dX
@compute @workgroup_size(WG_X)
fn linear_backward_input(@builtin(workgroup_id) wid: vec3<u32>, @builtin(global_invocation_id) gid: vec3<u32>,
                         @builtin(num_workgroups) nwg: vec3<u32>) {
    let m = dims.rows;
    let n = dims.in_dim;
    for (var m0 = wid.y * TM; m0 < m; m0 += nwg.y * TM) {
        for (var n0 = gid.x * TN; n0 < n; n0 += nwg.x * WG_X * TN) {
            let acc = product_tile(m0, n0, m, n, dims.out_dim, dims.out_dim, 1u, dims.in_dim, 1u);
            store_tile(m0, n0, m, n, acc, vec4<f32>(0.0));
        }
    }
}

// dW (out, in) = dY^T (out, B) X (B, in).   lhs = dY, rhs = X, result = dW
@compute @workgroup_size(WG_X)
fn linear_backward_weight(@builtin(workgroup_id) wid: vec3<u32>, @builtin(global_invocation_id) gid: vec3<u32>,
                          @builtin(num_workgroups) nwg: vec3<u32>) {
    let m = dims.out_dim;
    let n = dims.in_dim;
    for (var m0 = wid.y * TM; m0 < m; m0 += nwg.y * TM) {
        for (var n0 = gid.x * TN; n0 < n; n0 += nwg.x * WG_X * TN) {
            let acc = product_tile(m0, n0, m, n, dims.rows, 1u, dims.out_dim, dims.in_dim, 1u);
            store_tile(m0, n0, m, n, acc, vec4<f32>(0.0));
        }
    }
}

// db (out) = sum over rows of dY (B, out).   lhs = dY, result = db; one invocation per output.
@compute @workgroup_size(BIAS_WG)
fn linear_backward_bias(@builtin(global_invocation_id) gid: vec3<u32>) {
    let o = gid.x;
    if (o >= dims.out_dim) { return; }
    var s = 0.0;
    for (var b = 0u; b < dims.rows; b++) {
        s += lhs[b * dims.out_dim + o];
    }
    result[o] = s;
}
