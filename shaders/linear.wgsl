// Linear layers: Y = X W^T + b and its gradients, as one workgroup-tiled product
//   C (M, N) = sum_k A(m, k) B(k, n)
// over operands read in the layout they already have, so that no transpose is ever made:
//
//   linear_forward          Y  (B, out) = X  (B, in)  W^T     A = X  rows of k,  B^T = W  rows of k
//   linear_backward_input   dX (B, in)  = dY (B, out) W       A = dY rows of k,  B   = W  rows of n
//   linear_backward_weight  dW (out, in) = dY^T X             A^T = dY rows of m, B  = X  rows of n
//
// Tiling (the override constants; the candidates are `gpu::kernels::linear_tile::LinearTile`):
// a workgroup computes a BM x BN block of C with WG_Y x WG_X invocations, each a TM x TN register
// block. For each step of BK along k, the workgroup copies the BM x BK block of A and the BK x BN
// block of B from the storage buffers into workgroup memory (one vec4 per load, in the operand's
// own layout: a row of k, m or n four floats at a time), waits at a barrier, and every invocation
// then reads its TM rows of A and TN columns of B from there, four floats per read, for
// 4 TM TN multiply-adds per TM + TN reads. A row of a workgroup tile is padded by four floats so
// that neighbouring invocations' vec4 reads fall in different banks.
//
// Every element of C is one chain of fused multiply-adds over k = 0, 1, ..., K-1 in order, from
// 0, whatever the tile; out-of-range parts of a tile are read as zeros, which leave the chain
// unchanged (fma(0, 0, c) = c), so every tile gives the same bits on a given adapter and the tile
// is a pure speed choice. No atomics; rows and columns of any size are masked, not rounded.
//
// Operands are bound as vec4 arrays (their bindings are rounded up to whole vec4s); an operand
// whose rows are not whole vec4s (a row length or stride not a multiple of 4: the first layer's
// 2J or 3J inputs, the last layer's 3J outputs) is read one float at a time instead, chosen when
// the pipeline is made (A_VEC4, B_VEC4): CPU adapters execute both sides of a branch, so the
// choice cannot be a run-time one.
//
// Shapes (row-major):
//   X (B, in), W (out, in), b (out), Y (B, out), dY (B, out), dX (B, in), dW (out, in), db (out)

struct LinearDims {
    rows: u32,     // B
    in_dim: u32,   // in
    out_dim: u32,  // out
    _pad: u32,
}

@group(0) @binding(0) var<uniform> dims: LinearDims;
@group(0) @binding(1) var<storage, read> lhs: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> rhs: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> bias: array<f32>;
@group(0) @binding(4) var<storage, read_write> result: array<f32>;

// The tile: BM x BN of C per workgroup, BK of k per step, TM x TN of C per invocation
// (TM, TN multiples of 4, at most MAX_T), WG_X = BN / TN and WG_Y = BM / TM invocations.
override BM: u32 = 64u;
override BN: u32 = 64u;
override BK: u32 = 16u;
override TM: u32 = 4u;
override TN: u32 = 4u;
override WG_X: u32 = 16u;
override WG_Y: u32 = 16u;
// vec4s of the workgroup tiles of A and B: (BM + 4) x (BK + 4) floats hold A in either layout
// (BM rows of BK + 4, or BK rows of BM + 4), and the same for B with BN.
override TILE_A_LEN: u32 = 340u;
override TILE_B_LEN: u32 = 340u;
// Whether the k-steps go through workgroup memory (the tiles above, two barriers a step), or
// every invocation reads its rows and columns straight from the storage buffers (no workgroup
// memory, no barrier): the same reads and sums, so the same bits. A tile parameter like the
// others, chosen by timing: CPU adapters run each barrier as a switch between the workgroup's
// SIMD groups, which costs more there than the loads it saves.
override STAGED: bool = true;
// Whether A's and B's rows are read as whole vec4s.
override A_VEC4: bool = true;
override B_VEC4: bool = true;
// Workgroup size of the bias gradient (`gpu::kernels::linear`).
override BIAS_WG: u32 = 64u;
const MAX_T: u32 = 8u;

var<workgroup> tile_a: array<vec4<f32>, TILE_A_LEN>;
var<workgroup> tile_b: array<vec4<f32>, TILE_B_LEN>;

// Four consecutive floats (r, c..c+4) of the row-major matrix of `rows` rows and `cols` columns,
// row stride `ld`, held by `lhs` (zeros outside it).
fn lhs4(r: u32, c: u32, rows: u32, cols: u32, ld: u32) -> vec4<f32> {
    let i = r * ld + c;
    if (A_VEC4) {
        let inside = r < rows && c < cols;
        return select(vec4<f32>(0.0), lhs[select(0u, i >> 2u, inside)], inside);
    }
    var v: vec4<f32>;
    for (var j = 0u; j < 4u; j++) {
        let inside = r < rows && c + j < cols;
        let e = select(0u, i + j, inside);
        v[j] = select(0.0, lhs[e >> 2u][e & 3u], inside);
    }
    return v;
}

// `lhs4` for `rhs`.
fn rhs4(r: u32, c: u32, rows: u32, cols: u32, ld: u32) -> vec4<f32> {
    let i = r * ld + c;
    if (B_VEC4) {
        let inside = r < rows && c < cols;
        return select(vec4<f32>(0.0), rhs[select(0u, i >> 2u, inside)], inside);
    }
    var v: vec4<f32>;
    for (var j = 0u; j < 4u; j++) {
        let inside = r < rows && c + j < cols;
        let e = select(0u, i + j, inside);
        v[j] = select(0.0, rhs[e >> 2u][e & 3u], inside);
    }
    return v;
}

// One k-step's block of an operand as stored: rows r0.. and columns c0.. of a row-major matrix
// of `rows` x `cols` with row stride `ld` (rows of k, or rows of m or n); `stride` is the padded
// row length of its workgroup tile in vec4s.
struct Block {
    r0: u32,
    c0: u32,
    rows: u32,
    cols: u32,
    ld: u32,
    stride: u32,
}

// vec4 `c4` of row `t` of A's block: from the workgroup tile, or from `lhs` itself.
fn read_a(b: Block, t: u32, c4: u32) -> vec4<f32> {
    if (STAGED) { return tile_a[t * b.stride + c4]; }
    return lhs4(b.r0 + t, b.c0 + 4u * c4, b.rows, b.cols, b.ld);
}

// `read_a` for B.
fn read_b(b: Block, t: u32, c4: u32) -> vec4<f32> {
    if (STAGED) { return tile_b[t * b.stride + c4]; }
    return rhs4(b.r0 + t, b.c0 + 4u * c4, b.rows, b.cols, b.ld);
}

// Copies the k-step's blocks of A (`a_len` rows of `a_width`) and B into workgroup memory, all
// `WG_X WG_Y` invocations a vec4 at a time, and waits for them (nothing when not STAGED).
fn stage(a: Block, a_len: u32, a_width: u32, b: Block, b_len: u32, b_width: u32, lid: u32) {
    if (!STAGED) { return; }
    let a4 = a_width / 4u;
    for (var i = lid; i < a_len * a4; i += WG_X * WG_Y) {
        let t = i / a4;
        let c4 = i % a4;
        tile_a[t * a.stride + c4] = lhs4(a.r0 + t, a.c0 + 4u * c4, a.rows, a.cols, a.ld);
    }
    let b4 = b_width / 4u;
    for (var i = lid; i < b_len * b4; i += WG_X * WG_Y) {
        let t = i / b4;
        let c4 = i % b4;
        tile_b[t * b.stride + c4] = rhs4(b.r0 + t, b.c0 + 4u * c4, b.rows, b.cols, b.ld);
    }
    workgroupBarrier();
}

// The end of a k-step: no invocation overwrites the tiles while another still reads them.
fn unstage() {
    if (STAGED) { workgroupBarrier(); }
}

// The register block plus the outer product of a column of A (TM values, for one k) and a row
// of B (TN values, the same k): acc[r][c] = fma(a[r], b[c], acc[r][c]).
fn outer(acc: ptr<function, array<f32, 64>>, a: array<f32, MAX_T>, b: array<f32, MAX_T>) {
    for (var r = 0u; r < TM; r++) {
        for (var c = 0u; c < TN; c++) {
            (*acc)[r * MAX_T + c] = fma(a[r], b[c], (*acc)[r * MAX_T + c]);
        }
    }
}

// Component `i` of each of `count` vec4s: one k of TM rows (or TN columns) read along k. `i` is
// a constant at every call, so that no vector is indexed at run time (a CPU adapter would keep
// the block in memory then).
fn lane(v: array<vec4<f32>, MAX_T>, i: u32, count: u32) -> array<f32, MAX_T> {
    var out: array<f32, MAX_T>;
    for (var r = 0u; r < count; r++) { out[r] = v[r][i]; }
    return out;
}

// `count` floats held as vec4s of four consecutive elements each, as one array.
fn unpack(v: array<vec4<f32>, 2>, count: u32) -> array<f32, MAX_T> {
    var out: array<f32, MAX_T>;
    for (var r = 0u; r < count; r++) { out[r] = v[r / 4u][r % 4u]; }
    return out;
}

// An invocation's TN columns of row `t` of B's block (rows of n): every WG_X-th vec4 from `tx`.
fn b_row(b: Block, t: u32, tx: u32) -> array<vec4<f32>, 2> {
    var out: array<vec4<f32>, 2>;
    for (var j = 0u; j < TN / 4u; j++) { out[j] = read_b(b, t, tx + j * WG_X); }
    return out;
}

// An invocation's TM rows of row `t` of A's block (rows of m): every WG_Y-th vec4 from `ty`.
fn a_row(a: Block, t: u32, ty: u32) -> array<vec4<f32>, 2> {
    var out: array<vec4<f32>, 2>;
    for (var i = 0u; i < TM / 4u; i++) { out[i] = read_a(a, t, ty + i * WG_Y); }
    return out;
}

// Stores the register block, C(row, col) = acc[r][c], masked to M x N; the block's rows and
// columns are laid out as `block_index` says. The rows are written out one call each: a loop
// over them would be too long for a compiler to unroll at 8 x 8, and a block indexed at run time
// is kept in memory instead of registers.
fn store(acc: ptr<function, array<f32, 64>>, m0: u32, n0: u32, m: u32, n: u32, ty: u32, tx: u32,
         rows_vec4: bool, cols_vec4: bool) {
    store_row(acc, 0u, m0, n0, m, n, ty, tx, rows_vec4, cols_vec4);
    store_row(acc, 1u, m0, n0, m, n, ty, tx, rows_vec4, cols_vec4);
    store_row(acc, 2u, m0, n0, m, n, ty, tx, rows_vec4, cols_vec4);
    store_row(acc, 3u, m0, n0, m, n, ty, tx, rows_vec4, cols_vec4);
    store_row(acc, 4u, m0, n0, m, n, ty, tx, rows_vec4, cols_vec4);
    store_row(acc, 5u, m0, n0, m, n, ty, tx, rows_vec4, cols_vec4);
    store_row(acc, 6u, m0, n0, m, n, ty, tx, rows_vec4, cols_vec4);
    store_row(acc, 7u, m0, n0, m, n, ty, tx, rows_vec4, cols_vec4);
}

// Row `r` of the register block (nothing when r >= TM).
fn store_row(acc: ptr<function, array<f32, 64>>, r: u32, m0: u32, n0: u32, m: u32, n: u32,
             ty: u32, tx: u32, rows_vec4: bool, cols_vec4: bool) {
    if (r >= TM) { return; }
    let row = m0 + block_index(ty, r, WG_Y, rows_vec4);
    for (var c = 0u; c < TN; c++) {
        let col = n0 + block_index(tx, c, WG_X, cols_vec4);
        if (row < m && col < n) {
            result[row * n + col] = (*acc)[r * MAX_T + c];
        }
    }
}

// Position in the block of C of element `e` of invocation `id`'s register block: every WG-th
// element (`vec4_groups` false), or every WG-th group of four (true).
fn block_index(id: u32, e: u32, wg: u32, vec4_groups: bool) -> u32 {
    if (vec4_groups) {
        return 4u * (id + (e / 4u) * wg) + e % 4u;
    }
    return id + e * wg;
}

// Y (B, out) = X (B, in) W^T + b.   lhs = X, rhs = W, bias = b, result = Y
// A(m, k) = X[m, k] and B(k, n) = W[n, k]: both blocks are rows of k, read along k.
@compute @workgroup_size(WG_X, WG_Y)
fn linear_forward(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>,
                  @builtin(num_workgroups) nwg: vec3<u32>) {
    let m = dims.rows;
    let n = dims.out_dim;
    let k = dims.in_dim;
    let flat = lid.x + lid.y * WG_X;
    for (var m0 = wid.y * BM; m0 < m; m0 += nwg.y * BM) {
        for (var n0 = wid.x * BN; n0 < n; n0 += nwg.x * BN) {
            var acc: array<f32, 64>;
            for (var k0 = 0u; k0 < k; k0 += BK) {
                let ab = Block(m0, k0, m, k, k, BK / 4u + 1u);
                let bb = Block(n0, k0, n, k, k, BK / 4u + 1u);
                stage(ab, BM, BK, bb, BN, BK, flat);
                for (var k4 = 0u; k4 < BK / 4u; k4++) {
                    var a: array<vec4<f32>, MAX_T>;
                    var b: array<vec4<f32>, MAX_T>;
                    for (var r = 0u; r < TM; r++) { a[r] = read_a(ab, lid.y + r * WG_Y, k4); }
                    for (var c = 0u; c < TN; c++) { b[c] = read_b(bb, lid.x + c * WG_X, k4); }
                    outer(&acc, lane(a, 0u, TM), lane(b, 0u, TN));
                    outer(&acc, lane(a, 1u, TM), lane(b, 1u, TN));
                    outer(&acc, lane(a, 2u, TM), lane(b, 2u, TN));
                    outer(&acc, lane(a, 3u, TM), lane(b, 3u, TN));
                }
                unstage();
            }
            for (var c = 0u; c < TN; c++) {
                let b = bias[min(n0 + lid.x + c * WG_X, n - 1u)];
                for (var r = 0u; r < TM; r++) { acc[r * MAX_T + c] += b; }
            }
            store(&acc, m0, n0, m, n, lid.y, lid.x, false, false);
        }
    }
}

// dX (B, in) = dY (B, out) W (out, in).   lhs = dY, rhs = W, result = dX
// A(m, k) = dY[m, k]: rows of k; B(k, n) = W[k, n]: rows of n, each invocation's columns in
// groups of four.
@compute @workgroup_size(WG_X, WG_Y)
fn linear_backward_input(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>,
                         @builtin(num_workgroups) nwg: vec3<u32>) {
    let m = dims.rows;
    let n = dims.in_dim;
    let k = dims.out_dim;
    let flat = lid.x + lid.y * WG_X;
    for (var m0 = wid.y * BM; m0 < m; m0 += nwg.y * BM) {
        for (var n0 = wid.x * BN; n0 < n; n0 += nwg.x * BN) {
            var acc: array<f32, 64>;
            for (var k0 = 0u; k0 < k; k0 += BK) {
                let ab = Block(m0, k0, m, k, k, BK / 4u + 1u);
                let bb = Block(k0, n0, k, n, n, BN / 4u + 1u);
                stage(ab, BM, BK, bb, BK, BN, flat);
                for (var k4 = 0u; k4 < BK / 4u; k4++) {
                    var a: array<vec4<f32>, MAX_T>;
                    for (var r = 0u; r < TM; r++) { a[r] = read_a(ab, lid.y + r * WG_Y, k4); }
                    outer(&acc, lane(a, 0u, TM), unpack(b_row(bb, 4u * k4, lid.x), TN));
                    outer(&acc, lane(a, 1u, TM), unpack(b_row(bb, 4u * k4 + 1u, lid.x), TN));
                    outer(&acc, lane(a, 2u, TM), unpack(b_row(bb, 4u * k4 + 2u, lid.x), TN));
                    outer(&acc, lane(a, 3u, TM), unpack(b_row(bb, 4u * k4 + 3u, lid.x), TN));
                }
                unstage();
            }
            store(&acc, m0, n0, m, n, lid.y, lid.x, false, true);
        }
    }
}

// dW (out, in) = dY^T (out, B) X (B, in).   lhs = dY, rhs = X, result = dW
// A(m, k) = dY[k, m]: rows of m; B(k, n) = X[k, n]: rows of n; each invocation's rows and
// columns in groups of four.
@compute @workgroup_size(WG_X, WG_Y)
fn linear_backward_weight(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_id) lid: vec3<u32>,
                          @builtin(num_workgroups) nwg: vec3<u32>) {
    let m = dims.out_dim;
    let n = dims.in_dim;
    let k = dims.rows;
    let flat = lid.x + lid.y * WG_X;
    for (var m0 = wid.y * BM; m0 < m; m0 += nwg.y * BM) {
        for (var n0 = wid.x * BN; n0 < n; n0 += nwg.x * BN) {
            var acc: array<f32, 64>;
            for (var k0 = 0u; k0 < k; k0 += BK) {
                let ab = Block(k0, m0, k, m, m, BM / 4u + 1u);
                let bb = Block(k0, n0, k, n, n, BN / 4u + 1u);
                stage(ab, BK, BM, bb, BK, BN, flat);
                for (var kk = 0u; kk < BK; kk++) {
                    outer(&acc, unpack(a_row(ab, kk, lid.y), TM), unpack(b_row(bb, kk, lid.x), TN));
                }
                unstage();
            }
            store(&acc, m0, n0, m, n, lid.y, lid.x, true, true);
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
        let e = b * dims.out_dim + o;
        s += lhs[e >> 2u][e & 3u];
    }
    result[o] = s;
}
