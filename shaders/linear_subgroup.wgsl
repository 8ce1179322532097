// The linear-layer products of `linear.wgsl` for adapters with subgroup operations: compiled as
// linear.wgsl followed by this file (`gpu::shaders::Shader::LinearSubgroup`), so the bindings,
// the override constants and the operand readers are that file's.
//
// Tile (`gpu::kernels::linear_tile`, the `/subgroup` candidates): a workgroup computes 8 rows
// of C (BM = TM = 8, WG_Y = 1) and BN = WG_X TN columns. Invocation `lid.x` holds, for all 8
// rows, its TN columns of C. For each k, lane `l` of a subgroup reads one element of A, row
// m0 + l, and `subgroupBroadcast` hands it to every lane; each invocation reads its own TN
// elements of B. That is 1 + TN reads per 8 TN multiply-adds, where the register block of
// `linear.wgsl` reads TM + TN per TM TN: on a CPU adapter, where a read of a different address
// per invocation is a loop over the SIMD lanes and a broadcast is one shuffle, about half the
// reads per multiply-add. It needs subgroups of at least 8 invocations (lanes 0-7 are read).
// Each step of four k reads all of its A and B first and then does the multiply-adds: on
// llvmpipe a read is a loop, and reads between the multiply-adds made the backward products 3x
// slower (BENCHMARKS.md, issue 29).
//
// Every element of C is the same chain of fused multiply-adds over k = 0, 1, ..., K-1 in order as
// in `linear.wgsl` (out-of-range reads are zeros, fma(0, 0, c) = c), so these tiles give the
// same bits as the others on an adapter.

// `v` of lanes 0..7 of the subgroup, in every invocation.
fn lanes8(v: f32) -> array<f32, MAX_T> {
    return array<f32, MAX_T>(
        subgroupBroadcast(v, 0u), subgroupBroadcast(v, 1u), subgroupBroadcast(v, 2u),
        subgroupBroadcast(v, 3u), subgroupBroadcast(v, 4u), subgroupBroadcast(v, 5u),
        subgroupBroadcast(v, 6u), subgroupBroadcast(v, 7u));
}

// Element (r, c) of the row-major matrix of `rows` x `cols` with row stride `ld` held by `lhs`
// (zero outside it).
fn lhs1(r: u32, c: u32, rows: u32, cols: u32, ld: u32) -> f32 {
    let inside = r < rows && c < cols;
    let e = select(0u, r * ld + c, inside);
    return select(0.0, lhs[e >> 2u][e & 3u], inside);
}

// Stores the 8 x TN block of C whose rows are m0..m0+8 and whose columns are the invocation's
// (`block_index` of `linear.wgsl`), masked to M x N.
fn store8(acc: ptr<function, array<f32, 64>>, m0: u32, n0: u32, m: u32, n: u32, tx: u32,
          cols_vec4: bool) {
    for (var r = 0u; r < 8u; r++) {
        for (var c = 0u; c < TN; c++) {
            let col = n0 + block_index(tx, c, WG_X, cols_vec4);
            if (m0 + r < m && col < n) {
                result[(m0 + r) * n + col] = (*acc)[r * MAX_T + c];
            }
        }
    }
}

// One step of four k with B in rows of n (each invocation's TN columns in groups of four, from
// `tx`): B's four rows read, then the outer products of them and A's four k (`a`, this lane's
// row of A, broadcast) added to the block, k in order.
fn multiply_rows_of_n(acc: ptr<function, array<f32, 64>>, a: vec4<f32>, bb: Block, tx: u32) {
    let b0 = unpack(b_row(bb, 0u, tx), TN);
    let b1 = unpack(b_row(bb, 1u, tx), TN);
    let b2 = unpack(b_row(bb, 2u, tx), TN);
    let b3 = unpack(b_row(bb, 3u, tx), TN);
    outer(acc, lanes8(a[0]), b0);
    outer(acc, lanes8(a[1]), b1);
    outer(acc, lanes8(a[2]), b2);
    outer(acc, lanes8(a[3]), b3);
}

// Y (B, out) = X (B, in) W^T + b, as `linear_forward`.   lhs = X, rhs = W, bias = b, result = Y
@compute @workgroup_size(WG_X, WG_Y)
fn linear_forward_subgroup(@builtin(workgroup_id) wid: vec3<u32>,
                           @builtin(local_invocation_id) lid: vec3<u32>,
                           @builtin(num_workgroups) nwg: vec3<u32>,
                           @builtin(subgroup_invocation_id) sg_lane: u32) {
    let m = dims.rows;
    let n = dims.out_dim;
    let k = dims.in_dim;
    let row = sg_lane % 8u;
    for (var m0 = wid.y * 8u; m0 < m; m0 += nwg.y * 8u) {
        for (var n0 = wid.x * BN; n0 < n; n0 += nwg.x * BN) {
            var acc: array<f32, 64>;
            for (var k0 = 0u; k0 < k; k0 += 4u) {
                let a = lhs4(m0 + row, k0, m, k, k);
                var b: array<vec4<f32>, MAX_T>;
                for (var c = 0u; c < TN; c++) { b[c] = rhs4(n0 + lid.x + c * WG_X, k0, n, k, k); }
                outer(&acc, lanes8(a[0]), lane(b, 0u, TN));
                outer(&acc, lanes8(a[1]), lane(b, 1u, TN));
                outer(&acc, lanes8(a[2]), lane(b, 2u, TN));
                outer(&acc, lanes8(a[3]), lane(b, 3u, TN));
            }
            for (var c = 0u; c < TN; c++) {
                let b = bias[min(n0 + lid.x + c * WG_X, n - 1u)];
                for (var r = 0u; r < 8u; r++) { acc[r * MAX_T + c] += b; }
            }
            store8(&acc, m0, n0, m, n, lid.x, false);
        }
    }
}

// dX (B, in) = dY (B, out) W (out, in), as `linear_backward_input`.   lhs = dY, rhs = W,
// result = dX; each invocation's columns in groups of four.
@compute @workgroup_size(WG_X, WG_Y)
fn linear_backward_input_subgroup(@builtin(workgroup_id) wid: vec3<u32>,
                                  @builtin(local_invocation_id) lid: vec3<u32>,
                                  @builtin(num_workgroups) nwg: vec3<u32>,
                                  @builtin(subgroup_invocation_id) sg_lane: u32) {
    let m = dims.rows;
    let n = dims.in_dim;
    let k = dims.out_dim;
    let row = sg_lane % 8u;
    for (var m0 = wid.y * 8u; m0 < m; m0 += nwg.y * 8u) {
        for (var n0 = wid.x * BN; n0 < n; n0 += nwg.x * BN) {
            var acc: array<f32, 64>;
            for (var k0 = 0u; k0 < k; k0 += 4u) {
                let a = lhs4(m0 + row, k0, m, k, k);
                multiply_rows_of_n(&acc, a, Block(k0, n0, k, n, n, 1u), lid.x);
            }
            store8(&acc, m0, n0, m, n, lid.x, true);
        }
    }
}

// dW (out, in) = dY^T (out, B) X (B, in), as `linear_backward_weight`.   lhs = dY, rhs = X,
// result = dW; each invocation's columns in groups of four.
@compute @workgroup_size(WG_X, WG_Y)
fn linear_backward_weight_subgroup(@builtin(workgroup_id) wid: vec3<u32>,
                                   @builtin(local_invocation_id) lid: vec3<u32>,
                                   @builtin(num_workgroups) nwg: vec3<u32>,
                                   @builtin(subgroup_invocation_id) sg_lane: u32) {
    let m = dims.out_dim;
    let n = dims.in_dim;
    let k = dims.rows;
    let row = sg_lane % 8u;
    for (var m0 = wid.y * 8u; m0 < m; m0 += nwg.y * 8u) {
        for (var n0 = wid.x * BN; n0 < n; n0 += nwg.x * BN) {
            var acc: array<f32, 64>;
            for (var k0 = 0u; k0 < k; k0 += 4u) {
                let a = vec4<f32>(lhs1(k0, m0 + row, k, m, m), lhs1(k0 + 1u, m0 + row, k, m, m),
                                  lhs1(k0 + 2u, m0 + row, k, m, m), lhs1(k0 + 3u, m0 + row, k, m, m));
                multiply_rows_of_n(&acc, a, Block(k0, n0, k, n, n, 1u), lid.x);
            }
            store8(&acc, m0, n0, m, n, lid.x, true);
        }
    }
}
