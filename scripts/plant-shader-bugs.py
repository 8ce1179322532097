#!/usr/bin/env python3
"""Plants one arithmetic change at a time in every kernel of the shaders (each entry point of the
registry, `gpu::kernels::KernelId`, gets at least one), and checks that the GPU-vs-CPU tests catch
each one (run from the repository root). The changed shader is written to a scratch folder that
the tests' shared GPU context loads in place of the compiled-in one (`MVLIFT_TEST_SHADER_DIR`,
`tests/common`), so the tests are built once, not once per change, and no file of the repository
is touched. `plant-shader-bugs.py loss` plants only the mutations of files whose name contains
`loss`. Prints one line per mutation and, at the end, how many were caught; exits 1 if any was
missed, or if the unchanged shaders do not pass or are not loaded."""
import os, re, subprocess, sys, tempfile
# (file, the kernel it breaks, text, replacement); the text must occur exactly once.
muts = [
 # linear.wgsl: the three products (staged and direct tiles alike unless named), the bias gradient
 ("shaders/linear.wgsl", "linear_forward (bias)", "let b = bias[min(n0 + lid.x + c * WG_X, n - 1u)];", "let b = bias[min(n0 + lid.x, n - 1u)];"),
 ("shaders/linear.wgsl", "linear_forward (B's row stride)", "let bb = Block(n0, k0, n, k, k, BK / 4u + 1u);", "let bb = Block(n0, k0, n, k, k + 4u, BK / 4u + 1u);"),
 ("shaders/linear.wgsl", "linear_backward_input", "unpack(b_row(bb, 4u * k4 + 3u, lid.x), TN)", "unpack(b_row(bb, 4u * k4 + 2u, lid.x), TN)"),
 ("shaders/linear.wgsl", "linear_backward_weight (staging)", "stage(ab, BK, BM, bb, BK, BN, flat);", "stage(ab, BK, BM, bb, BK, BM, flat);"),
 ("shaders/linear.wgsl", "linear_backward_weight (rows of m)", "out[i] = read_a(a, t, ty + i * WG_Y);", "out[i] = read_a(a, t, ty + i);"),
 ("shaders/linear.wgsl", "every product (A as vec4s)", "lhs[select(0u, i >> 2u, inside)]", "lhs[select(0u, (i >> 2u) + 1u, inside)]"),
 ("shaders/linear.wgsl", "every product (B one float at a time)", "v[j] = select(0.0, rhs[e >> 2u][e & 3u], inside);", "v[j] = select(0.0, rhs[e >> 2u][(e + 1u) & 3u], inside);"),
 ("shaders/linear.wgsl", "every staged product (staging B)", "tile_b[t * b.stride + c4] = rhs4(b.r0 + t, b.c0 + 4u * c4, b.rows, b.cols, b.ld);", "tile_b[t * b.stride + c4] = rhs4(b.r0 + t + 1u, b.c0 + 4u * c4, b.rows, b.cols, b.ld);"),
 ("shaders/linear.wgsl", "every staged product (the end-of-step barrier)", "    if (STAGED) { workgroupBarrier(); }", "    if (false) { workgroupBarrier(); }"),
 ("shaders/linear.wgsl", "every direct product (reading A)", "return lhs4(b.r0 + t, b.c0 + 4u * c4, b.rows, b.cols, b.ld);", "return lhs4(b.r0 + t, b.c0 + 4u * c4 + 4u, b.rows, b.cols, b.ld);"),
 ("shaders/linear.wgsl", "every product (register block)", "(*acc)[r * MAX_T + c] = fma(a[r], b[c], (*acc)[r * MAX_T + c]);", "(*acc)[r * MAX_T + c] = fma(a[r], b[r], (*acc)[r * MAX_T + c]);"),
 ("shaders/linear.wgsl", "every product (store)", "result[row * n + col] = (*acc)[r * MAX_T + c];", "result[row * n + col] = (*acc)[c * MAX_T + r];"),
 ("shaders/linear.wgsl", "backward_input and backward_weight (columns in fours)", "return 4u * (id + (e / 4u) * wg) + e % 4u;", "return 4u * (id + (e / 4u) * wg);"),
 ("shaders/linear.wgsl", "linear_backward_bias", "        s += lhs[e >> 2u][e & 3u];", "        s -= lhs[e >> 2u][e & 3u];"),
 # linear_subgroup.wgsl: the products of the subgroup tiles
 ("shaders/linear_subgroup.wgsl", "every subgroup product (broadcast lane)", "subgroupBroadcast(v, 6u), subgroupBroadcast(v, 7u));", "subgroupBroadcast(v, 7u), subgroupBroadcast(v, 7u));"),
 ("shaders/linear_subgroup.wgsl", "linear_forward_subgroup (the lane's row)", "let a = lhs4(m0 + row, k0, m, k, k);\n                var b", "let a = lhs4(m0 + row / 2u, k0, m, k, k);\n                var b"),
 ("shaders/linear_subgroup.wgsl", "linear_backward_input_subgroup", "let a = lhs4(m0 + row, k0, m, k, k);\n                multiply_rows_of_n", "let a = lhs4(m0 + row, k0 + 1u, m, k, k);\n                multiply_rows_of_n"),
 ("shaders/linear_subgroup.wgsl", "linear_backward_weight_subgroup (rows of m)", "lhs1(k0 + 2u, m0 + row, k, m, m)", "lhs1(k0 + 2u, m0 + row, k, m, k)"),
 ("shaders/linear_subgroup.wgsl", "backward_input and backward_weight subgroup (B's rows of n)", "let b3 = unpack(b_row(bb, 3u, tx), TN);", "let b3 = unpack(b_row(bb, 2u, tx), TN);"),
 ("shaders/linear_subgroup.wgsl", "every subgroup product (store)", "result[(m0 + r) * n + col] = (*acc)[r * MAX_T + c];", "result[(m0 + r) * n + col] = (*acc)[r * MAX_T];"),
 # batchnorm.wgsl
 ("shaders/batchnorm.wgsl", "batchnorm_backward", "dz[i] = k * (n * dy_at(i) - sum_dy - xh * sum_dy_xhat);", "dz[i] = k * (n * dy_at(i) + sum_dy - xh * sum_dy_xhat);"),
 ("shaders/batchnorm.wgsl", "batchnorm_backward", "sum_dy_xhat += d * ((z[i] - mean) * invstd);", "sum_dy_xhat += d + ((z[i] - mean) * invstd);"),
 ("shaders/batchnorm.wgsl", "batchnorm_backward", "let xh = (z[i] - mean) * invstd;", "let xh = z[i] - mean;"),
 ("shaders/batchnorm.wgsl", "batchnorm_backward", "let k = affine[f] * invstd / n;", "let k = affine[f] * invstd * n;"),
 ("shaders/batchnorm.wgsl", "batchnorm_backward", "return select(0.0, da[i] * dropout.scale, a_in[i] > 0.0);", "return select(0.0, da[i], a_in[i] > 0.0);"),
 ("shaders/batchnorm.wgsl", "batchnorm_backward", "return select(0.0, da[i] * dropout.scale, a_in[i] > 0.0);", "return select(0.0, da[i] * dropout.scale, a_in[i] >= 0.0);"),
 ("shaders/batchnorm.wgsl", "batchnorm_backward", "if (row_mask[b] != 0.0 && dims.frozen == 0u) {\n            let xh", "if (row_mask[b] >= 0.0 && dims.frozen == 0u) {\n            let xh"),
 ("shaders/batchnorm.wgsl", "batchnorm_backward (frozen)", " && dims.frozen == 0u) {", ") {"),
 ("shaders/batchnorm.wgsl", "batchnorm_forward_train (frozen)", "let frozen_invstd = 1.0 / sqrt(running[h + f] + dims.eps);", "let frozen_invstd = 1.0 / sqrt(running[f] + dims.eps);"),
 ("shaders/batchnorm.wgsl", "batchnorm_forward_train (frozen)", "stats[f] = running[f];", "stats[f] = 0.0;"),
 ("shaders/batchnorm.wgsl", "batchnorm_backward", "dz[i] = k * (n * dy_at(i));", "dz[i] = k * dy_at(i);"),
 ("shaders/batchnorm.wgsl", "batchnorm_backward", "dparams[dims.beta_offset + f] = sum_dy;", "dparams[h + f] = sum_dy;"),
 ("shaders/batchnorm.wgsl", "batchnorm_forward_train", "if (row_mask[b] != 0.0) { s += z[b * h + f]; }", "if (row_mask[b] >= 0.0) { s += z[b * h + f]; }"),
 ("shaders/batchnorm.wgsl", "batchnorm_forward_train", "if (row_mask[b] != 0.0) {\n            let d = z[b * h + f] - mean;", "if (row_mask[b] >= 0.0) {\n            let d = z[b * h + f] - mean;"),
 ("shaders/batchnorm.wgsl", "batchnorm_forward_train", "if (row_mask[b] != 0.0) { n += 1.0; }", "n += 1.0;"),
 ("shaders/batchnorm.wgsl", "batchnorm_forward_train", "return vec4<f32>(mean, invstd, affine[f], affine[dims.beta_offset + f]);", "return vec4<f32>(mean, invstd, affine[f], affine[h + f]);"),
 ("shaders/batchnorm.wgsl", "batchnorm_forward_eval", "let invstd = 1.0 / sqrt(running_in[dims.features + f] + dims.eps);", "let invstd = 1.0 / sqrt(running_in[f] + dims.eps);"),
 ("shaders/batchnorm.wgsl", "batchnorm_forward_eval", "        store_forward(i, eval_activation(i, p));", "        store_forward(i, max(eval_activation(i, p), 0.01));"),
 ("shaders/batchnorm.wgsl", "both forwards (residual)", "if (dims.residual != 0u) { hsum[i] = v + skip[i]; }", "if (dims.residual != 0u) { hsum[i] = v - skip[i]; }"),
 ("shaders/batchnorm.wgsl", "both forwards (residual flag)", "if (dims.residual != 0u) { hsum[i] = v + skip[i]; }", "if (dims.residual == 0u) { hsum[i] = v + skip[i]; }"),
 # residual.wgsl, adam.wgsl
 ("shaders/residual.wgsl", "residual_backward", "    out[i] = a[i] + b[i];", "    out[i] = a[i] - b[i];"),
 ("shaders/adam.wgsl", "adam_step", "let vi = hp.beta2 * v[i] + (1.0 - hp.beta2) * g * g;", "let vi = hp.beta2 * v[i] + (1.0 - hp.beta2) * g;"),
 # loss.wgsl: loss_forward_backward, one mutation per op of its header and per packed offset
 ("shaders/loss.wgsl", "loss_forward_backward (unnormalize)", "x_n[e] * out_stats[sg] + out_stats[c]", "x_n[e] * out_stats[c] + out_stats[c]"),
 ("shaders/loss.wgsl", "loss_forward_backward (rotate_to_world)", "sum += m * rot_apply_t(s, camera_x(s, j));", "sum += m * camera_x(s, j);"),
 ("shaders/loss.wgsl", "loss_forward_backward (mean_pose)", "if (nv > 0.0) { wbar = sum / nv; }", "if (nv > 0.0) { wbar = sum / (nv + 1.0); }"),
 ("shaders/loss.wgsl", "loss_forward_backward (consistency)", "let r = wbar - rot_apply_t(s, x);", "let r = wbar - x;"),
 ("shaders/loss.wgsl", "loss_forward_backward (reproject, orthographic depth)", "return to_camera(s, root(s / params.views)).z;", "return to_camera(s, root(0u)).z;"),
 ("shaders/loss.wgsl", "loss_forward_backward (depth guard)", "let z = select(depth, params.min_depth, clamped);", "let z = depth;"),
 ("shaders/loss.wgsl", "loss_forward_backward (reprojection loss)", "t_r = wt * (huber(d2.x) + huber(d2.y));", "t_r = wt * (huber(d2.x) + huber(d2.x));"),
 ("shaders/loss.wgsl", "loss_forward_backward (strong loss)", "t_s = huber3(x - target3d(p)) * wt3;", "t_s = huber3(x + target3d(p)) * wt3;"),
 ("shaders/loss.wgsl", "loss_forward_backward (reprojection loss backward)", "let dxbar = vec2<f32>(q * huber_derivative(d2.x), q * huber_derivative(d2.y));", "let dxbar = vec2<f32>(q * huber_derivative(d2.x), q * huber_derivative(d2.x));"),
 ("shaders/loss.wgsl", "loss_forward_backward (reproject backward)", "let dp = vec2<f32>(rig[k] * dxbar.x + rig[k + 3u] * dxbar.y,", "let dp = vec2<f32>(rig[k] * dxbar.x + rig[k + 1u] * dxbar.y,"),
 ("shaders/loss.wgsl", "loss_forward_backward (reproject backward, perspective)", "dz = -(dp.x * y.x + dp.y * y.y) / (z * z);\n                    }\n                    dwbar_reproject", "dz = (dp.x * y.x + dp.y * y.y) / (z * z);\n                    }\n                    dwbar_reproject"),
 ("shaders/loss.wgsl", "loss_forward_backward (consistency backward, mean)", "        dwbar += dwbar_consistency;", "        dwbar -= dwbar_consistency;"),
 ("shaders/loss.wgsl", "loss_forward_backward (detach_mean)", "if (params.detach_mean == 0u) {", "if (params.detach_mean != 0u) {"),
 ("shaders/loss.wgsl", "loss_forward_backward (mean_pose backward)", "let dw = -(q_m * m * huber_derivative3(wbar - rot_apply_t(s, x))) + m / nv * dwbar;", "let dw = -(q_m * m * huber_derivative3(wbar - rot_apply_t(s, x))) + m * dwbar;"),
 ("shaders/loss.wgsl", "loss_forward_backward (strong loss backward)", "g = q * huber_derivative3(x - target3d(p));", "g = q * huber_derivative3(target3d(p) - x);"),
 ("shaders/loss.wgsl", "loss_forward_backward (unnormalize backward)", "let d = g * sig;", "let d = g;"),
 ("shaders/loss.wgsl", "loss_forward_backward (trans offset)", "let t = params.trans_offset + s * 3u;", "let t = params.trans_offset + s;"),
 ("shaders/loss.wgsl", "loss_forward_backward (root offset)", "let b = params.root_offset + f * 3u;", "let b = params.root_offset + f;"),
 ("shaders/loss.wgsl", "loss_forward_backward (vis offset)", "let wt = m * targets[params.vis_offset + p];", "let wt = m * targets[p];"),
 ("shaders/loss.wgsl", "loss_forward_backward (target_w offset)", "let wt3 = m * targets[params.target_w_offset + p];\n                if (wt3 != 0.0) {\n                    let q", "let wt3 = m * targets[params.vis_offset + p];\n                if (wt3 != 0.0) {\n                    let q"),
 ("shaders/loss.wgsl", "reduce_terms", "sums[t] += sums[t + stride];", "sums[t] = sums[t + stride];"),
 ("shaders/loss.wgsl", "reduce_terms", "terms[2] = select(params.lambda * l_m + (1.0 - params.lambda) * l_r, l_s, params.supervision == 1u);", "terms[2] = select(params.lambda * l_r + (1.0 - params.lambda) * l_m, l_s, params.supervision == 1u);"),
]
tests = ["mlp_ops_matches_cpu", "mlp_matches_cpu", "train_step_matches_cpu", "loss_gpu_matches_cpu", "loss_gpu_golden", "loss_gpu_contract"]
# The products against the CPU for every tile: run for mutations of linear*.wgsl only (it builds
# every candidate, the slowest of the list).
linear_tests = ["linear_tiles", "mlp_ops_matches_cpu", "mlp_matches_cpu", "train_step_matches_cpu"]

def command(path):
    names = linear_tests if os.path.basename(path).startswith("linear") else tests
    # --nocapture: the line saying that the changed shader was loaded is a passing test's output.
    return "cargo test --release " + " ".join(f"--test {t}" for t in names) + " --no-fail-fast -- --nocapture 2>&1"
only = sys.argv[1] if len(sys.argv) > 1 else ""
scratch = tempfile.mkdtemp(prefix="mvlift-planted-")

def run(path, text):
    """Runs the tests with `text` as the shader `path`; returns (return code, failed tests, output)."""
    name = os.path.basename(path)
    for f in os.listdir(scratch):
        os.remove(os.path.join(scratch, f))
    open(os.path.join(scratch, name), "w").write(text)
    env = {**os.environ, "CI": "true", "MVLIFT_TEST_SHADER_DIR": scratch}
    r = subprocess.run(command(path), shell=True, capture_output=True, text=True, env=env)
    # Each test binary's closing list of failures (a test's own output can split its result line).
    failed = sorted({n for block in re.findall(r"\nfailures:\n((?:    \S+\n)+)", r.stdout) for n in block.split()})
    if f"shader {name} replaced by" not in r.stdout:
        sys.exit(f"the tests did not load {name} from {scratch}:\n{r.stdout[-3000:]}")
    return r.returncode, failed, r.stdout

# The unchanged shaders, through the same replacement, must pass (this also builds the tests).
for f in sorted({f for f, _, _, _ in muts if only in f}):
    rc, failed, out = run(f, open(f).read())
    if rc != 0:
        sys.exit(f"the unchanged {f} fails: {failed}\n{out[-3000:]}")
caught = missed = 0
for f, kernel, a, b in muts:
    if only not in f:
        continue
    src = open(f).read()
    assert src.count(a) == 1, (f, a)
    rc, failed, _ = run(f, src.replace(a, b))
    ok = rc != 0 and bool(failed)
    caught += ok
    missed += not ok
    print(("CAUGHT " if ok else "MISSED ") + f + " " + kernel + ": " + b.strip()[:60].replace("\n", " "), "->", failed, flush=True)
print(f"{caught} caught, {missed} missed of {caught + missed}")
sys.exit(1 if missed else 0)
