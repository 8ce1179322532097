// The scene as the page reads it: the JSON header written by src/view/encode.rs and, per
// sequence, its gzip-compressed binary block (base64) inflated into typed arrays. Coordinates are
// int16 codes: world = origin + code * step (mm), lifts and pixels code * their step; -32768 is a
// missing joint. The page works in metres (three.js units), so mm are scaled by 1e-3 here.

const MISSING = -32768;
const NO_ERROR = 65535;
const NO_JOINT = 255;
const MM = 1e-3;

function bytesOf(b64) {
  if (Uint8Array.fromBase64) return Uint8Array.fromBase64(b64); // natively, 4x faster here
  const text = atob(b64);
  const out = new Uint8Array(text.length);
  for (let i = 0; i < text.length; i++) out[i] = text.charCodeAt(i);
  return out;
}

async function inflate(b64) {
  const stream = new Blob([bytesOf(b64)]).stream().pipeThrough(new DecompressionStream('gzip'));
  return new Response(stream).arrayBuffer();
}

const TYPES = { u32: Uint32Array, u16: Uint16Array, i16: Int16Array, u8: Uint8Array };

function typed(buffer, a) {
  const T = TYPES[a.type];
  if (!T) throw new Error(`unknown array type ${a.type}`);
  if (a.type !== 'i16') return new T(buffer, a.offset, a.length);
  // int16 arrays come in byte planes: every low byte, then every high byte
  const bytes = new Uint8Array(buffer, a.offset, 2 * a.length);
  const out = new Int16Array(a.length);
  for (let i = 0; i < a.length; i++) out[i] = bytes[i] | (bytes[a.length + i] << 8);
  return out;
}

// Undoes the differences: row r of `codes` was stored as its difference from row prev[r]
// (-1: none) wherever neither code is missing; rows are decoded in order, so prev[r] is whole.
function undelta(codes, row, prev) {
  for (let r = 0; r < prev.length; r++) {
    const p = prev[r];
    if (p < 0) continue;
    for (let k = 0; k < row; k++) {
      const c = codes[r * row + k], before = codes[p * row + k];
      if (c !== MISSING && before !== MISSING) codes[r * row + k] = c + before;
    }
  }
}

// Each entry's previous entry of the same person, and each view's previous view of the same
// person by the same camera (-1: none), as src/view/encode.rs pairs them.
function previous(a) {
  const n = a.person.length, v = a.view_camera.length;
  const entry = new Int32Array(n), view = new Int32Array(v);
  const lastEntry = new Map(), lastView = new Map();
  for (let e = 0; e < n; e++) {
    const id = a.person[e];
    entry[e] = lastEntry.has(id) ? lastEntry.get(id) : -1;
    lastEntry.set(id, e);
    for (let k = a.view_start[e]; k < a.view_start[e + 1]; k++) {
      const key = id * 65536 + a.view_camera[k];
      view[k] = lastView.has(key) ? lastView.get(key) : -1;
      lastView.set(key, k);
    }
  }
  return { entry, view };
}

// One sequence: its header and arrays, with accessors by frame index f, entry e and view v.
export class Sequence {
  constructor(head, buffer, joints) {
    this.head = head;
    this.name = head.name;
    this.J = joints;
    this.a = {};
    for (const [name, a] of Object.entries(head.arrays)) this.a[name] = typed(buffer, a);
    const prev = previous(this.a);
    for (const [name, a] of Object.entries(head.arrays)) {
      if (a.delta) undelta(this.a[name], a.row, ['lift', 'pixels'].includes(name) ? prev.view : prev.entry);
    }
    this.frames = head.frames;
    this.origin = head.world.origin;
    this.step = head.world.step;
    this.layers = head.layers;
    this.cameras = head.cameras;
  }

  frameNumber(f) { return this.a.frame_number[f]; }

  // The frame index showing frame number n, or the nearest one after it (the last if none).
  frameIndexOf(n) {
    const fn = this.a.frame_number;
    let lo = 0, hi = fn.length - 1;
    while (lo < hi) {
      const mid = (lo + hi) >> 1;
      if (fn[mid] < n) lo = mid + 1; else hi = mid;
    }
    return lo;
  }

  entries(f) { return [this.a.frame_start[f], this.a.frame_start[f + 1]]; }
  person(e) { return this.a.person[e]; }

  // World point from three codes at i, in metres; null when missing.
  worldAt(codes, i, out) {
    if (codes[i] === MISSING) return null;
    out[0] = (this.origin[0] + codes[i] * this.step) * MM;
    out[1] = (this.origin[1] + codes[i + 1] * this.step) * MM;
    out[2] = (this.origin[2] + codes[i + 2] * this.step) * MM;
    return out;
  }

  root(e) {
    return this.worldAt(this.a.root, 3 * e, [0, 0, 0]);
  }

  // Fills out (J * 3) with a world layer's pose in metres (NaN where missing); false without it.
  pose(layer, e, out) {
    const codes = this.a[layer];
    if (!codes) return false;
    let any = false;
    const p = [0, 0, 0];
    for (let j = 0; j < this.J; j++) {
      const got = this.worldAt(codes, 3 * (e * this.J + j), p);
      out[3 * j] = got ? p[0] : NaN;
      out[3 * j + 1] = got ? p[1] : NaN;
      out[3 * j + 2] = got ? p[2] : NaN;
      any = any || !!got;
    }
    return any;
  }

  views(e) { return [this.a.view_start[e], this.a.view_start[e + 1]]; }
  viewCamera(v) { return this.a.view_camera[v]; }

  // The view's root-relative lift in its camera's frame, metres, into out (J * 3); false without.
  lift(v, out) {
    const codes = this.a.lift;
    if (!codes || codes[3 * this.J * v] === MISSING) return false;
    const s = this.head.lift_step * MM;
    for (let i = 0; i < 3 * this.J; i++) out[i] = codes[3 * this.J * v + i] * s;
    return true;
  }

  // The view's 2D detection, pixels, into xy (J * 2) and conf (J, 0 = missing); false without.
  detection(v, xy, conf) {
    const codes = this.a.pixels;
    if (!codes) return false;
    let any = false;
    for (let j = 0; j < this.J; j++) {
      const c = this.a.confidence[v * this.J + j];
      conf[j] = c === 0 ? 0 : (c - 1) / 14;
      xy[2 * j] = codes[2 * (v * this.J + j)] * this.head.pixel_step;
      xy[2 * j + 1] = codes[2 * (v * this.J + j) + 1] * this.head.pixel_step;
      any = any || c > 0;
    }
    return any;
  }

  // A view's error against the reference: { mm, worst } or null.
  error(v) {
    const e = this.a.err[v];
    if (e === NO_ERROR) return null;
    const w = this.a.worst[v];
    return { mm: e / 10, worst: w === NO_JOINT ? null : w };
  }

  triangulatedError(e) {
    const x = this.a.tri_err[e];
    if (x === NO_ERROR) return null;
    const w = this.a.tri_worst[e];
    return { mm: x / 10, worst: w === NO_JOINT ? null : w };
  }
}

// The scene from the page's JSON: every sequence inflated.
export async function decode(scene) {
  if (scene.format !== 'mvlift-view/1') throw new Error(`scene format ${scene.format}, expected mvlift-view/1`);
  const sequences = [];
  for (const [i, head] of scene.sequences.entries()) {
    // the packed block sits in a script element of its own (src/view/html.rs)
    const buffer = await inflate(head.data ?? document.getElementById(`scene-data-${i}`).textContent);
    if (buffer.byteLength !== head.bytes) {
      throw new Error(`sequence ${head.name}: ${buffer.byteLength} bytes inflated, expected ${head.bytes}`);
    }
    sequences.push(new Sequence(head, buffer, scene.joints.length));
  }
  return sequences;
}
