#!/usr/bin/env python3
"""Golden values for tests/eval_golden.rs, computed independently of the Rust code.

P-MPJPE here uses Horn's closed-form absolute orientation with unit quaternions (Horn 1987): the
optimal rotation is the eigenvector of the largest eigenvalue of a symmetric 4x4 matrix (found by
Jacobi rotations), which is always a proper rotation, so no SVD and no reflection fix are
involved; the scale is s = sum t'.(R p') / sum |p'|^2. Plain Python, no numpy.
Run: python3 tests/eval_golden.py   (prints the Rust constants pasted into eval_golden.rs)
"""
import math

J, ROOT = 18, 1


def lcg(seed):
    state = seed
    while True:
        state = (state * 6364136223846793005 + 1442695040888963407) % 2**64
        yield (state >> 11) / 2**53


def rot(ax, ay, az):
    cx, sx, cy, sy, cz, sz = math.cos(ax), math.sin(ax), math.cos(ay), math.sin(ay), math.cos(az), math.sin(az)
    rx = [[1, 0, 0], [0, cx, -sx], [0, sx, cx]]
    ry = [[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]]
    rz = [[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]]
    mul = lambda a, b: [[sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]
    return mul(rz, mul(ry, rx))


def apply(m, v):
    return [sum(m[i][k] * v[k] for k in range(3)) for i in range(3)]


def jacobi_max_eigvec(a):
    n = len(a)
    a = [row[:] for row in a]
    v = [[float(i == j) for j in range(n)] for i in range(n)]
    for _ in range(100):
        off = sum(a[i][j] ** 2 for i in range(n) for j in range(n) if i != j)
        if off < 1e-30:
            break
        for p in range(n):
            for q in range(p + 1, n):
                if abs(a[p][q]) < 1e-300:
                    continue
                theta = (a[q][q] - a[p][p]) / (2 * a[p][q])
                t = math.copysign(1.0, theta) / (abs(theta) + math.sqrt(theta * theta + 1))
                c = 1 / math.sqrt(t * t + 1)
                s = t * c
                for k in range(n):
                    akp, akq = a[k][p], a[k][q]
                    a[k][p], a[k][q] = c * akp - s * akq, s * akp + c * akq
                for k in range(n):
                    apk, aqk = a[p][k], a[q][k]
                    a[p][k], a[q][k] = c * apk - s * aqk, s * apk + c * aqk
                for k in range(n):
                    vkp, vkq = v[k][p], v[k][q]
                    v[k][p], v[k][q] = c * vkp - s * vkq, s * vkp + c * vkq
    i = max(range(n), key=lambda i: a[i][i])
    return [v[k][i] for k in range(n)]


def horn_align(p, t):
    n = len(p)
    mp = [sum(x[c] for x in p) / n for c in range(3)]
    mt = [sum(x[c] for x in t) / n for c in range(3)]
    pc = [[x[c] - mp[c] for c in range(3)] for x in p]
    tc = [[x[c] - mt[c] for c in range(3)] for x in t]
    s = [[sum(a[i] * b[j] for a, b in zip(pc, tc)) for j in range(3)] for i in range(3)]  # sum p' t'^T
    (sxx, sxy, sxz), (syx, syy, syz), (szx, szy, szz) = s
    nmat = [
        [sxx + syy + szz, syz - szy, szx - sxz, sxy - syx],
        [syz - szy, sxx - syy - szz, sxy + syx, szx + sxz],
        [szx - sxz, sxy + syx, -sxx + syy - szz, syz + szy],
        [sxy - syx, szx + sxz, syz + szy, -sxx - syy + szz],
    ]
    q0, qx, qy, qz = jacobi_max_eigvec(nmat)
    r = [
        [q0*q0 + qx*qx - qy*qy - qz*qz, 2*(qx*qy - q0*qz), 2*(qx*qz + q0*qy)],
        [2*(qy*qx + q0*qz), q0*q0 - qx*qx + qy*qy - qz*qz, 2*(qy*qz - q0*qx)],
        [2*(qz*qx - q0*qy), 2*(qz*qy + q0*qx), q0*q0 - qx*qx - qy*qy + qz*qz],
    ]
    rp = [apply(r, x) for x in pc]
    scale = sum(sum(a[c] * b[c] for c in range(3)) for a, b in zip(tc, rp)) / sum(sum(v * v for v in x) for x in pc)
    return [[scale * x[c] + mt[c] for c in range(3)] for x in rp]


def metrics(pred, truth):
    rel = lambda pose: [[x[c] - pose[ROOT][c] for c in range(3)] for x in pose]
    p, t = rel(pred), rel(truth)
    dist = lambda a, b: math.sqrt(sum((a[c] - b[c]) ** 2 for c in range(3)))
    joints = [k for k in range(J) if k != ROOT]
    mpjpe = sum(dist(p[k], t[k]) for k in joints) / len(joints)
    aligned = horn_align(p, t)  # every joint, root included
    pmpjpe = sum(dist(aligned[k], t[k]) for k in joints) / len(joints)
    s = sum(sum(p[k][c] * t[k][c] for c in range(3)) for k in joints) / sum(sum(v * v for v in p[k]) for k in joints)
    nmpjpe = sum(dist([s * v for v in p[k]], t[k]) for k in joints) / len(joints)
    return mpjpe, pmpjpe, nmpjpe


def case(seed, mirror):
    rnd = lcg(seed)
    truth = [[round(600 * (next(rnd) - 0.5)) for _ in range(3)] for _ in range(J)]
    r = rot(0.5, -0.8, 1.9)
    pred = []
    for x in truth:
        x = [-x[0], x[1], x[2]] if mirror else x
        y = apply(r, x)
        pred.append([round(0.9 * y[c] + [40, -25, 2500][c] + 60 * (next(rnd) - 0.5)) for c in range(3)])
    return truth, pred


for name, seed, mirror in [("NOISY", 11, False), ("MIRRORED", 23, True)]:
    truth, pred = case(seed, mirror)
    m = metrics(pred, truth)
    flat = lambda pose: ", ".join(f"{v:.1f}" for x in pose for v in x)
    print(f"const {name}_TRUTH: [f32; 54] = [{flat(truth)}];")
    print(f"const {name}_PRED: [f32; 54] = [{flat(pred)}];")
    print(f"const {name}_MPJPE_PMPJPE_NMPJPE: [f64; 3] = [{m[0]:.12}, {m[1]:.12}, {m[2]:.12}];")
