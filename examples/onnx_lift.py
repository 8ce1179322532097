"""Lift every person of one OpenPose JSON file to 3D with a model from `mvlift export`.

    pip install onnxruntime numpy
    python3 examples/onnx_lift.py lifter.onnx frame_000000000000_keypoints.json [fx,fy,cx,cy [ux,uy,uz]]

A model trained with `input_norm = "camera"` or with `view_norm` also needs the camera's
intrinsics (pixels), the third argument; one trained with `view_norm` also the world's up
direction in this camera's coordinates (R times the world's up, e.g. R @ [0, -1, 0] for a
Panoptic calibration), the fourth (without it: (0, 0, 0), the camera is not turned upright). Prints each person's root-relative 3D pose (camera frame, mm). The pixels must be undistorted
(mvlift predict undistorts with a calibration; this script does not). Run by hand, not in CI.
"""
import json, sys
import numpy as np
import onnxruntime as ort

BODY25 = ["Nose", "Neck", "RShoulder", "RElbow", "RWrist", "LShoulder", "LElbow", "LWrist", "MidHip",
          "RHip", "RKnee", "RAnkle", "LHip", "LKnee", "LAnkle", "REye", "LEye", "REar", "LEar",
          "LBigToe", "LSmallToe", "LHeel", "RBigToe", "RSmallToe", "RHeel"]

session = ort.InferenceSession(sys.argv[1])
meta = session.get_modelmeta().custom_metadata_map
names, root = json.loads(meta["joint_names"]), int(meta["root_index"])
rows = []
for person in json.load(open(sys.argv[2]))["people"]:
    body = np.array(person["pose_keypoints_2d"], np.float32).reshape(-1, 3)
    if len(body) == 25:  # BODY_25 -> the model's COCO-18 order, by name
        body = body[[BODY25.index(n) for n in names[:18]]]
    hands = [np.array(person.get(k) or [0.0] * 63, np.float32).reshape(-1, 3)
             for k in ("hand_left_keypoints_2d", "hand_right_keypoints_2d")]
    kp = np.concatenate([body] + hands) if len(names) > 18 else body  # body-hands: 18 + 21 + 21
    if kp[root, 2] > 0:  # without its root a person cannot be lifted (mvlift predict skips it)
        rows.append(kp)
if not rows:
    sys.exit(f"no person with a visible {meta['root_joint']} in {sys.argv[2]}")
keypoints = np.stack(rows)  # (N, J, 3)
window = int(meta.get("window", "1"))
if window > 1:  # a window model reads a track in one camera: one file is its centre frame alone
    print(f"the model reads {window} frames of a track: this file is lifted alone, the other {window - 1} frames missing", file=sys.stderr)
    track = np.zeros((len(rows), window) + keypoints.shape[1:], np.float32)
    track[:, window // 2] = keypoints
    keypoints = track  # (N, window, J, 3)
feeds = {"keypoints": keypoints}
turns = meta.get("view_norm", "none") != "none"
if meta.get("input_norm") == "camera" or turns:  # the model takes each row's K (N, 3, 3)
    if len(sys.argv) < 4:
        sys.exit("this model reads K (input_norm camera or view_norm): give the camera's intrinsics as fx,fy,cx,cy")
    fx, fy, cx, cy = (float(v) for v in sys.argv[3].split(","))
    k = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]], np.float32)
    feeds["intrinsics"] = np.repeat(k[None], len(rows), axis=0)
if turns:  # and the world's up in camera coordinates per row (N, 3)
    up = np.array([float(v) for v in sys.argv[4].split(",")] if len(sys.argv) > 4 else [0.0, 0.0, 0.0], np.float32)
    feeds["up"] = np.repeat(up[None], len(rows), axis=0)
poses = session.run(["pose3d"], feeds)[0]  # (N, J, 3), mm
for i, pose in enumerate(poses):
    print(f"person {i}:", ", ".join(f"{n} ({x:.0f}, {y:.0f}, {z:.0f})" for n, (x, y, z) in zip(names, pose)))
