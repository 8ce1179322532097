// The people of one frame, drawn: per person the 3D layers (fused, triangulated, truth) and each
// view's lift placed at the person's root (R^T X + root), each in its id's colour. The main layer
// (fused where there is one, else the triangulated 3D, else the truth) is drawn in the id's own
// colour over everything, so its joints always show; the worst joint gets a red ring.

import { Pool } from 'mvlift/skeleton.js';
import { TRUTH, darker, liftColour, personColour } from 'mvlift/colours.js';
import { rotate } from 'mvlift/cameras.js';

// Where the lifts of a capture without calibration stand: one camera's beside the next, metres.
const SIDE_BY_SIDE = 1.2;

export function mainLayer(seq) {
  return ['fused', 'triangulated', 'truth'].find(l => seq.layers.includes(l)) || (seq.head.lifts ? 'lift' : null);
}

export class People {
  constructor(parent, joints, bones) {
    this.parent = parent;
    this.J = joints;
    this.bones = bones;
    this.pools = {};
    this.pos = new Float32Array(3 * joints);
    this.lift = new Float32Array(3 * joints);
  }

  pool(key) {
    if (!this.pools[key]) {
      const style = {
        main: { size: 8, opacity: 1, onTop: true },
        triangulated: { size: 6, opacity: 1, onTop: false },
        truth: { size: 5, opacity: 0.9, onTop: false },
        lift: { size: 4, opacity: 0.75, onTop: false },
      }[key];
      this.pools[key] = new Pool(this.parent, this.bones, this.J, style);
    }
    return this.pools[key];
  }

  // Draws frame f of seq; returns the main layer's poses [{ id, colour, pos }] (pos in metres,
  // NaN where missing). show: which layers are on; only: the one camera whose lifts to draw.
  draw(seq, f, show, only) {
    for (const p of Object.values(this.pools)) p.reset();
    const main = mainLayer(seq);
    const drawn = [];
    const [e0, e1] = seq.entries(f);
    for (let e = e0; e < e1; e++) {
      const id = seq.person(e);
      const colour = personColour(id);
      for (const layer of seq.layers) {
        if (!seq.pose(layer, e, this.pos)) continue;
        const isMain = layer === main;
        if (isMain) drawn.push({ id, colour, pos: this.pos.slice() });
        if (!show[layer]) continue;
        const c = isMain ? colour : layer === 'truth' ? TRUTH : darker(colour);
        const worst = layer === 'triangulated' ? (seq.triangulatedError(e) || {}).worst : null;
        this.pool(isMain ? 'main' : layer).next().update(this.pos, c, worst ?? null);
      }
      if (show.lift) this.drawLifts(seq, e, id, colour, main === 'lift' ? drawn : null, only);
    }
    for (const p of Object.values(this.pools)) p.finish();
    return drawn;
  }

  // The worst joint is ringed on one lift: in a camera's view that camera's, else the lift
  // farthest off (the panel lists every view's).
  drawLifts(seq, e, id, colour, drawn, only) {
    const root = seq.root(e);
    const [v0, v1] = seq.views(e);
    let ringed = -1, worstMm = -1;
    for (let v = v0; v < v1; v++) {
      const err = seq.error(v);
      if (err && err.mm > worstMm && (only === null || only === seq.viewCamera(v))) [ringed, worstMm] = [v, err.mm];
    }
    for (let v = v0; v < v1; v++) {
      const ci = seq.viewCamera(v);
      if ((only !== null && only !== ci) || !seq.lift(v, this.lift)) continue;
      const cam = seq.cameras[ci];
      if (cam.calibrated && !root) continue;
      for (let j = 0; j < this.J; j++) {
        const p = [this.lift[3 * j], this.lift[3 * j + 1], this.lift[3 * j + 2]];
        const w = cam.calibrated ? rotate(cam, p) : [p[0] + SIDE_BY_SIDE * ci, p[1], p[2]];
        const at = cam.calibrated ? root : [0, 0, 0];
        this.pos[3 * j] = w[0] + at[0];
        this.pos[3 * j + 1] = w[1] + at[1];
        this.pos[3 * j + 2] = w[2] + at[2];
      }
      const err = v === ringed ? seq.error(v) : null;
      if (drawn) drawn.push({ id, colour, pos: this.pos.slice() });
      this.pool(drawn ? 'main' : 'lift').next().update(this.pos, drawn ? colour : liftColour(colour), err ? err.worst : null);
    }
  }
}
