//! A [`Scene`] packed for the page: per sequence a JSON header (cameras, up, floor, people, the
//! quantisation steps and where each array lies) and one binary block, gzip-compressed and in
//! base64, that the page inflates with the browser's own `DecompressionStream`.
//!
//! Coordinates are quantised to int16: world points as `round((x - origin) / step)` with one
//! origin and step per sequence (1 mm, or the largest distance from the origin / 16 000 where
//! that is larger: a space of more than 16 m), lifts (root-relative, mm; 1 mm) and pixels (half a
//! pixel) with steps of their own. `-32768` marks a missing joint. An int16 array is stored as differences from the
//! same person's previous entry (a view: the same person's previous view by the same camera) where
//! both codes are there, and in byte planes (`row` codes a row, `delta`), which the page undoes
//! in order. The block's arrays, each 4-byte aligned:
//!
//! ```text
//! frame_number  u32 (F)          the frames, increasing
//! frame_start   u32 (F + 1)      entries of frame f: frame_start[f] .. frame_start[f + 1]
//! person        u32 (N)          each entry's person id
//! root          i16 (N, 3)       world
//! fused, triangulated, truth     i16 (N, J, 3) world, those the sequence has
//! tri_err       u16 (N)          triangulated vs truth, 0.1 mm (65535: none); tri_worst u8 (N)
//! view_start    u32 (N + 1)      views of entry e: view_start[e] .. view_start[e + 1]
//! view_camera   u16 (V)
//! lift          i16 (V, J, 3)    camera frame, root-relative
//! pixels        i16 (V, J, 2); confidence u8 (V, J): 0 missing, else 1 + round(14 c) (15 levels)
//! err           u16 (V)          the lift against the reference, 0.1 mm; worst u8 (V) (255: none)
//! ```

use std::collections::BTreeMap;
use std::io::Write as _;

use glam::{Vec2, Vec3};
use serde_json::{json, Value};

use crate::data::frame::Pose3d;
use crate::view::scene::{PoseError, Scene, SceneSequence};

/// The page's `format` field.
pub const FORMAT: &str = "mvlift-view/1";
/// int16 value of a missing coordinate.
const MISSING: i16 = i16::MIN;
/// The largest quantised magnitude: half of int16's, so that the difference of two codes
/// ([`Block::i16s`]) is an int16 too and never the missing code.
const SPAN: f32 = 16_000.0;
/// The finest steps: a millimetre in the world and in a lift, half a pixel in an image, which the
/// eye cannot tell from the values themselves (the errors the page shows are computed before
/// quantising); finer steps only make the noise of the poses cost more bytes.
const WORLD_STEP: f32 = 1.0;
const LIFT_STEP: f32 = 1.0;
const PIXEL_STEP: f32 = 0.5;
/// u16 value of "no error".
const NO_ERROR: u16 = u16::MAX;
/// u8 value of "no worst joint".
const NO_JOINT: u8 = u8::MAX;

/// The JSON the page reads: the scene's header and every sequence's packed block.
pub fn encode(scene: &Scene) -> Value {
    let s = &scene.skeleton;
    json!({
        "format": FORMAT,
        "title": scene.title,
        "kind": scene.kind,
        "notes": scene.notes,
        "joints": s.joints,
        "bones": s.bones.iter().map(|&(a, b)| [a, b]).collect::<Vec<_>>(),
        "root": s.root,
        "reference": scene.reference.map(|r| r.name()),
        "reference_described": scene.reference.map(|r| r.described()),
        "entries": scene.entries(),
        "sequences": scene.sequences.iter().map(|q| sequence(q, s.joints.len())).collect::<Vec<_>>(),
    })
}

/// Little-endian arrays, each starting at a multiple of 4 bytes.
#[derive(Default)]
struct Block {
    bytes: Vec<u8>,
    arrays: BTreeMap<String, Value>,
}

impl Block {
    fn put(&mut self, name: &str, kind: &str, len: usize, data: impl IntoIterator<Item = u8>) {
        while !self.bytes.len().is_multiple_of(4) {
            self.bytes.push(0);
        }
        let offset = self.bytes.len();
        self.bytes.extend(data);
        self.arrays.insert(name.into(), json!({ "type": kind, "offset": offset, "length": len }));
    }
    fn u32s(&mut self, name: &str, v: &[u32]) {
        self.put(name, "u32", v.len(), v.iter().flat_map(|x| x.to_le_bytes()));
    }
    fn u16s(&mut self, name: &str, v: &[u16]) {
        self.put(name, "u16", v.len(), v.iter().flat_map(|x| x.to_le_bytes()));
    }
    /// int16 codes, each row of `row` codes stored as its difference from the row `prev` names
    /// (the same person's previous entry, or view) where neither code is missing, then split into
    /// byte planes (every low byte, then every high byte): small differences make long runs
    /// that gzip packs several times tighter than the codes themselves.
    fn i16s(&mut self, name: &str, v: &[i16], row: usize, prev: Option<&[Option<usize>]>) {
        let mut d = v.to_vec();
        if let Some(prev) = prev {
            for (r, p) in prev.iter().enumerate() {
                let Some(p) = p else { continue };
                for k in 0..row {
                    let (cur, before) = (v[r * row + k], v[p * row + k]);
                    if cur != MISSING && before != MISSING {
                        // |cur|, |before| <= SPAN = 16 000: the difference fits and is never MISSING
                        d[r * row + k] = cur - before;
                    }
                }
            }
        }
        let planes =
            d.iter().map(|x| x.to_le_bytes()[0]).chain(d.iter().map(|x| x.to_le_bytes()[1]));
        self.put(name, "i16", v.len(), planes);
        let a = self.arrays.get_mut(name).expect("just put");
        a["row"] = json!(row);
        a["delta"] = json!(prev.is_some());
    }
    fn u8s(&mut self, name: &str, v: &[u8]) {
        self.put(name, "u8", v.len(), v.iter().copied());
    }
}

/// `round(x / step)` within int16.
fn quantise(x: f32, step: f32) -> i16 {
    (x / step).round().clamp(-SPAN, SPAN) as i16
}

/// The step that fits magnitudes up to `max` into [`SPAN`] (at least `min_step`).
fn step_for(max: f32, min_step: f32) -> f32 {
    (max / SPAN).max(min_step)
}

/// One entry's error as (0.1 mm, worst joint).
fn error_code(e: Option<PoseError>) -> (u16, u8) {
    match e {
        Some(e) => ((e.mean_mm * 10.0).round().min(65_534.0) as u16, e.worst_joint.min(254) as u8),
        None => (NO_ERROR, NO_JOINT),
    }
}

/// The world points of a sequence's 3D layers and roots.
fn world_points(q: &SceneSequence) -> impl Iterator<Item = Vec3> + '_ {
    let poses = q.entries.iter().flat_map(|e| [&e.fused, &e.triangulated, &e.truth]).flatten();
    let joints = poses
        .flat_map(|p| p.joints.iter().zip(&p.weight).filter(|(_, w)| **w > 0.0).map(|(x, _)| *x));
    joints.chain(q.entries.iter().filter_map(|e| e.root))
}

/// The middle of the points' bounding box, and the largest distance from it along an axis.
fn origin_and_extent(points: impl Iterator<Item = Vec3>) -> (Vec3, f32) {
    let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
    for p in points {
        lo = lo.min(p);
        hi = hi.max(p);
    }
    if !lo.is_finite() {
        return (Vec3::ZERO, 0.0);
    }
    let origin = ((lo + hi) * 0.5).round();
    (origin, ((hi - lo) * 0.5).max_element() + 1.0)
}

/// Where the floor lies along `up` (mm): the 1st percentile of the joints' heights, so that a
/// few wild triangulations do not sink it.
fn floor_height(q: &SceneSequence, up: Vec3) -> Option<f32> {
    let mut h: Vec<f32> = world_points(q).map(|p| p.dot(up)).collect();
    if h.is_empty() {
        return None;
    }
    h.sort_by(f32::total_cmp);
    Some(h[h.len() / 100])
}

/// Per person: frames seen, the first and last frame number, and the runs of frames between
/// them where the id is missing (as frame-number ranges, at most `SHOWN`).
fn people(q: &SceneSequence, numbers: &[u32]) -> Vec<Value> {
    const SHOWN: usize = 50;
    let index: BTreeMap<u32, usize> = numbers.iter().enumerate().map(|(i, &n)| (n, i)).collect();
    let mut seen: BTreeMap<u32, Vec<usize>> = BTreeMap::new();
    for e in &q.entries {
        seen.entry(e.person).or_default().push(index[&e.frame]);
    }
    seen.into_iter()
        .map(|(id, at)| {
            let (first, last) = (at[0], *at.last().expect("one frame at least"));
            let mut gaps = Vec::new();
            let mut missing = 0;
            for w in at.windows(2).filter(|w| w[1] > w[0] + 1) {
                missing += w[1] - w[0] - 1;
                gaps.push([numbers[w[0] + 1], numbers[w[1] - 1]]);
            }
            json!({
                "id": id,
                "frames": at.len(),
                "first": numbers[first],
                "last": numbers[last],
                "missing_frames": missing,
                "missing": gaps.iter().take(SHOWN).collect::<Vec<_>>(),
                "missing_runs": gaps.len(),
            })
        })
        .collect()
}

fn pose_codes(p: Option<&Pose3d>, j: usize, origin: Vec3, step: f32, out: &mut Vec<i16>) {
    for k in 0..j {
        match p.filter(|p| p.has(k)) {
            Some(p) => out.extend((p.joints[k] - origin).to_array().map(|x| quantise(x, step))),
            None => out.extend([MISSING; 3]),
        }
    }
}

/// A sequence's header and its block.
fn sequence(q: &SceneSequence, j: usize) -> Value {
    let numbers = q.frame_numbers();
    let (origin, extent) = origin_and_extent(world_points(q));
    let world_step = step_for(extent, WORLD_STEP);
    let views = || q.entries.iter().flat_map(|e| &e.views);
    let lift_max = views()
        .flat_map(|v| v.lift.iter().flatten())
        .map(|x| x.abs().max_element())
        .fold(0.0, f32::max);
    let lift_step = step_for(lift_max, LIFT_STEP);
    let pixel_max = views()
        .flat_map(|v| v.detection.iter().flat_map(|d| &d.0))
        .map(|x| x.abs().max_element())
        .fold(0.0, f32::max);
    let pixel_step = step_for(pixel_max, PIXEL_STEP);

    // each entry's previous entry of the same person; each view's previous view of the same
    // person by the same camera: what its codes are stored as differences from
    let mut last = BTreeMap::new();
    let prev_entry: Vec<Option<usize>> =
        q.entries.iter().enumerate().map(|(i, e)| last.insert(e.person, i)).collect();
    let mut last = BTreeMap::new();
    let prev_view: Vec<Option<usize>> = q
        .entries
        .iter()
        .flat_map(|e| e.views.iter().map(move |v| (e.person, v.camera)))
        .enumerate()
        .map(|(i, key)| last.insert(key, i))
        .collect();

    let mut b = Block::default();
    b.u32s("frame_number", &numbers);
    let mut start = Vec::with_capacity(numbers.len() + 1);
    for (i, e) in q.entries.iter().enumerate() {
        if i == 0 || e.frame != q.entries[i - 1].frame {
            start.push(i as u32);
        }
    }
    start.push(q.entries.len() as u32);
    b.u32s("frame_start", &start);
    b.u32s("person", &q.entries.iter().map(|e| e.person).collect::<Vec<_>>());
    let mut roots = Vec::with_capacity(3 * q.entries.len());
    for e in &q.entries {
        match e.root {
            Some(r) => roots.extend((r - origin).to_array().map(|x| quantise(x, world_step))),
            None => roots.extend([MISSING; 3]),
        }
    }
    b.i16s("root", &roots, 3, Some(&prev_entry));
    let mut layers = Vec::new();
    for (name, get) in [
        ("fused", (|e| e.fused.as_ref()) as fn(&crate::view::scene::Entry) -> Option<&Pose3d>),
        ("triangulated", |e| e.triangulated.as_ref()),
        ("truth", |e| e.truth.as_ref()),
    ] {
        if !q.entries.iter().any(|e| get(e).is_some()) {
            continue;
        }
        let mut codes = Vec::with_capacity(q.entries.len() * j * 3);
        for e in &q.entries {
            pose_codes(get(e), j, origin, world_step, &mut codes);
        }
        b.i16s(name, &codes, 3 * j, Some(&prev_entry));
        layers.push(name);
    }
    let (tri_err, tri_worst): (Vec<u16>, Vec<u8>) =
        q.entries.iter().map(|e| error_code(e.triangulated_error)).unzip();
    b.u16s("tri_err", &tri_err);
    b.u8s("tri_worst", &tri_worst);

    let mut vstart = vec![0u32];
    for e in &q.entries {
        vstart.push(vstart.last().expect("started") + e.views.len() as u32);
    }
    b.u32s("view_start", &vstart);
    b.u16s("view_camera", &views().map(|v| v.camera as u16).collect::<Vec<_>>());
    let lifts = views().any(|v| v.lift.is_some());
    if lifts {
        let mut codes = Vec::new();
        for v in views() {
            match &v.lift {
                Some(l) => codes
                    .extend(l.iter().flat_map(|x| x.to_array().map(|c| quantise(c, lift_step)))),
                None => codes.extend(std::iter::repeat_n(MISSING, 3 * j)),
            }
        }
        b.i16s("lift", &codes, 3 * j, Some(&prev_view));
    }
    let detections = views().any(|v| v.detection.is_some());
    if detections {
        let (mut px, mut conf) = (Vec::new(), Vec::new());
        for v in views() {
            match &v.detection {
                Some((p, c)) => {
                    for (x, &w) in p.iter().zip(c) {
                        px.extend(if w > 0.0 { pixel_codes(*x, pixel_step) } else { [MISSING; 2] });
                        conf.push(if w > 0.0 { 1 + (w.min(1.0) * 14.0).round() as u8 } else { 0 });
                    }
                }
                None => {
                    px.extend(std::iter::repeat_n(MISSING, 2 * j));
                    conf.extend(std::iter::repeat_n(0, j));
                }
            }
        }
        b.i16s("pixels", &px, 2 * j, Some(&prev_view));
        b.u8s("confidence", &conf);
    }
    let (err, worst): (Vec<u16>, Vec<u8>) = views().map(|v| error_code(v.error)).unzip();
    let errors = views().any(|v| v.error.is_some());
    b.u16s("err", &err);
    b.u8s("worst", &worst);

    let up = q.up.as_ref();
    json!({
        "name": q.name,
        "fps": q.fps.fps,
        "fps_from": q.fps.from,
        "up": up.map(|(u, _)| u.to_array()),
        "up_from": up.map(|(_, w)| w.clone()),
        "floor": up.and_then(|(u, _)| floor_height(q, *u)),
        "cameras": q.cameras.iter().map(|c| json!({
            "name": c.camera.name,
            "k": c.camera.k_rows(),
            "r": c.camera.r_rows(),
            "t": c.camera.t.to_array(),
            "size": c.camera.resolution,
            "calibrated": c.calibrated,
        })).collect::<Vec<_>>(),
        "frames": numbers.len(),
        "entries": q.entries.len(),
        "views": vstart.last(),
        "people": people(q, &numbers),
        "layers": layers,
        "lifts": lifts,
        "detections": detections,
        "errors": errors,
        "world": { "origin": origin.to_array(), "step": world_step },
        "lift_step": lift_step,
        "pixel_step": pixel_step,
        "arrays": b.arrays,
        "bytes": b.bytes.len(),
        "data": base64(&gzip(&b.bytes)),
    })
}

fn pixel_codes(x: Vec2, step: f32) -> [i16; 2] {
    [quantise(x.x, step), quantise(x.y, step)]
}

/// gzip at the default level.
fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut z = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    z.write_all(bytes).expect("writing to memory");
    z.finish().expect("writing to memory")
}

/// Standard base64 with padding (RFC 4648), what the page's `atob` reads.
pub fn base64(bytes: &[u8]) -> String {
    const ABC: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let n = (c[0] as u32) << 16
            | (*c.get(1).unwrap_or(&0) as u32) << 8
            | *c.get(2).unwrap_or(&0) as u32;
        for (i, shift) in [18, 12, 6, 0].into_iter().enumerate() {
            s.push(if i <= c.len() { ABC[(n >> shift & 63) as usize] as char } else { '=' });
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_rfc4648_examples() {
        for (plain, coded) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(plain.as_bytes()), coded, "{plain}");
        }
    }

    #[test]
    fn quantising_keeps_a_millimetre_up_to_sixteen_metres() {
        let step = step_for(3000.0, WORLD_STEP);
        assert_eq!(step, 1.0);
        assert!(step_for(32_000.0, WORLD_STEP) > 1.9, "a larger space: a coarser step");
        for x in [-2999.9f32, -0.04, 0.0, 1234.56, 2999.99] {
            assert!((quantise(x, step) as f32 * step - x).abs() <= step / 2.0 + 1e-4, "{x}");
        }
        assert_ne!(quantise(-1e9, step), MISSING, "clamped, never the missing code");
    }
}
