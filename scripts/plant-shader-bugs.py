#!/usr/bin/env python3
"""Plants one arithmetic change at a time in the shaders' backward passes, the batch-norm row mask
and the textured linear products, and checks that the GPU-vs-CPU tests catch each one (run from the repository root;
restores every file). `plant-shader-bugs.py linear_tex` plants only the mutations of files whose
name contains `linear_tex`."""
import subprocess, sys
muts = [
 ("shaders/batchnorm.wgsl", "dz[i] = k * (n * dy_at(i) - sum_dy - xhat_in[i] * sum_dy_xhat);", "dz[i] = k * (n * dy_at(i) + sum_dy - xhat_in[i] * sum_dy_xhat);"),
 ("shaders/batchnorm.wgsl", "sum_dy_xhat += d * xhat_in[i];", "sum_dy_xhat += d + xhat_in[i];"),
 ("shaders/batchnorm.wgsl", "let k = gamma[f] * stats_in[h + f] / n;", "let k = gamma[f] * stats_in[h + f] * n;"),
 ("shaders/batchnorm.wgsl", "return select(0.0, da[i] * dropout.scale, a_in[i] > 0.0);", "return select(0.0, da[i], a_in[i] > 0.0);"),
 ("shaders/batchnorm.wgsl", "return select(0.0, da[i] * dropout.scale, a_in[i] > 0.0);", "return select(0.0, da[i] * dropout.scale, a_in[i] >= 0.0);"),
 ("shaders/linear.wgsl", "let acc = product_tile(m0, n0, m, n, dims.rows, 1u, dims.out_dim, dims.in_dim, 1u);", "let acc = product_tile(m0, n0, m, n, dims.rows - 1u, 1u, dims.out_dim, dims.in_dim, 1u);"),
 ("shaders/linear.wgsl", "        s += lhs[b * dims.out_dim + o];", "        s -= lhs[b * dims.out_dim + o];"),
 ("shaders/linear.wgsl", "result[i] = lhs[c * dims.in_dim + r];", "result[i] = lhs[r * dims.out_dim + c];"),
 ("shaders/linear.wgsl", "let acc = product_tile(m0, n0, m, n, dims.in_dim, dims.in_dim, 1u, dims.out_dim, 1u);", "let acc = product_tile(m0, n0, m, n, dims.in_dim - 1u, dims.in_dim, 1u, dims.out_dim, 1u);"),
 ("shaders/linear.wgsl", "a_base[r] = min(m0 + r, m - 1u) * a_sm;", "a_base[r] = min(m0 + r + 1u, m - 1u) * a_sm;"),
 ("shaders/linear.wgsl", "m0 += nwg.y * TM) {\n        for (var n0 = gid.x * TN; n0 < n; n0 += nwg.x * WG_X * TN) {\n            let acc = product_tile(m0, n0, m, n, dims.out_dim", "m0 += 2u * nwg.y * TM) {\n        for (var n0 = gid.x * TN; n0 < n; n0 += nwg.x * WG_X * TN) {\n            let acc = product_tile(m0, n0, m, n, dims.out_dim"),
 ("shaders/residual.wgsl", "fn residual_backward(@builtin(global_invocation_id) gid: vec3<u32>,\n                     @builtin(num_workgroups) nwg: vec3<u32>) {\n    let i = element_index(gid, nwg);\n    if (i >= params.n) { return; }\n    out[i] = a[i] + b[i];", "fn residual_backward(@builtin(global_invocation_id) gid: vec3<u32>,\n                     @builtin(num_workgroups) nwg: vec3<u32>) {\n    let i = element_index(gid, nwg);\n    if (i >= params.n) { return; }\n    out[i] = a[i] - b[i];"),
 ("shaders/adam.wgsl", "let vi = hp.beta2 * v[i] + (1.0 - hp.beta2) * g * g;", "let vi = hp.beta2 * v[i] + (1.0 - hp.beta2) * g;"),
 ("shaders/linear_tex.wgsl", "acc[7] = axpy4(acc[7], subgroupBroadcast(mine, 7u)", "acc[7] = axpy4(acc[7], subgroupBroadcast(mine, 6u)"),
 ("shaders/linear_tex.wgsl", "let i = select(y * pack_dims.cols + c, c * pack_dims.cols + y, t);", "let i = select(y * pack_dims.cols + c, c * pack_dims.rows + y, t);"),
 ("shaders/linear_tex.wgsl", "w = src4[(y * pack_dims.cols) / 4u + x];", "w = src4[(y * pack_dims.cols) / 4u + x + 1u];"),
 ("shaders/linear_tex.wgsl", "for (var k4 = 0u; k4 < dims.k4; k4++)", "for (var k4 = 0u; k4 + 1u < dims.k4; k4++)"),
 ("shaders/linear_tex.wgsl", "s = fma(vec4<f32>(a.z), b2, s);", "s = fma(vec4<f32>(a.z), b1, s);"),
 ("shaders/linear_tex.wgsl", "add[r] = bias[min(m0 + r, dims.m - 1u)];", "add[r] = bias[min(m0, dims.m - 1u)];"),
 ("shaders/linear_tex.wgsl", "result4[(row * dims.n) / 4u + n4] = acc[r] + vec4<f32>(add[r]);", "result4[(row * dims.n) / 4u + n4] = acc[r].yxzw + vec4<f32>(add[r]);"),
 ("shaders/linear_tex.wgsl", "acc[4u * h + 3u][c] + add[4u * h + 3u]);", "acc[4u * h + 2u][c] + add[4u * h + 3u]);"),
 ("shaders/batchnorm.wgsl", "let v = train_activation(i, p);\n        a[i] = v;\n        hsum[i] = v + skip[i];", "let v = train_activation(i, p);\n        a[i] = v;\n        hsum[i] = v - skip[i];"),
 ("shaders/batchnorm.wgsl", "if (row_mask[b] != 0.0) { s += z[b * h + f]; }", "if (row_mask[b] >= 0.0) { s += z[b * h + f]; }"),
 ("shaders/batchnorm.wgsl", "if (row_mask[b] != 0.0) {\n            let d = z[b * h + f] - mean;", "if (row_mask[b] >= 0.0) {\n            let d = z[b * h + f] - mean;"),
 ("shaders/batchnorm.wgsl", "if (row_mask[b] != 0.0) { n += 1.0; }", "n += 1.0;"),
 ("shaders/batchnorm.wgsl", "if (row_mask[b] != 0.0) {\n            dz[i]", "if (row_mask[b] >= 0.0) {\n            dz[i]"),
 ("shaders/batchnorm.wgsl", "dz[i] = k * (n * dy_at(i));", "dz[i] = k * dy_at(i);"),
 ("shaders/batchnorm.wgsl", "dparams[dims.beta_offset + f] = sum_dy;", "dparams[h + f] = sum_dy;"),
 ("shaders/geometry.wgsl", "let dw = -(q_m * m * huber_derivative3(wbar - rot_apply_t(s, x))) + m / nv * dwbar;", "let dw = -(q_m * m * huber_derivative3(wbar - rot_apply_t(s, x))) + m * dwbar;"),
 ("shaders/geometry.wgsl", "        dwbar += dwbar_consistency;", "        dwbar -= dwbar_consistency;"),
 ("shaders/geometry.wgsl", "dz = -(dp.x * y.x + dp.y * y.y) / (z * z);\n                    }\n                    dwbar_reproject", "dz = (dp.x * y.x + dp.y * y.y) / (z * z);\n                    }\n                    dwbar_reproject"),
 ("shaders/geometry.wgsl", "t_s = huber3(x - vec3<f32>(target3d_in[e], target3d_in[e + 1u], target3d_in[e + 2u])) * wt3;", "t_s = huber3(x + vec3<f32>(target3d_in[e], target3d_in[e + 1u], target3d_in[e + 2u])) * wt3;"),
]
only = sys.argv[1] if len(sys.argv) > 1 else ""
for f, a, b in muts:
    if only not in f:
        continue
    src = open(f).read()
    assert src.count(a) == 1, (f, a)
    open(f, "w").write(src.replace(a, b))
    try:
        r = subprocess.run("cargo test --release --test mlp_ops_matches_cpu --test mlp_matches_cpu --test linear_paths_agree --test loss_gpu --no-fail-fast 2>&1", shell=True, capture_output=True, text=True)
        failed = [l for l in r.stdout.splitlines() if l.startswith("test ") and "FAILED" in l]
        print(("CAUGHT " if r.returncode != 0 else "MISSED ") + f + ": " + b.strip()[:60], "->", [l.split()[1] for l in failed])
    finally:
        open(f, "w").write(src)
