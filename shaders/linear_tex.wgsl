// Linear layers for CPU adapters (lavapipe): the same products as `linear.wgsl`, with both
// operands read from rgba32float textures and one of them shared across a subgroup.
//
// Why textures: Mesa 22.3's llvmpipe compiles every storage-buffer load inside a loop (even one
// whose address is the same for all lanes) to a loop over the SIMD lanes with a bounds check and
// a branch per lane, and the register kernel of `linear.wgsl` spends nearly all its time there;
// a texel fetch is a branch-free gather of four floats per lane. Why subgroups: the operand whose
// values are the same for every lane (a row of A) is fetched once per subgroup, one row per lane,
// and handed to every lane by `subgroupBroadcast`, which is one register extract on llvmpipe.
// Measured on 2 cores (128 x 1024 x 1024, see BENCHMARKS.md): about 23 GFLOP/s, against about 3
// for the register kernel.
//
// Packed operands. A matrix T (rows, cols) is packed as a texture of ceil(cols / 4) x
// pad4(rows) texels, texel (x, y) = T[y, 4x .. 4x + 4], zero outside T (pad4 rounds up to a
// multiple of 4). `pack` writes one from a row-major storage buffer S, either T = S or T = S^T.
//
// Products. C (M, N) = A (M, K) B (K, N) with A and B packed: A is read as texel (k4, m), B as
// texel (n4, k), so K is padded with zeros in both. Each invocation computes 8 rows x 4 columns
// of C: rows m0 .. m0 + 8 of its workgroup, columns 4 n4 .. 4 n4 + 4. Lane l of a subgroup
// fetches row m0 + l of A (this needs subgroups of at least 8 lanes, checked on the host), and
// every lane takes row r from lane r. C is stored as is or transposed, with a bias per row.
//
// The network uses three products per linear layer, with W (out, in), X (R, in), dZ (R, out):
//   forward       Z^T (out, R) = W   X^T    stored transposed into Z (R, out), bias per output
//   input grad    dX  (R, in)  = dZ  W      stored as is
//   weight grad   dW^T (in, out) = X^T dZ   stored transposed into dW (out, in)
// so three packed textures serve them all: W, X^T (made in the forward, kept for the backward)
// and dZ. Every output element is one fma chain over k = 0, 1, ..., K - 1, the order of the
// storage-buffer kernels and of the CPU reference.

struct PackDims {
    rows: u32,       // rows of S
    cols: u32,       // columns of S
    transpose: u32,  // 1: T = S^T
    _pad: u32,
}

@group(0) @binding(0) var<uniform> pack_dims: PackDims;
@group(0) @binding(1) var<storage, read> src: array<f32>;
@group(0) @binding(2) var packed: texture_storage_2d<rgba32float, write>;
// The same binding as `src`, read four floats at a time where rows of T are whole texels.
@group(0) @binding(3) var<storage, read> src4: array<vec4<f32>>;

// One invocation per texel of the packed extent of T, on a 2D grid of 64-wide workgroups.
// Texel columns per workgroup (`gpu::kernels::linear_tex::PACK_WG`).
override PACK_WG: u32 = 64u;

@compute @workgroup_size(PACK_WG)
fn pack(@builtin(global_invocation_id) gid: vec3<u32>) {
    let t = pack_dims.transpose != 0u;
    let t_rows = select(pack_dims.rows, pack_dims.cols, t);
    let t_cols = select(pack_dims.cols, pack_dims.rows, t);
    let x = gid.x;
    let y = gid.y;
    if (x >= (t_cols + 3u) / 4u || y >= ((t_rows + 3u) / 4u) * 4u) {
        return;
    }
    if (!t && pack_dims.cols % 4u == 0u) {
        // One vec4 load per texel (a storage load costs a loop over the lanes on llvmpipe).
        var w = vec4<f32>(0.0);
        if (y < t_rows) {
            w = src4[(y * pack_dims.cols) / 4u + x];
        }
        textureStore(packed, vec2<u32>(x, y), w);
        return;
    }
    let last = pack_dims.rows * pack_dims.cols - 1u;
    var v = vec4<f32>(0.0);
    for (var j = 0u; j < 4u; j++) {
        let c = x * 4u + j;
        // T[y, c] = S[y, c] or S[c, y]
        let i = select(y * pack_dims.cols + c, c * pack_dims.cols + y, t);
        v[j] = select(0.0, src[min(i, last)], y < t_rows && c < t_cols);
    }
    textureStore(packed, vec2<u32>(x, y), v);
}

struct ProductDims {
    m: u32,
    n: u32,
    k4: u32,         // ceil(K / 4)
    transpose: u32,  // 1: store C^T, C[m, n] at result[n * M + m]
    bias: u32,       // 1: add bias[m] to row m
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> dims: ProductDims;
@group(0) @binding(1) var a_tex: texture_2d<f32>;
@group(0) @binding(2) var b_tex: texture_2d<f32>;
@group(0) @binding(3) var<storage, read> bias: array<f32>;
@group(0) @binding(4) var<storage, read_write> result: array<f32>;
// The same binding as `result`, written a vec4 at a time where rows of the stored matrix are
// whole vec4s (N % 4 == 0 stored as is, M % 4 == 0 stored transposed): 8 stores instead of 32.
@group(0) @binding(5) var<storage, read_write> result4: array<vec4<f32>>;

// Columns of C per workgroup / 4 (at least the subgroup size).
override WG_X: u32 = 64u;

// acc + a.x * b0 + a.y * b1 + a.z * b2 + a.w * b3, in that order.
fn axpy4(acc: vec4<f32>, a: vec4<f32>, b0: vec4<f32>, b1: vec4<f32>, b2: vec4<f32>, b3: vec4<f32>) -> vec4<f32> {
    var s = fma(vec4<f32>(a.x), b0, acc);
    s = fma(vec4<f32>(a.y), b1, s);
    s = fma(vec4<f32>(a.z), b2, s);
    return fma(vec4<f32>(a.w), b3, s);
}

@compute @workgroup_size(WG_X)
fn product(@builtin(workgroup_id) wid: vec3<u32>, @builtin(global_invocation_id) gid: vec3<u32>,
           @builtin(subgroup_invocation_id) lane: u32) {
    let m0 = wid.y * 8u;
    let n4 = gid.x;
    var acc: array<vec4<f32>, 8>;
    // Every lane runs the whole loop (no early exit before the broadcasts): lanes past the
    // edges of C fetch clamped or zero texels and store nothing.
    for (var k4 = 0u; k4 < dims.k4; k4++) {
        let mine = textureLoad(a_tex, vec2<u32>(k4, m0 + lane), 0);
        let k = k4 * 4u;
        let b0 = textureLoad(b_tex, vec2<u32>(n4, k), 0);
        let b1 = textureLoad(b_tex, vec2<u32>(n4, k + 1u), 0);
        let b2 = textureLoad(b_tex, vec2<u32>(n4, k + 2u), 0);
        let b3 = textureLoad(b_tex, vec2<u32>(n4, k + 3u), 0);
        acc[0] = axpy4(acc[0], subgroupBroadcast(mine, 0u), b0, b1, b2, b3);
        acc[1] = axpy4(acc[1], subgroupBroadcast(mine, 1u), b0, b1, b2, b3);
        acc[2] = axpy4(acc[2], subgroupBroadcast(mine, 2u), b0, b1, b2, b3);
        acc[3] = axpy4(acc[3], subgroupBroadcast(mine, 3u), b0, b1, b2, b3);
        acc[4] = axpy4(acc[4], subgroupBroadcast(mine, 4u), b0, b1, b2, b3);
        acc[5] = axpy4(acc[5], subgroupBroadcast(mine, 5u), b0, b1, b2, b3);
        acc[6] = axpy4(acc[6], subgroupBroadcast(mine, 6u), b0, b1, b2, b3);
        acc[7] = axpy4(acc[7], subgroupBroadcast(mine, 7u), b0, b1, b2, b3);
    }
    // Store loops have constant trip counts and no `break`, so that they unroll and `acc` stays
    // in registers (a dynamically indexed `acc` lives in memory on llvmpipe: 2x slower overall).
    var add: array<f32, 8>;
    for (var r = 0u; r < 8u; r++) {
        if (dims.bias != 0u) {
            add[r] = bias[min(m0 + r, dims.m - 1u)];
        }
    }
    if (dims.transpose == 0u && dims.n % 4u == 0u) {
        if (n4 * 4u < dims.n) {
            for (var r = 0u; r < 8u; r++) {
                let row = m0 + r;
                if (row < dims.m) {
                    result4[(row * dims.n) / 4u + n4] = acc[r] + vec4<f32>(add[r]);
                }
            }
        }
        return;
    }
    if (dims.transpose != 0u && dims.m % 4u == 0u) {
        // Column col of C is row col of C^T: rows m0 .. m0 + 8 of it are two vec4s.
        for (var c = 0u; c < 4u; c++) {
            let col = n4 * 4u + c;
            for (var h = 0u; h < 2u; h++) {
                let row = m0 + 4u * h;
                if (col < dims.n && row < dims.m) {
                    let v = vec4<f32>(acc[4u * h][c] + add[4u * h], acc[4u * h + 1u][c] + add[4u * h + 1u],
                                      acc[4u * h + 2u][c] + add[4u * h + 2u], acc[4u * h + 3u][c] + add[4u * h + 3u]);
                    result4[(col * dims.m + row) / 4u] = v;
                }
            }
        }
        return;
    }
    for (var r = 0u; r < 8u; r++) {
        let row = m0 + r;
        for (var c = 0u; c < 4u; c++) {
            let col = n4 * 4u + c;
            if (row < dims.m && col < dims.n) {
                let i = select(row * dims.n + col, col * dims.m + row, dims.transpose != 0u);
                result[i] = acc[r][c] + add[r];
            }
        }
    }
}
