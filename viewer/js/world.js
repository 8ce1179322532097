// The 3D view: renderer, floor from the world's up, cameras as frusta with their names, orbit /
// pan / zoom (three.js's OrbitControls), and a camera's own view (its projection from K, R, t).

import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { BACKGROUND, CAMERA } from 'mvlift/colours.js';
import { centre, frustum, isPortrait, threeCamera } from 'mvlift/cameras.js';

export class World {
  constructor(container) {
    this.container = container;
    this.renderer = new THREE.WebGLRenderer({ antialias: true });
    this.renderer.setPixelRatio(window.devicePixelRatio || 1);
    container.appendChild(this.renderer.domElement);
    this.scene = new THREE.Scene();
    this.scene.background = new THREE.Color(BACKGROUND);
    this.people = new THREE.Group();
    this.scene.add(this.people);
    this.fixed = new THREE.Group(); // floor and frusta of the sequence shown
    this.scene.add(this.fixed);
    this.orbit = new THREE.PerspectiveCamera(50, 1, 0.02, 500);
    this.labels = document.createElement('div');
    this.labels.className = 'labels';
    container.appendChild(this.labels);
    this.viewCamera = null; // index of the camera whose view is shown, or null
    this.onRender = () => {};
    this.onCameraClick = () => {};
    this.pending = false;
    this.showCameras = true;
    window.addEventListener('resize', () => this.resize());
    this.pickOnClick();
  }

  size() { return [this.container.clientWidth || 1, this.container.clientHeight || 1]; }

  resize() {
    const [w, h] = this.size();
    this.renderer.setSize(w, h);
    this.orbit.aspect = w / h;
    this.orbit.updateProjectionMatrix();
    this.request();
  }

  // The sequence's world: up, floor, frusta; the orbit camera framing cameras and people.
  setSequence(seq, centreOfPeople, radius) {
    this.seq = seq;
    this.fixed.clear();
    this.labels.textContent = '';
    this.frusta = [];
    const up = seq.head.up ? new THREE.Vector3(...seq.head.up) : new THREE.Vector3(0, -1, 0);
    this.up = up;
    const cams = seq.cameras.map((c, i) => ({ c, i })).filter(({ c }) => c.calibrated && c.size[0] > 0);
    let r = radius;
    for (const { c } of cams) r = Math.max(r, centre(c).distanceTo(centreOfPeople));
    this.radius = Math.max(r, 0.5);
    if (seq.head.floor !== null && seq.head.floor !== undefined) this.addFloor(up, seq.head.floor * 1e-3, centreOfPeople);
    const depth = THREE.MathUtils.clamp(0.08 * this.radius, 0.15, 0.6);
    for (const { c, i } of cams) this.addCamera(c, i, depth);
    this.frame(up, centreOfPeople);
    this.resize();
  }

  addFloor(up, height, around) {
    const size = Math.ceil(2.2 * this.radius);
    const grid = new THREE.GridHelper(size, Math.max(2, Math.round(size / 0.5)), 0x4a5262, 0x2c323d);
    grid.quaternion.setFromUnitVectors(new THREE.Vector3(0, 1, 0), up);
    const foot = around.clone().addScaledVector(up, height - around.dot(up));
    grid.position.copy(foot);
    this.fixed.add(grid);
  }

  addCamera(cam, index, depth) {
    const geo = new THREE.BufferGeometry();
    geo.setAttribute('position', new THREE.Float32BufferAttribute(frustum(cam, depth), 3));
    const lines = new THREE.LineSegments(geo, new THREE.LineBasicMaterial({ color: CAMERA }));
    lines.userData.camera = index;
    this.fixed.add(lines);
    this.frusta.push(lines);
    const label = document.createElement('button');
    label.className = 'cam-label';
    label.textContent = cam.name;
    label.title = `${cam.name}: ${cam.size[0]} x ${cam.size[1]} ${isPortrait(cam) ? 'portrait' : 'landscape'} (click for its view)`;
    label.addEventListener('click', () => this.onCameraClick(index));
    label.dataset.camera = index;
    this.labels.appendChild(label);
    label._at = centre(cam);
  }

  // The orbit camera above and behind the people, its up the world's.
  frame(up, target) {
    if (this.controls) this.controls.dispose();
    this.orbit.up.copy(up);
    // from the first camera's side, else from behind (-z: for lifts without a world, as their
    // cameras see them), else any horizontal direction
    let side = new THREE.Vector3(0, 0, -1);
    if (this.frusta.length) side.fromArray(this.frusta[0].geometry.attributes.position.array, 0).sub(target);
    side.addScaledVector(up, -side.dot(up));
    for (const axis of [[1, 0, 0], [0, 1, 0]]) {
      if (side.lengthSq() > 1e-6) break;
      side.fromArray(axis).addScaledVector(up, -up.dot(new THREE.Vector3(...axis)));
    }
    side.normalize();
    const d = 1.25 * this.radius;
    this.orbit.position.copy(target).addScaledVector(side, d).addScaledVector(up, 0.6 * d);
    this.controls = new OrbitControls(this.orbit, this.renderer.domElement);
    this.controls.target.copy(target);
    this.controls.update();
    this.controls.addEventListener('change', () => this.request());
    this.controls.enabled = this.viewCamera === null;
  }

  // A click (not a drag) on a frustum shows that camera's view.
  pickOnClick() {
    const el = this.renderer.domElement;
    let down = null;
    el.addEventListener('pointerdown', e => { down = [e.clientX, e.clientY]; });
    el.addEventListener('pointerup', e => {
      if (!down || Math.hypot(e.clientX - down[0], e.clientY - down[1]) > 4 || this.viewCamera !== null) return;
      const rect = el.getBoundingClientRect();
      const ndc = new THREE.Vector2(((e.clientX - rect.left) / rect.width) * 2 - 1, 1 - ((e.clientY - rect.top) / rect.height) * 2);
      const ray = new THREE.Raycaster();
      ray.params.Line.threshold = 0.02 * this.radius;
      ray.setFromCamera(ndc, this.orbit);
      const hit = ray.intersectObjects(this.frusta, false)[0];
      if (hit) this.onCameraClick(hit.object.userData.camera);
    });
  }

  // The camera rendering now: the orbit camera, or the real camera's projection.
  active() {
    if (this.viewCamera === null) return this.orbit;
    const [w, h] = this.size();
    return threeCamera(this.seq.cameras[this.viewCamera], w, h);
  }

  enterCamera(index) {
    this.viewCamera = index;
    if (this.controls) this.controls.enabled = false;
    this.request();
  }

  leaveCamera() {
    this.viewCamera = null;
    if (this.controls) this.controls.enabled = true;
    this.request();
  }

  setCamerasVisible(on) {
    this.showCameras = on;
    for (const f of this.frusta || []) f.visible = on;
    this.request();
  }

  request() {
    if (this.pending) return;
    this.pending = true;
    requestAnimationFrame(() => {
      if (!this.pending) return; // drawn already by renderNow
      this.pending = false;
      this.render();
    });
  }

  // Draws now (playback, inside its own animation frame), and drops a pending request.
  renderNow() {
    this.pending = false;
    this.render();
  }

  // Screen pixels of a world point (metres) through the active camera; null when behind it or off screen.
  toScreen(p, cam = this.active()) {
    const v = new THREE.Vector3(p[0], p[1], p[2]).project(cam);
    const [w, h] = this.size();
    if (v.z < -1 || v.z > 1) return null;
    const x = (v.x + 1) / 2 * w, y = (1 - v.y) / 2 * h;
    return x >= 0 && y >= 0 && x < w && y < h ? [x, y] : null;
  }

  render() {
    const cam = this.active();
    this.renderer.render(this.scene, cam);
    for (const label of this.labels.children) {
      const at = this.viewCamera === null && this.showCameras ? this.toScreen([label._at.x, label._at.y, label._at.z], cam) : null;
      label.hidden = !at;
      if (at) label.style.transform = `translate(${at[0].toFixed(1)}px, ${at[1].toFixed(1)}px)`;
    }
    this.onRender(cam);
  }
}
