#!/usr/bin/env python3
"""Error of a `mvlift triangulate` output folder against the synthetic dataset's 3D truth: mean,
median, p99, max (mm), joints > 300 mm off, and how many of those >= 3 correct views saw (a view
is correct when some detection of that joint in its OpenPose file lies within 30 px of the
truth's distorted projection). The same script scores the old and the new binary's output for
docs/triangulation.md.

Usage: scripts/triangulation-error.py DATA OUT [CAMERAS]   (CAMERAS: those used, 00_00,00_11,...)"""
import json, os, sys, glob, math

data, out = sys.argv[1], sys.argv[2]
used = sys.argv[3].split(",") if len(sys.argv) > 3 else None
# coco19 -> COCO-18 (src/skeleton.rs coco19_to_coco18): COCO-18 index k takes coco19 index M[k]
C19 = ["Neck","Nose","BodyCenter","lShoulder","lElbow","lWrist","lHip","lKnee","lAnkle","rShoulder","rElbow","rWrist","rHip","rKnee","rAnkle","lEye","lEar","rEye","rEar"]
C18 = ["Nose","Neck","RShoulder","RElbow","RWrist","LShoulder","LElbow","LWrist","RHip","RKnee","RAnkle","LHip","LKnee","LAnkle","REye","LEye","REar","LEar"]
M = [[c.lower() for c in C19].index(n.lower()) for n in C18]

def median(v):
    v = sorted(v)
    return v[len(v) // 2]

def bodies(path):
    out = []
    for b in json.load(open(path))["bodies"]:
        j = b["joints19"]
        out.append(([[10.0 * v for v in j[4 * q:4 * q + 3]] for q in range(19)], [j[4 * q + 3] for q in range(19)]))
    return out

errs, far = [], []
for seq in sorted(os.listdir(out)):
    for f in sorted(glob.glob(f"{out}/{seq}/hdPose3d_stage1_coco19/body3DScene_*.json")):
        name = os.path.basename(f)
        (est, ec), = bodies(f)
        truths = bodies(f"{data}/{seq}/hdPose3d_stage1_coco19/{name}")
        best = None
        for tx, tc in truths:
            d = [math.dist(est[M[k]], tx[M[k]]) for k in range(18) if ec[M[k]] > 0.1 and tc[M[k]] > 0.1]
            if d and (best is None or median(d) < best[0]):
                best = (median(d), tx, tc)
        if best is None or best[0] > 500:
            continue
        _, tx, tc = best
        for k in range(18):
            q = M[k]
            if ec[q] > 0.1 and tc[q] > 0.1:
                e = math.dist(est[q], tx[q])
                errs.append(e)
                if e > 300:
                    far.append((seq, int(name[12:20]), k, tx[q], e))

def project(cam, X):
    K, R, d = cam["K"], cam["R"], cam["distCoef"]
    t = [10.0 * (v[0] if isinstance(v, list) else v) for v in cam["t"]]
    y = [sum(R[i][c] * X[c] for c in range(3)) + t[i] for i in range(3)]
    if y[2] <= 0: return None
    a, b = y[0] / y[2], y[1] / y[2]
    r2 = a * a + b * b
    k1, k2, p1, p2, k3 = (list(d) + [0] * 5)[:5]
    rad = 1 + k1 * r2 + k2 * r2 ** 2 + k3 * r2 ** 3
    xd = a * rad + 2 * p1 * a * b + p2 * (r2 + 2 * a * a)
    yd = b * rad + p1 * (r2 + 2 * b * b) + 2 * p2 * a * b
    return (K[0][0] * xd + K[0][1] * yd + K[0][2], K[1][0] * xd + K[1][1] * yd + K[1][2])

seen3 = 0
cams = {}
for seq, frame, k, X, e in far:
    if seq not in cams:
        cams[seq] = [c for c in json.load(open(f"{data}/{seq}/calibration_{seq}.json"))["cameras"] if c["type"] == "hd" and (used is None or c["name"] in used)]
    correct = 0
    for c in cams[seq]:
        files = glob.glob(f"{data}/{seq}/openpose/hd_{c['name']}/*_{frame:012d}_keypoints.json")
        if not files: continue
        u = project(c, X)
        if u is None: continue
        for p in json.load(open(files[0]))["people"]:
            kp = p["pose_keypoints_2d"][3 * k:3 * k + 3]
            if kp[2] > 0 and kp[0] != 0 and kp[1] != 0 and math.hypot(kp[0] - u[0], kp[1] - u[1]) <= 30:
                correct += 1
                break
    seen3 += correct >= 3
e = sorted(errs)
print(f"{out}: {len(e)} joints; mean {sum(e) / len(e):.2f} mm, median {e[len(e) // 2]:.2f} mm, p99 {e[int(len(e) * 0.99)]:.1f} mm, max {e[-1]:.1f} mm; > 300 mm: {len(far)}, of which seen by >= 3 correct views: {seen3}")
