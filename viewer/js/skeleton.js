// One drawn skeleton: bones as line segments and joints as screen-sized points, in one colour,
// updated in place every frame (missing joints and the bones touching them are left out).

import * as THREE from 'three';

// The ring that marks a view's worst joint: a hollow circle texture for a screen-sized point.
let ringTexture = null;
function ring() {
  if (ringTexture) return ringTexture;
  const c = document.createElement('canvas');
  c.width = c.height = 64;
  const g = c.getContext('2d');
  g.strokeStyle = '#ffffff';
  g.lineWidth = 10;
  g.beginPath();
  g.arc(32, 32, 26, 0, 2 * Math.PI);
  g.stroke();
  ringTexture = new THREE.CanvasTexture(c);
  return ringTexture;
}

export const WORST_COLOUR = '#ff3030';

export class Skeleton {
  // style: { size (px), opacity, onTop (drawn over everything, joints always visible) }
  constructor(bones, joints, style) {
    this.bones = bones;
    this.J = joints;
    this.group = new THREE.Group();
    const lineGeo = new THREE.BufferGeometry();
    lineGeo.setAttribute('position', new THREE.BufferAttribute(new Float32Array(bones.length * 6), 3));
    // on top: in the transparent queue too, which three.js draws after every opaque object,
    // sorted by renderOrder, so nothing drawn later covers these joints
    const transparent = style.onTop || style.opacity < 1;
    this.lineMat = new THREE.LineBasicMaterial({ transparent, opacity: style.opacity, depthTest: !style.onTop });
    this.lines = new THREE.LineSegments(lineGeo, this.lineMat);
    const pointGeo = new THREE.BufferGeometry();
    pointGeo.setAttribute('position', new THREE.BufferAttribute(new Float32Array(joints * 3), 3));
    this.pointMat = new THREE.PointsMaterial({
      size: style.size, sizeAttenuation: false, depthTest: !style.onTop, transparent, opacity: style.opacity,
    });
    this.points = new THREE.Points(pointGeo, this.pointMat);
    const worstGeo = new THREE.BufferGeometry();
    worstGeo.setAttribute('position', new THREE.BufferAttribute(new Float32Array(3), 3));
    this.worst = new THREE.Points(worstGeo, new THREE.PointsMaterial({
      size: 13, sizeAttenuation: false, map: ring(), transparent: true, depthTest: false,
      color: new THREE.Color(WORST_COLOUR), alphaTest: 0.5,
    }));
    for (const o of [this.lines, this.points, this.worst]) {
      o.frustumCulled = false;
      o.renderOrder = style.onTop ? 10 : 0;
      this.group.add(o);
    }
    this.worst.renderOrder = 20;
    this.worst.visible = false;
  }

  // pos: (J * 3) metres with NaN for missing joints; worst: joint index to ring, or null.
  update(pos, colour, worst) {
    this.lineMat.color.set(colour);
    this.pointMat.color.set(colour);
    const lp = this.lines.geometry.attributes.position;
    let n = 0;
    for (const [a, b] of this.bones) {
      if (Number.isNaN(pos[3 * a]) || Number.isNaN(pos[3 * b])) continue;
      lp.array.set(pos.subarray(3 * a, 3 * a + 3), 6 * n);
      lp.array.set(pos.subarray(3 * b, 3 * b + 3), 6 * n + 3);
      n++;
    }
    lp.needsUpdate = true;
    this.lines.geometry.setDrawRange(0, 2 * n);
    const pp = this.points.geometry.attributes.position;
    let m = 0;
    for (let j = 0; j < this.J; j++) {
      if (Number.isNaN(pos[3 * j])) continue;
      pp.array.set(pos.subarray(3 * j, 3 * j + 3), 3 * m);
      m++;
    }
    pp.needsUpdate = true;
    this.points.geometry.setDrawRange(0, m);
    const show = worst !== null && worst !== undefined && !Number.isNaN(pos[3 * worst]);
    this.worst.visible = show;
    if (show) {
      const wp = this.worst.geometry.attributes.position;
      wp.array.set(pos.subarray(3 * worst, 3 * worst + 3), 0);
      wp.needsUpdate = true;
    }
    this.group.visible = true;
  }

  hide() { this.group.visible = false; }
}

// Skeletons handed out per frame and taken back: one pool per layer, grown on demand.
export class Pool {
  constructor(parent, bones, joints, style) {
    this.parent = parent;
    this.make = () => new Skeleton(bones, joints, style);
    this.all = [];
    this.used = 0;
  }
  reset() { this.used = 0; }
  next() {
    if (this.used === this.all.length) {
      const s = this.make();
      this.parent.add(s.group);
      this.all.push(s);
    }
    return this.all[this.used++];
  }
  // Hides what this frame did not use.
  finish() { for (let i = this.used; i < this.all.length; i++) this.all[i].hide(); }
}
