// The viewer: reads the scene the page carries, draws a frame, and keeps the slider, playback,
// the URL (#seq=NAME&frame=N&camera=NAME), the panel and the test probe in step.
//
// The probe (the hidden #probe element) holds, after every render, the screen pixels of the main
// layer's joints of each person and their colour: what tests/view_browser.rs checks against the
// screenshot.

import * as THREE from 'three';
import { decode } from 'mvlift/data.js';
import { World } from 'mvlift/world.js';
import { People, mainLayer } from 'mvlift/people.js';
import { Overlay } from 'mvlift/overlay.js';
import * as panel from 'mvlift/panel.js';

const $ = id => document.getElementById(id);

const LAYERS = [
  ['fused', 'fused 3D (id colour)'],
  ['lift', "each camera's lift at the root (lighter)"],
  ['triangulated', 'triangulated 3D (darker)'],
  ['truth', 'truth (white)'],
  ['detections', "2D detections (in a camera's view)"],
  ['cameras', 'cameras'],
];

function hashState() {
  const h = new URLSearchParams(location.hash.slice(1));
  return { frame: h.get('frame'), seq: h.get('seq'), camera: h.get('camera'), size: h.get('size') };
}

// The middle of the people (median of their roots or joints over up to 200 frames) and how far they spread.
function extent(seq) {
  const pts = [];
  const pos = new Float32Array(3 * seq.J);
  const layer = mainLayer(seq);
  const step = Math.max(1, Math.floor(seq.frames / 200));
  for (let f = 0; f < seq.frames; f += step) {
    const [e0, e1] = seq.entries(f);
    for (let e = e0; e < e1; e++) {
      const r = seq.root(e);
      if (r) pts.push(r);
      else if (layer !== 'lift' && seq.pose(layer, e, pos)) {
        for (let j = 0; j < seq.J; j++) if (!Number.isNaN(pos[3 * j])) { pts.push([pos[3 * j], pos[3 * j + 1], pos[3 * j + 2]]); break; }
      }
    }
  }
  if (!pts.length) {
    // no world: each camera's lifts stand side by side along x (people.js), 1.2 m apart
    const n = seq.cameras.length;
    return [new THREE.Vector3(0.6 * (n - 1), 0, 0), Math.max(1.5, 0.7 * n)];
  }
  const med = k => pts.map(p => p[k]).sort((a, b) => a - b)[pts.length >> 1];
  const c = new THREE.Vector3(med(0), med(1), med(2));
  const r = Math.max(1, ...pts.map(p => c.distanceTo(new THREE.Vector3(...p))));
  return [c, r];
}

class App {
  constructor(scene, sequences) {
    this.scene = scene;
    this.sequences = sequences;
    this.world = new World($('view'));
    this.people = new People(this.world.people, scene.joints.length, scene.bones);
    this.overlay = new Overlay($('view'), scene.joints.length, scene.bones);
    this.show = Object.fromEntries(LAYERS.map(([k]) => [k, true]));
    this.playing = false;
    this.played = 0;
    this.renders = 0;
    this.f = 0;
    this.drawn = [];
    this.detections = [];
    this.timeline = new panel.Timeline($('timeline'), f => this.showFrame(f));
    this.world.onRender = cam => this.rendered(cam);
    this.world.onCameraClick = i => this.enterCamera(i);
    this.controls();
  }

  controls() {
    const sel = $('sequence');
    sel.innerHTML = this.sequences.map((s, i) => `<option value="${i}">${s.name} (${s.frames} frames)</option>`).join('');
    sel.hidden = this.sequences.length < 2;
    sel.addEventListener('change', () => { this.setSequence(Number(sel.value)); this.showFrame(0); });
    $('slider').addEventListener('input', () => { this.pause(); this.showFrame(Number($('slider').value)); });
    $('play').addEventListener('click', () => (this.playing ? this.pause() : this.play()));
    $('leave').addEventListener('click', () => this.leaveCamera());
    const present = new Set(this.sequences.flatMap(s => [...s.layers, ...(s.head.lifts ? ['lift'] : []), ...(s.head.detections ? ['detections'] : []), ...(s.cameras.some(c => c.calibrated) ? ['cameras'] : [])]));
    $('layers').innerHTML = LAYERS.filter(([k]) => present.has(k))
      .map(([k, label]) => `<label><input type="checkbox" data-layer="${k}" checked> ${label}</label>`).join('');
    for (const box of $('layers').querySelectorAll('input')) {
      box.addEventListener('change', () => {
        this.show[box.dataset.layer] = box.checked;
        if (box.dataset.layer === 'cameras') this.world.setCamerasVisible(box.checked);
        this.showFrame(this.f);
      });
    }
    window.addEventListener('keydown', ev => {
      if (ev.target.tagName === 'INPUT' && ev.target.type !== 'range') return;
      if (ev.key === ' ') { ev.preventDefault(); this.playing ? this.pause() : this.play(); }
      else if (ev.key === 'ArrowRight') { this.pause(); this.showFrame(Math.min(this.seq.frames - 1, this.f + 1)); }
      else if (ev.key === 'ArrowLeft') { this.pause(); this.showFrame(Math.max(0, this.f - 1)); }
      else if (ev.key === 'Escape') this.leaveCamera();
    });
  }

  setSequence(i) {
    this.seqIndex = i;
    this.seq = this.sequences[i];
    $('sequence').value = String(i);
    this.leaveCamera(false);
    const [c, r] = extent(this.seq);
    this.world.setSequence(this.seq, c, r);
    this.world.setCamerasVisible(this.show.cameras);
    $('slider').max = String(this.seq.frames - 1);
    const h = this.seq.head;
    $('fps').textContent = `${+h.fps.toFixed(3)} fps (${h.fps_from})`;
    $('up').textContent = h.up ? `up [${h.up.map(x => x.toFixed(2)).join(', ')}] (${h.up_from})` : 'no world: nothing calibrated';
    const ids = panel.people(this.seq, n => { this.pause(); this.showFrame(this.seq.frameIndexOf(n)); });
    this.timeline.set(this.seq, ids);
    panel.cameras(this.seq, ci => this.enterCamera(ci));
  }

  showFrame(f) {
    this.f = f;
    $('slider').value = String(f);
    $('frame-label').textContent = `frame ${this.seq.frameNumber(f)} (${f + 1} of ${this.seq.frames})`;
    this.drawn = this.people.draw(this.seq, f, this.show, this.world.viewCamera);
    if (!this.playing) panel.now(this.scene, this.seq, f, ci => this.enterCamera(ci));
    this.timeline.cursor(f);
    this.world.request();
    if (!this.playing) this.writeHash();
  }

  writeHash() {
    const parts = [];
    const size = hashState().size;
    if (size) parts.push(`size=${size}`);
    if (this.sequences.length > 1) parts.push(`seq=${encodeURIComponent(this.seq.name)}`);
    parts.push(`frame=${this.seq.frameNumber(this.f)}`);
    if (this.world.viewCamera !== null) parts.push(`camera=${encodeURIComponent(this.seq.cameras[this.world.viewCamera].name)}`);
    const hash = '#' + parts.join('&');
    if (location.hash !== hash) history.replaceState(null, '', hash);
  }

  applyHash() {
    const h = hashState();
    let i = this.sequences.findIndex(s => s.name === h.seq);
    if (i < 0) i = this.seqIndex ?? 0;
    if (i !== this.seqIndex) this.setSequence(i);
    const n = h.frame === null ? null : Number(h.frame);
    const f = n === null || Number.isNaN(n) ? this.f : this.seq.frameIndexOf(n);
    const ci = h.camera === null ? -1 : this.seq.cameras.findIndex(c => c.name === h.camera);
    if (ci >= 0 && this.seq.cameras[ci].calibrated) this.enterCamera(ci, false);
    this.showFrame(Math.min(f, this.seq.frames - 1));
  }

  enterCamera(ci, redraw = true) {
    const cam = this.seq.cameras[ci];
    if (!cam.calibrated || !cam.size[0]) return;
    this.world.enterCamera(ci);
    $('camera-bar').hidden = false;
    $('camera-name').textContent = `${cam.name}'s view: its 2D detections (circles, dashed) and its lift re-projected (solid)`;
    if (redraw) this.showFrame(this.f);
  }

  leaveCamera(redraw = true) {
    if (this.world.viewCamera === null) return;
    this.world.leaveCamera();
    $('camera-bar').hidden = true;
    this.overlay.clear();
    if (redraw) this.showFrame(this.f);
  }

  play() {
    this.playing = true;
    $('play').textContent = 'Pause';
    let last = performance.now(), owed = 0;
    const tick = now => {
      if (!this.playing) return;
      owed += ((now - last) / 1000) * this.seq.head.fps;
      last = now;
      if (owed >= 1) {
        const step = Math.floor(owed);
        owed -= step;
        this.played += step; // frames advanced since the page opened (scripts/bench-view.py)
        this.showFrame((this.f + step) % this.seq.frames);
        this.world.renderNow();
      }
      requestAnimationFrame(tick);
    };
    requestAnimationFrame(tick);
  }

  pause() {
    if (!this.playing) return;
    this.playing = false;
    $('play').textContent = 'Play';
    this.showFrame(this.f);
  }

  // After each render: the camera view's 2D, and the probe.
  rendered(cam) {
    this.renders++;
    const [W, H] = this.world.size();
    const ci = this.world.viewCamera;
    this.detections = ci === null ? [] : this.overlay.draw(this.seq, this.f, ci, W, H, this.show.detections);
    const people = this.drawn.map(d => {
      const joints = [];
      for (let j = 0; j < this.seq.J; j++) {
        if (Number.isNaN(d.pos[3 * j])) continue;
        const at = this.world.toScreen([d.pos[3 * j], d.pos[3 * j + 1], d.pos[3 * j + 2]], cam);
        if (at) joints.push([+at[0].toFixed(1), +at[1].toFixed(1)]);
      }
      return { id: d.id, colour: d.colour, joints };
    });
    $('probe').textContent = JSON.stringify({
      seq: this.seq.name, frame_index: this.f, frame: this.seq.frameNumber(this.f),
      camera: ci === null ? null : this.seq.cameras[ci].name, width: W, height: H,
      layer: mainLayer(this.seq), people, detections: this.detections,
    });
    if (document.body.dataset.status === 'loading') document.body.dataset.status = 'ready';
  }
}

// #size=WxH fixes the 3D view's size in CSS pixels (screenshots: the same projection whatever
// the window).
function fixSize() {
  const m = /^(\d+)x(\d+)$/.exec(new URLSearchParams(location.hash.slice(1)).get('size') || '');
  if (!m) return;
  const view = $('view');
  view.style.flex = 'none';
  view.style.width = m[1] + 'px';
  view.style.height = m[2] + 'px';
}

export async function start() {
  const t0 = performance.now();
  fixSize();
  const scene = JSON.parse($('scene').textContent);
  panel.header(scene);
  if (scene.entries === 0) {
    $('empty').hidden = false;
    $('empty').textContent = `Nothing to show: ${scene.title} holds no person in any frame.` + (scene.notes.length ? ' ' + scene.notes.join(' ') : '');
    document.body.dataset.status = 'empty';
    return;
  }
  const sequences = (await decode(scene)).filter(s => s.frames > 0);
  const app = new App(scene, sequences);
  app.applyHash();
  window.addEventListener('hashchange', () => app.applyHash());
  document.body.dataset.loadMs = String(Math.round(performance.now() - t0));
  window.mvliftApp = app;
}
