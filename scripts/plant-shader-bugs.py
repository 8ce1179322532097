#!/usr/bin/env python3
"""Plants one arithmetic change at a time in the shaders' backward passes and checks that the
GPU-vs-CPU tests catch each one (run from the repository root; restores every file)."""
import subprocess, sys
muts = [
 ("shaders/batchnorm.wgsl", "dx[i] = k * (n * dy[i] - sum_dy - xhat_in[i] * sum_dy_xhat);", "dx[i] = k * (n * dy[i] + sum_dy - xhat_in[i] * sum_dy_xhat);"),
 ("shaders/batchnorm.wgsl", "sum_dy_xhat += dy[i] * xhat_in[i];", "sum_dy_xhat += dy[i] + xhat_in[i];"),
 ("shaders/batchnorm.wgsl", "let k = gamma[f] * stats_in[h + f] / n;", "let k = gamma[f] * stats_in[h + f] * n;"),
 ("shaders/activation.wgsl", "if (x[i] > 0.0) { g = dy[i] * keep_scale(i); }", "if (x[i] >= 0.0) { g = dy[i] / keep_scale(i); }"),
 ("shaders/linear.wgsl", "let acc = product_tile(m0, n0, m, n, dims.rows, 1u, dims.out_dim, dims.in_dim, 1u);", "let acc = product_tile(m0, n0, m, n, dims.rows - 1u, 1u, dims.out_dim, dims.in_dim, 1u);"),
 ("shaders/linear.wgsl", "        s += lhs[b * dims.out_dim + o];", "        s -= lhs[b * dims.out_dim + o];"),
 ("shaders/linear.wgsl", "result[i] = lhs[c * dims.in_dim + r];", "result[i] = lhs[r * dims.out_dim + c];"),
 ("shaders/linear.wgsl", "let acc = product_tile(m0, n0, m, n, dims.in_dim, dims.in_dim, 1u, dims.out_dim, 1u);", "let acc = product_tile(m0, n0, m, n, dims.in_dim - 1u, dims.in_dim, 1u, dims.out_dim, 1u);"),
 ("shaders/linear.wgsl", "a_base[r] = min(m0 + r, m - 1u) * a_sm;", "a_base[r] = min(m0 + r + 1u, m - 1u) * a_sm;"),
 ("shaders/linear.wgsl", "m0 += nwg.y * TM) {\n        for (var n0 = gid.x * TN; n0 < n; n0 += nwg.x * WG_X * TN) {\n            let acc = product_tile(m0, n0, m, n, dims.out_dim", "m0 += 2u * nwg.y * TM) {\n        for (var n0 = gid.x * TN; n0 < n; n0 += nwg.x * WG_X * TN) {\n            let acc = product_tile(m0, n0, m, n, dims.out_dim"),
 ("shaders/residual.wgsl", "fn residual_backward(@builtin(global_invocation_id) gid: vec3<u32>,\n                     @builtin(num_workgroups) nwg: vec3<u32>) {\n    let i = element_index(gid, nwg);\n    if (i >= params.n) { return; }\n    out[i] = a[i] + b[i];", "fn residual_backward(@builtin(global_invocation_id) gid: vec3<u32>,\n                     @builtin(num_workgroups) nwg: vec3<u32>) {\n    let i = element_index(gid, nwg);\n    if (i >= params.n) { return; }\n    out[i] = a[i] - b[i];"),
 ("shaders/adam.wgsl", "let vi = hp.beta2 * v[i] + (1.0 - hp.beta2) * g * g;", "let vi = hp.beta2 * v[i] + (1.0 - hp.beta2) * g;"),
]
for f, a, b in muts:
    src = open(f).read()
    assert src.count(a) == 1, (f, a)
    open(f, "w").write(src.replace(a, b))
    try:
        r = subprocess.run("cargo test --release --test mlp_ops_matches_cpu --test mlp_matches_cpu --no-fail-fast 2>&1", shell=True, capture_output=True, text=True)
        failed = [l for l in r.stdout.splitlines() if l.startswith("test ") and "FAILED" in l]
        print(("CAUGHT " if r.returncode != 0 else "MISSED ") + f + ": " + b.strip()[:60], "->", [l.split()[1] for l in failed])
    finally:
        open(f, "w").write(src)
