//! Motion capture clips (`data/mocap/*.json`, see its README): reading, playback at any
//! time and speed, and retargeting onto a subject's bones.
//!
//! A clip holds 21 joint positions per frame in metres (Y up) and the head orientation. Playback
//! interpolates positions linearly and the head with slerp, at the clip's own frame times `t`
//! (frame rates differ between clips and `roll` has a dropped frame). A `wrap` clip loops: its
//! last frame is the first pose of the next cycle, so one cycle is the rigid motion taking frame 0
//! to the last frame, and cycle `k` is that motion applied `k` times.

use std::path::{Path, PathBuf};

use glam::{Quat, Vec3};
use serde::Deserialize;

use crate::data::synth::body::subjects::Subject;
use crate::data::synth::body::tree::{j, BodyPose, NAMES, N_JOINTS, PARENTS};
use crate::error::{Error, Result};

/// One clip, converted to millimetres.
///
/// # Shapes
/// - `t`:      (N,) seconds, non-decreasing, `t[0] = 0`
/// - `frames`: (N,) poses, stage frame, mm
#[derive(Debug, Clone)]
pub struct Clip {
    pub name: String,
    pub looped: bool,
    pub t: Vec<f32>,
    pub frames: Vec<BodyPose>,
    /// For a looped clip, the rigid motion from frame 0 to the last frame: a turn about +y
    /// through the origin, then a horizontal shift.
    cycle: Option<(Quat, Vec3)>,
}

#[derive(Deserialize)]
struct RawClip {
    units: String,
    up: String,
    #[serde(rename = "loop")]
    looping: String,
    t: Vec<f64>,
    joints: Vec<String>,
    parents: Vec<i64>,
    frames: Vec<Vec<[f64; 3]>>,
    head_quat: Vec<[f64; 4]>,
}

impl Clip {
    /// Reads and validates one clip file.
    pub fn load(path: &Path) -> Result<Clip> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let raw: RawClip = serde_json::from_str(&text)
            .map_err(|e| Error::data(path, "(json)", format!("not a mocap clip: {e}")))?;
        let bad = |field: &str, msg: String| Error::data(path, field, msg);
        if raw.units != "m" {
            return Err(bad("units", format!("expected \"m\", found {:?}", raw.units)));
        }
        if raw.up != "+y" {
            return Err(bad("up", format!("expected \"+y\", found {:?}", raw.up)));
        }
        let looped = match raw.looping.as_str() {
            "wrap" => true,
            "none" => false,
            other => {
                return Err(bad("loop", format!("expected \"wrap\" or \"none\", found {other:?}")))
            }
        };
        if raw.joints.len() != N_JOINTS || raw.joints.iter().zip(NAMES.iter()).any(|(a, b)| a != b)
        {
            return Err(bad(
                "joints",
                format!("expected the 21 names {NAMES:?}, found {:?}", raw.joints),
            ));
        }
        if raw.parents.iter().map(|&p| p as i32).ne(PARENTS.iter().copied()) {
            return Err(bad("parents", format!("expected {PARENTS:?}, found {:?}", raw.parents)));
        }
        let n = raw.frames.len();
        if n < 2 {
            return Err(bad("frames", format!("need at least 2 frames, found {n}")));
        }
        if raw.t.len() != n || raw.head_quat.len() != n {
            return Err(bad(
                "t/head_quat",
                format!(
                    "{} frames but {} times and {} head quaternions",
                    n,
                    raw.t.len(),
                    raw.head_quat.len()
                ),
            ));
        }
        if raw.t[0].abs() > 1e-9
            || raw.t.windows(2).any(|w| w[1].partial_cmp(&w[0]).is_none_or(|o| o.is_lt()))
            || !raw.t[n - 1].is_finite()
        {
            return Err(bad("t", "times must start at 0, be finite and never decrease".into()));
        }
        if raw.t[n - 1] <= 0.0 {
            return Err(bad("t", "the clip has zero duration".into()));
        }
        let mut frames = Vec::with_capacity(n);
        for (f, (joints, q)) in raw.frames.iter().zip(raw.head_quat.iter()).enumerate() {
            if joints.len() != N_JOINTS {
                return Err(bad(
                    &format!("frames[{f}]"),
                    format!("expected 21 joints, found {}", joints.len()),
                ));
            }
            let mut pose = [Vec3::ZERO; N_JOINTS];
            for (i, p) in joints.iter().enumerate() {
                if !p.iter().all(|v| v.is_finite()) {
                    return Err(bad(
                        &format!("frames[{f}][{i}]"),
                        format!("non-finite coordinate {p:?}"),
                    ));
                }
                pose[i] = Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32) * 1000.0;
            }
            // file order is w, x, y, z; several clips hold non-unit quaternions (README item 5)
            let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
            if !norm.is_finite() || norm < 1e-3 {
                return Err(bad(&format!("head_quat[{f}]"), format!("not a rotation: {q:?}")));
            }
            let head =
                Quat::from_xyzw(q[1] as f32, q[2] as f32, q[3] as f32, q[0] as f32).normalize();
            frames.push(BodyPose { joints: pose, head });
        }
        let t: Vec<f32> = raw.t.iter().map(|&v| v as f32).collect();
        let name = path.file_stem().and_then(|s| s.to_str()).unwrap_or("clip").to_string();
        let cycle = looped.then(|| cycle_motion(&frames[0], &frames[n - 1]));
        Ok(Clip { name, looped, t, frames, cycle })
    }

    /// Duration of one pass, seconds (the time of the last frame).
    pub fn duration(&self) -> f32 {
        *self.t.last().expect("a clip has at least 2 frames")
    }

    /// The pose at `time` seconds. A looped clip repeats with its cycle motion; a clip that does
    /// not loop holds its last pose after its end.
    pub fn sample(&self, time: f32) -> BodyPose {
        let period = self.duration();
        let (k, tau) = match self.cycle {
            Some(_) => {
                let k = (time / period).floor().max(0.0);
                (k as u32, (time - k * period).clamp(0.0, period))
            }
            None => (0, time.clamp(0.0, period)),
        };
        let mut pose = self.sample_within(tau);
        if let Some((rot, shift)) = self.cycle {
            for _ in 0..k {
                pose = pose.transformed(rot, shift);
            }
        }
        pose
    }

    /// Linear interpolation of positions (slerp of the head) at `tau` in `[0, duration]`.
    fn sample_within(&self, tau: f32) -> BodyPose {
        let i = match self.t.partition_point(|&t| t <= tau) {
            0 => 0,
            p => (p - 1).min(self.t.len() - 2),
        };
        let (t0, t1) = (self.t[i], self.t[i + 1]);
        let a = if t1 > t0 { ((tau - t0) / (t1 - t0)).clamp(0.0, 1.0) } else { 0.0 };
        let (p0, p1) = (&self.frames[i], &self.frames[i + 1]);
        let mut joints = [Vec3::ZERO; N_JOINTS];
        for (k, out) in joints.iter_mut().enumerate() {
            *out = p0.joints[k].lerp(p1.joints[k], a);
        }
        BodyPose { joints, head: p0.head.slerp(p1.head, a).normalize() }
    }
}

/// The rigid motion (turn about +y, then horizontal shift) that best takes pose `a` to pose `b`:
/// a least-squares (Procrustes) fit over all joints on the floor plane. The clips' last frame is
/// only roughly a moved copy of the first (residuals of 2 to 27 cm), so a fit over the whole body
/// keeps the seam smaller than one taken from the hips alone.
fn cycle_motion(a: &BodyPose, b: &BodyPose) -> (Quat, Vec3) {
    let n = N_JOINTS as f32;
    let ca = a.joints.iter().copied().sum::<Vec3>() / n;
    let cb = b.joints.iter().copied().sum::<Vec3>() / n;
    let (mut sxx, mut sxz) = (0.0f32, 0.0f32);
    for (p, q) in a.joints.iter().zip(b.joints.iter()) {
        let (p, q) = (*p - ca, *q - cb);
        sxx += p.x * q.x + p.z * q.z;
        sxz += p.z * q.x - p.x * q.z;
    }
    // R_y(psi) maps (x, z) to (x cos + z sin, -x sin + z cos)
    let rot = Quat::from_rotation_y(sxz.atan2(sxx));
    let mut shift = cb - rot * ca;
    shift.y = 0.0;
    (rot, shift)
}

/// Every `*.json` clip in `dir`, sorted by file name (so the library, and hence every dataset,
/// does not depend on directory order).
pub fn load_library(dir: &Path) -> Result<Vec<Clip>> {
    let entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
    let mut paths: Vec<PathBuf> = Vec::new();
    for entry in entries {
        let path = entry.map_err(|e| Error::io(dir, e))?.path();
        if path.extension().and_then(|e| e.to_str()) == Some("json") {
            crate::data::formats::frame_files::require_regular(&path)?;
            paths.push(path);
        }
    }
    paths.sort();
    if paths.is_empty() {
        return Err(Error::data(dir, "(directory)", "no mocap clips (*.json) found"));
    }
    paths.iter().map(|p| Clip::load(p)).collect()
}

/// Retargets a clip pose onto `subject`: the root path is scaled by the ratio of leg lengths
/// (so the stride fits the new legs), then the tree is walked parents-first, keeping each bone's
/// direction from the clip and setting its length to the subject's:
///
/// `p'[i] = p'[parent(i)] + L_i * (p[i] - p[parent(i)]) / |p[i] - p[parent(i)]|`
///
/// so the retargeted bones equal the subject's exactly (the clips' 0.1 mm rounding is gone).
pub fn retarget(pose: &BodyPose, subject: &Subject, clip_leg_length: f32) -> BodyPose {
    let mut out = *pose;
    out.joints[j::PELVIS] = pose.joints[j::PELVIS] * (subject.leg_length() / clip_leg_length);
    for i in 1..N_JOINTS {
        let p = PARENTS[i] as usize;
        let dir = (pose.joints[i] - pose.joints[p]).normalize_or(Vec3::Y);
        out.joints[i] = out.joints[p] + dir * subject.bones[i];
    }
    out
}

/// Leg length of the clips' own skeleton, mm, measured like [`Subject::leg_length`].
pub fn clip_leg_length() -> f32 {
    let rest = crate::data::synth::body::tree::rest_bones_mm();
    rest[j::R_KNEE] + rest[j::R_ANKLE] + 50.0
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mocap_dir() -> PathBuf {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("data/mocap")
    }

    #[test]
    fn walk_clip_loads_and_loops_forward() {
        let clip = Clip::load(&mocap_dir().join("walk.json")).unwrap();
        assert!(clip.looped);
        assert_eq!(clip.frames.len(), 39);
        let d = clip.duration();
        // one cycle later the pelvis has moved ~1.24 m forward (README), and keeps going
        let p0 = clip.sample(0.0).joints[j::PELVIS];
        let p1 = clip.sample(d).joints[j::PELVIS];
        let p2 = clip.sample(2.0 * d + 0.01).joints[j::PELVIS];
        assert!(((p1 - p0).x - 1240.0).abs() < 30.0, "cycle shift {:?}", p1 - p0);
        assert!((p2 - p0).length() > 2300.0);
        // no jump of a whole cycle at the seam: what is left is the clip's own mismatch between
        // its last and first frames (up to 7 cm over the body in walk, fitted rigidly)
        let a = clip.sample(d - 1e-3).joints[j::R_ANKLE];
        let b = clip.sample(d + 1e-3).joints[j::R_ANKLE];
        assert!((a - b).length() < 80.0, "seam jump {}", (a - b).length());
    }

    #[test]
    fn bad_clip_names_the_field() {
        let dir = std::env::temp_dir().join(format!("mvlift_badclip_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("bad.json");
        std::fs::write(&path, r#"{"units":"cm","up":"+y","loop":"wrap","t":[0,1],"joints":[],"parents":[],"frames":[],"head_quat":[]}"#).unwrap();
        let err = Clip::load(&path).unwrap_err().to_string();
        assert!(err.contains("bad.json") && err.contains("units"), "{err}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
