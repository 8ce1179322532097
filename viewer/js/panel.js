// The side panel: what was opened, the people of the sequence (ids, frames, where each id is
// missing) with a timeline of who is seen when, and per frame each view's error against the
// reference with its worst joint.

import { personColour } from 'mvlift/colours.js';
import { isPortrait } from 'mvlift/cameras.js';

const $ = id => document.getElementById(id);

function esc(s) {
  return String(s).replace(/[&<>"]/g, c => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;' }[c]));
}

function swatch(id) {
  return `<span class="swatch" style="background:${personColour(id)}"></span>`;
}

function ranges(list) {
  return list.map(([a, b]) => (a === b ? `${a}` : `${a}-${b}`)).join(', ');
}

export function header(scene) {
  $('title').textContent = scene.title;
  document.title = `mvlift view: ${scene.title}`;
  const ref = scene.reference_described ? `errors against ${scene.reference_described}` : 'no reference: no errors to show';
  $('kind').textContent = `${scene.kind}; ${scene.entries} person-frames; ${ref}`;
  $('notes').innerHTML = scene.notes.map(n => `<li>${esc(n)}</li>`).join('');
  $('notes-summary').textContent = `${scene.notes.length} ${scene.notes.length === 1 ? 'note' : 'notes'} on how it was read`;
  $('notes-box').hidden = scene.notes.length === 0;
  $('notes-box').open = scene.notes.length <= 2;
}

// The people of a sequence: count, ids, frames seen, and the frames where each id is missing.
export function people(seq, onSeek) {
  const ps = seq.head.people;
  const ids = ps.map(p => p.id);
  let html = `<h2>${ps.length} ${ps.length === 1 ? 'person' : 'people'} in ${seq.frames} frames</h2><ul class="ids">`;
  for (const p of ps) {
    const gaps = p.missing_runs === 0 ? 'never missing between them'
      : `missing in ${p.missing_frames} frames: <span class="gaps">${ranges(p.missing)}${p.missing_runs > p.missing.length ? ', ...' : ''}</span>`;
    html += `<li data-id="${p.id}">${swatch(p.id)}<b>id ${p.id}</b>: ${p.frames} frames, <a href="#" data-seek="${p.first}">${p.first}</a> to <a href="#" data-seek="${p.last}">${p.last}</a>, ${gaps}</li>`;
  }
  $('people').innerHTML = html + '</ul>';
  for (const a of $('people').querySelectorAll('[data-seek]')) {
    a.addEventListener('click', ev => { ev.preventDefault(); onSeek(Number(a.dataset.seek)); });
  }
  for (const s of $('people').querySelectorAll('.gaps')) {
    s.innerHTML = s.textContent.split(', ').map(r => (r === '...' ? r : `<a href="#" data-seek="${r.split('-')[0]}">${r}</a>`)).join(', ');
    for (const a of s.querySelectorAll('[data-seek]')) a.addEventListener('click', ev => { ev.preventDefault(); onSeek(Number(a.dataset.seek)); });
  }
  return ids;
}

// Who is seen when: one row per id, a column per frame (pooled where frames outnumber pixels).
export class Timeline {
  constructor(canvas, onSeekIndex) {
    this.canvas = canvas;
    canvas.addEventListener('click', ev => {
      const r = canvas.getBoundingClientRect();
      const f = Math.floor(((ev.clientX - r.left) / r.width) * this.frames);
      onSeekIndex(Math.max(0, Math.min(this.frames - 1, f)));
    });
  }

  set(seq, ids) {
    const row = 5;
    const W = this.canvas.clientWidth || 280;
    this.canvas.width = W;
    this.canvas.height = Math.max(1, ids.length) * row + 2;
    this.frames = seq.frames;
    const g = this.canvas.getContext('2d');
    g.fillStyle = '#20242c';
    g.fillRect(0, 0, W, this.canvas.height);
    const rowOf = new Map(ids.map((id, i) => [id, i]));
    for (let f = 0; f < seq.frames; f++) {
      const x = Math.floor((f / seq.frames) * W);
      const w = Math.max(1, Math.ceil(W / seq.frames));
      const [e0, e1] = seq.entries(f);
      for (let e = e0; e < e1; e++) {
        const id = seq.person(e);
        g.fillStyle = personColour(id);
        g.fillRect(x, 1 + row * rowOf.get(id), w, row - 1);
      }
    }
    this.base = g.getImageData(0, 0, W, this.canvas.height);
  }

  cursor(f) {
    if (!this.base) return;
    const g = this.canvas.getContext('2d');
    g.putImageData(this.base, 0, 0);
    const x = Math.floor(((f + 0.5) / this.frames) * this.canvas.width);
    g.fillStyle = '#ffffff';
    g.fillRect(x, 0, 1, this.canvas.height);
  }
}

// This frame: each person, the triangulated 3D against the truth, each view's error and worst joint.
export function now(scene, seq, f, onCamera) {
  const [e0, e1] = seq.entries(f);
  const joint = j => (j === null ? '' : `, worst ${esc(scene.joints[j])}`);
  let html = `<h2>Frame ${seq.frameNumber(f)}: ${e1 - e0} ${e1 - e0 === 1 ? 'person' : 'people'}</h2>`;
  for (let e = e0; e < e1; e++) {
    const id = seq.person(e);
    html += `<div class="entry">${swatch(id)}<b>id ${id}</b>`;
    const t = seq.triangulatedError(e);
    if (t) html += ` <span class="tri">triangulated vs truth ${t.mm.toFixed(1)} mm${joint(t.worst)}</span>`;
    html += '<ul class="views">';
    const [v0, v1] = seq.views(e);
    for (let v = v0; v < v1; v++) {
      const ci = seq.viewCamera(v);
      const err = seq.error(v);
      const text = err ? `${err.mm.toFixed(1)} mm${joint(err.worst)}` : '';
      html += `<li><a href="#" data-camera="${ci}">${esc(seq.cameras[ci].name)}</a> <span class="err">${text}</span></li>`;
    }
    html += '</ul></div>';
  }
  $('now').innerHTML = html;
  for (const a of $('now').querySelectorAll('[data-camera]')) {
    a.addEventListener('click', ev => { ev.preventDefault(); onCamera(Number(a.dataset.camera)); });
  }
}

export function cameras(seq, onCamera) {
  const cams = seq.cameras;
  let html = `<h2>${cams.length} cameras</h2><ul class="cams">`;
  cams.forEach((c, i) => {
    const shape = c.calibrated && c.size[0] > 0 ? `${c.size[0]} x ${c.size[1]}, ${isPortrait(c) ? 'portrait' : 'landscape'}` : 'not calibrated';
    html += `<li><a href="#" data-camera="${i}">${esc(c.name)}</a> ${shape}</li>`;
  });
  $('cameras').innerHTML = html + '</ul>';
  for (const a of $('cameras').querySelectorAll('[data-camera]')) {
    a.addEventListener('click', ev => { ev.preventDefault(); onCamera(Number(a.dataset.camera)); });
  }
}
