// A camera's own view, drawn in 2D over the 3D one: the image's border (letterboxed as the 3D
// camera projects it), and that camera's 2D detections of the frame (hollow circles, dashed
// bones, in each person's colour), so the lift re-projected by the 3D view lies over what the
// network was given.

import { letterbox } from 'mvlift/cameras.js';
import { WORST_COLOUR } from 'mvlift/skeleton.js';
import { personColour } from 'mvlift/colours.js';

export class Overlay {
  constructor(container, joints, bones) {
    this.canvas = document.createElement('canvas');
    this.canvas.className = 'overlay';
    container.appendChild(this.canvas);
    this.J = joints;
    this.bones = bones;
    this.xy = new Float32Array(2 * joints);
    this.conf = new Float32Array(joints);
  }

  clear() {
    const g = this.canvas.getContext('2d');
    g.clearRect(0, 0, this.canvas.width, this.canvas.height);
  }

  // Draws camera ci's detections of frame f; returns them in screen pixels [{ id, colour, points }].
  draw(seq, f, ci, W, H, showDetections) {
    const dpr = window.devicePixelRatio || 1;
    this.canvas.width = Math.round(W * dpr);
    this.canvas.height = Math.round(H * dpr);
    this.canvas.style.width = W + 'px';
    this.canvas.style.height = H + 'px';
    const g = this.canvas.getContext('2d');
    g.setTransform(dpr, 0, 0, dpr, 0, 0);
    g.clearRect(0, 0, W, H);
    const cam = seq.cameras[ci];
    const { s, ox, oy } = letterbox(cam, W, H);
    // outside the image: dimmed, so what the camera sees stands out
    g.fillStyle = 'rgba(10, 12, 16, 0.7)';
    g.fillRect(0, 0, W, H);
    g.clearRect(ox, oy, s * cam.size[0], s * cam.size[1]);
    g.strokeStyle = '#8fa3bf';
    g.lineWidth = 1;
    g.strokeRect(ox + 0.5, oy + 0.5, s * cam.size[0] - 1, s * cam.size[1] - 1);
    g.fillStyle = '#c8d0dc';
    g.font = '13px sans-serif';
    g.fillText(`${cam.name}  ${cam.size[0]} x ${cam.size[1]}`, ox + 8, oy + 18);
    const out = [];
    if (!showDetections) return out;
    const [e0, e1] = seq.entries(f);
    for (let e = e0; e < e1; e++) {
      const [v0, v1] = seq.views(e);
      for (let v = v0; v < v1; v++) {
        if (seq.viewCamera(v) !== ci || !seq.detection(v, this.xy, this.conf)) continue;
        const id = seq.person(e);
        const colour = personColour(id);
        const at = j => [ox + s * this.xy[2 * j], oy + s * this.xy[2 * j + 1]];
        g.strokeStyle = colour;
        g.setLineDash([5, 4]);
        g.beginPath();
        for (const [a, b] of this.bones) {
          if (this.conf[a] <= 0 || this.conf[b] <= 0) continue;
          g.moveTo(...at(a));
          g.lineTo(...at(b));
        }
        g.stroke();
        g.setLineDash([]);
        const points = [];
        for (let j = 0; j < this.J; j++) {
          if (this.conf[j] <= 0) continue;
          const [x, y] = at(j);
          points.push([x, y]);
          g.beginPath();
          g.arc(x, y, 5, 0, 2 * Math.PI);
          g.stroke();
        }
        const err = seq.error(v);
        if (err && err.worst !== null && this.conf[err.worst] > 0) {
          g.strokeStyle = WORST_COLOUR;
          g.lineWidth = 2;
          g.beginPath();
          g.arc(...at(err.worst), 10, 0, 2 * Math.PI);
          g.stroke();
          g.lineWidth = 1;
        }
        out.push({ id, colour, points });
      }
    }
    return out;
  }
}
