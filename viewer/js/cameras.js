// A calibrated camera as mvlift stores it (src/camera.rs): x_cam = R X + t (mm), pixels
// u = K (x/z, y/z, 1), K and R row-major, OpenCV axes (x right, y down, z forward). Here in the
// page's metres, with three.js's camera axes (x right, y up, looking down -z).

import * as THREE from 'three';

const MM = 1e-3;

// R^T v for row-major R.
function rt(r, v) {
  return [
    r[0] * v[0] + r[3] * v[1] + r[6] * v[2],
    r[1] * v[0] + r[4] * v[1] + r[7] * v[2],
    r[2] * v[0] + r[5] * v[1] + r[8] * v[2],
  ];
}

// The camera's centre -R^T t, metres.
export function centre(cam) {
  const c = rt(cam.r, cam.t);
  return new THREE.Vector3(-c[0] * MM, -c[1] * MM, -c[2] * MM);
}

// A direction given in the camera's frame in the world's axes: R^T p.
export function rotate(cam, p) { return rt(cam.r, p); }

// A point given in the camera's frame (metres) in the world.
export function toWorld(cam, p, c = centre(cam)) {
  const w = rt(cam.r, p);
  return [w[0] + c.x, w[1] + c.y, w[2] + c.z];
}

// The ray through pixel (u, v) at depth 1 in the camera's frame: K^-1 (u, v, 1).
export function ray(cam, u, v) {
  const [fx, s, cx, , fy, cy] = cam.k;
  const y = (v - cy) / fy;
  return [(u - cx - s * y) / fx, y, 1];
}

export function isPortrait(cam) { return cam.size[1] > cam.size[0]; }

// The frustum's line segments (apex to the image's corners at `depth` metres, the image's
// border, and a small triangle on its top edge), world metres, flat (x, y, z) pairs.
export function frustum(cam, depth) {
  const [w, h] = cam.size;
  const c = centre(cam);
  const at = (u, v) => toWorld(cam, ray(cam, u, v).map(x => x * depth), c);
  const corners = [at(0, 0), at(w, 0), at(w, h), at(0, h)];
  const apex = [c.x, c.y, c.z];
  const out = [];
  for (let i = 0; i < 4; i++) out.push(...apex, ...corners[i], ...corners[i], ...corners[(i + 1) % 4]);
  const tip = at(w / 2, -0.15 * Math.min(w, h));
  const l = at(0.4 * w, 0), r = at(0.6 * w, 0);
  out.push(...l, ...tip, ...tip, ...r);
  return out;
}

// Where the image lies in a viewport of W x H pixels: scaled to fit, centred.
export function letterbox(cam, W, H) {
  const [w, h] = cam.size;
  const s = Math.min(W / w, H / h);
  return { s, ox: (W - s * w) / 2, oy: (H - s * h) / 2 };
}

// A three.js camera that sees what the real one sees, the image letterboxed into W x H.
export function threeCamera(cam, W, H, near = 0.05, far = 200) {
  const out = new THREE.Camera();
  out.matrixAutoUpdate = false;
  out.matrixWorldAutoUpdate = false;
  // camera -> world: columns R^T x, -R^T y, -R^T z (three.js looks down -z with y up), at the centre
  const [x, y, z] = [rt(cam.r, [1, 0, 0]), rt(cam.r, [0, 1, 0]), rt(cam.r, [0, 0, 1])];
  const c = centre(cam);
  out.matrixWorld.set(
    x[0], -y[0], -z[0], c.x,
    x[1], -y[1], -z[1], c.y,
    x[2], -y[2], -z[2], c.z,
    0, 0, 0, 1);
  out.matrix.copy(out.matrixWorld);
  out.matrixWorldInverse.copy(out.matrixWorld).invert();
  // pixels to the viewport: x_ndc = 2 (s u + ox) / W - 1, y_ndc = 1 - 2 (s v + oy) / H, with
  // u = (fx X + skew Y + cx Z) / Z, v = (fy Y + cy Z) / Z and (X, Y, Z) = (x, -y, -z) in three's axes
  const [fx, skew, cx, , fy, cy] = cam.k;
  const { s, ox, oy } = letterbox(cam, W, H);
  const a = (2 * s * cx + 2 * ox) / W - 1;
  const b = 1 - (2 * s * cy + 2 * oy) / H;
  out.projectionMatrix.set(
    2 * s * fx / W, -2 * s * skew / W, -a, 0,
    0, 2 * s * fy / H, -b, 0,
    0, 0, -(far + near) / (far - near), -2 * far * near / (far - near),
    0, 0, -1, 0);
  out.projectionMatrixInverse.copy(out.projectionMatrix).invert();
  return out;
}
