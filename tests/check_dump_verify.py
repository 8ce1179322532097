#!/usr/bin/env python3
"""Recomputes a `mvlift check --dump DIR` folder's network output and losses in pure Python (no
numpy, no safetensors package), from the definitions in DIR/README.md only, as an independent
implementation of the paper's maths would:

    python3 tests/check_dump_verify.py DIR

It reads the safetensors files by hand (8-byte header length, JSON header, little-endian f32),
runs the network on `input` with `params.safetensors`, batch statistics over the real views
(`view_mask` = 1; every row normalised with them) and the `dropout{l}` factors, un-normalises, and evaluates L_M, L_R (orthographic / perspective), L_S and L, then prints
the largest |X_N| difference and each loss beside the dumped value; exits 1 if any differs by more
than 1e-4 relative (X_N: 1e-4 absolute). Not run by `cargo test` (the Rust tests check the dump's
names and shapes); measured on the default dump: X_N within 2.6e-6, losses within 4e-7 relative.
"""
import json
import math
import struct
import sys


def load(folder, name):
    raw = open(f"{folder}/{name}", "rb").read()
    n = struct.unpack("<Q", raw[:8])[0]
    header = json.loads(raw[8:8 + n])
    base, out = 8 + n, {}
    for key, info in header.items():
        if key == "__metadata__":
            continue
        s, e = info["data_offsets"]
        out[key] = list(struct.unpack(f"<{(e - s) // 4}f", raw[base + s:base + e]))
    return out, header.get("__metadata__", {})


def huber(e, delta=1.0):
    return 0.5 * e * e if abs(e) <= delta else delta * (abs(e) - 0.5 * delta)


PER_MM = {"mm": 1.0, "cm": 0.1, "m": 0.001}


def length_scale(case_meta):
    """s of the 3D terms: the case's `length_unit` (in its `loss_config_toml`) per mm."""
    for line in case_meta["loss_config_toml"].splitlines():
        key, _, value = line.partition("=")
        if key.strip() == "length_unit":
            return PER_MM[value.strip().strip('"')]
    raise SystemExit("loss_config_toml has no length_unit")


def main(folder):
    inp, meta = load(folder, "inputs.safetensors")
    par, _ = load(folder, "params.safetensors")
    F, V, J = int(meta["frames"]), int(meta["views"]), int(meta["joints"])
    S, H = F * V, len(par["bn0.gamma"])

    def linear(x, w, out_dim, bias=None):  # x (S, in), w (out, in): y = x W^T + b
        ind = len(x[0])
        return [[sum(r[i] * w[o * ind + i] for i in range(ind)) + (bias[o] if bias else 0.0) for o in range(out_dim)] for r in x]

    real = [r for r in range(S) if inp["view_mask"][r] == 1.0]

    def block(l, x):  # Linear -> BN (statistics of the real rows, biased variance) -> ReLU -> dropout factor
        z = linear(x, par[f"linear{l}.weight"], H)
        g, b, d = par[f"bn{l}.gamma"], par[f"bn{l}.beta"], inp[f"dropout{l}"]
        out = [[0.0] * H for _ in range(S)]
        for u in range(H):
            m = sum(z[r][u] for r in real) / len(real)
            var = sum((z[r][u] - m) ** 2 for r in real) / len(real)
            for r in range(S):
                out[r][u] = max(g[u] * (z[r][u] - m) / math.sqrt(var + 1e-5) + b[u], 0.0) * d[r * H + u]
        return out

    h = block(0, [inp["input"][r * 2 * J:(r + 1) * 2 * J] for r in range(S)])
    nb = sum(1 for k in par if k.startswith("bn") and k.endswith(".gamma"))
    for k in range((nb - 1) // 2):
        a = block(2 + 2 * k, block(1 + 2 * k, h))
        h = [[p + q for p, q in zip(r1, r2)] for r1, r2 in zip(a, h)]
    last = nb
    xn = linear(h, par[f"linear{last}.weight"], 3 * J, par[f"linear{last}.bias"])
    mu, sg = inp["mu_X"], inp["sigma_X"]
    X = [[xn[s][k] * sg[k] + mu[k] for k in range(3 * J)] for s in range(S)]
    m, vis, R, t, K, root = (inp[n] for n in ["view_mask", "vis", "rot", "trans", "intr", "root"])
    x2d, Xgt, v3 = inp["x2d"], inp["target3d"], inp["target_w"]

    def losses(proj, s3):  # s3: the 3D terms' length unit per mm
        lm = nm = lr = nr = ls = ns = 0.0
        for f in range(F):
            n = sum(m[f * V + i] for i in range(V))
            W = {}
            for i in range(V):
                s = f * V + i
                for j in range(J):
                    for c in range(3):  # W = R^T X
                        W[i, j, c] = sum(R[s * 9 + a * 3 + c] * X[s][j * 3 + a] for a in range(3))
            Wb = {(j, c): sum(m[f * V + i] * W[i, j, c] for i in range(V)) / n for j in range(J) for c in range(3)}
            r = root[f * 3:f * 3 + 3]
            nm += 3 * J * n
            for i in range(V):
                s = f * V + i
                Rs, ts, Ks = R[s * 9:s * 9 + 9], t[s * 3:s * 3 + 3], K[s * 9:s * 9 + 9]
                zi = sum(Rs[6 + a] * r[a] for a in range(3)) + ts[2]
                for j in range(J):
                    w3 = v3[s * J + j]
                    for c in range(3):
                        lm += m[s] * huber(s3 * (Wb[j, c] - W[i, j, c]))
                        ls += m[s] * w3 * huber(s3 * (X[s][j * 3 + c] - Xgt[(s * J + j) * 3 + c]))
                    ns += 3 * m[s] * w3
                    A = [Wb[j, c] + r[c] for c in range(3)]
                    Y = [sum(Rs[a * 3 + b] * A[b] for b in range(3)) + ts[a] for a in range(3)]
                    p = (Y[0] / Y[2], Y[1] / Y[2]) if proj == "perspective" else (Y[0] / zi, Y[1] / zi)
                    for c in range(2):
                        xb = Ks[c * 3] * p[0] + Ks[c * 3 + 1] * p[1] + Ks[c * 3 + 2]
                        lr += m[s] * vis[s * J + j] * huber(xb - x2d[(s * J + j) * 2 + c])
                    nr += 2 * m[s] * vis[s * J + j]
        return lm / nm, lr / nr, ls / ns

    bad = False
    for case in ["weak_orthographic", "weak_perspective", "strong"]:
        try:
            got, cmeta = load(folder, f"{case}.safetensors")
        except FileNotFoundError:
            continue
        err = max(abs(a - b) for s in range(S) for a, b in zip(xn[s], got["X_N"][s * 3 * J:(s + 1) * 3 * J]))
        lm, lr, ls = losses("orthographic" if case == "weak_orthographic" else "perspective", length_scale(cmeta))
        lam = 0.8
        l = lam * lm + (1 - lam) * lr if case != "strong" else ls
        print(f"{case}: max |X_N diff| {err:.2e}")
        bad |= err > 1e-4
        for name, mine in [("l_m", lm), ("l_r", lr), ("l_s", ls), ("l", l)]:
            ref = got[name][0]
            rel = abs(mine - ref) / max(abs(ref), 1e-30)
            bad |= rel > 1e-4
            print(f"  {name:<4} {mine:14.6f} dumped {ref:14.6f}  rel diff {rel:.1e}")
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main(sys.argv[1])
