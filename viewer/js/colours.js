// Each person's colour, by id, and the shades of the other layers. The palette leaves out red
// (the worst-joint ring), grey and white (the truth, the floor and the cameras), so a pixel of a
// person's colour is that person's.

export const PALETTE = ['#1f77b4', '#ff7f0e', '#2ca02c', '#9467bd', '#e377c2', '#17becf', '#bcbd22', '#8c564b'];
export const TRUTH = '#f2f2f2';
export const CAMERA = '#8fa3bf';
export const BACKGROUND = '#15181e';

export function personColour(id) {
  return PALETTE[((id % PALETTE.length) + PALETTE.length) % PALETTE.length];
}

function mix(hex, to, t) {
  const c = parseInt(hex.slice(1), 16);
  const ch = [(c >> 16) & 255, (c >> 8) & 255, c & 255].map(x => Math.round(x + (to - x) * t));
  return '#' + ch.map(x => x.toString(16).padStart(2, '0')).join('');
}

// A view's lift: the person's colour, lighter.
export function liftColour(hex) { return mix(hex, 255, 0.5); }
// The triangulated 3D beside a fused pose: the person's colour, darker.
export function darker(hex) { return mix(hex, 0, 0.45); }
