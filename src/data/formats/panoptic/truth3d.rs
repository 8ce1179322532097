//! Panoptic 3D files: reading the ground truth (`hdPose3d_stage1_coco19/body3DScene_%08d.json`,
//! `hdHand3d/handRecon3D_hd%08d.json`) and writing triangulated poses in the same format.
//!
//! Bodies are Panoptic coco19 (19 x (x, y, z, confidence), cm) and come out in COCO-18 order
//! (BodyCenter dropped), mm; a joint with confidence <= 0.1 or at (0, 0, 0) is missing. Hands are
//! 21 OpenPose-order landmarks (63 numbers, cm); an all-zero landmark is missing.

use glam::Vec3;
use serde::Deserialize;
use std::path::Path;

use crate::data::formats::json::json_error;
use crate::data::frame::Pose3d;
use crate::error::{Error, Result};
use crate::skeleton::{
    coco19_to_coco18, BODY_JOINTS, HAND_JOINTS, LEFT_HAND_OFFSET, RIGHT_HAND_OFFSET,
};

/// Panoptic stores centimetres; mvlift works in millimetres.
pub const CM_TO_MM: f32 = 10.0;
/// A Panoptic 3D joint with confidence at or below this is missing.
pub const MIN_CONFIDENCE_3D: f64 = 0.1;

/// One Panoptic 3D body in COCO-18 order, world mm.
#[derive(Debug, Clone, PartialEq)]
pub struct Body3d {
    pub id: Option<i64>,
    /// (BODY_JOINTS) joints and weights (1 present, 0 missing).
    pub pose: Pose3d,
}

/// One Panoptic 3D hand reconstruction, world mm.
#[derive(Debug, Clone, PartialEq)]
pub struct Hands3d {
    pub id: Option<i64>,
    /// (21) each, OpenPose hand order.
    pub left: Option<Pose3d>,
    pub right: Option<Pose3d>,
}

#[derive(Deserialize)]
struct RawBodies {
    bodies: Vec<RawBody>,
}

#[derive(Deserialize)]
struct RawBody {
    #[serde(default)]
    id: Option<i64>,
    joints19: Vec<f64>,
}

/// Reads `body3DScene_%08d.json`: every body, mapped from coco19 to COCO-18, mm.
pub fn read_bodies(path: &Path) -> Result<Vec<Body3d>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let raw: RawBodies =
        serde_json::from_str(&text).map_err(|e| json_error(path, &text, &e, "bodies"))?;
    let map = coco19_to_coco18();
    raw.bodies
        .iter()
        .enumerate()
        .map(|(bi, b)| {
            let field = format!("bodies[{bi}].joints19");
            if b.joints19.len() != 76 {
                return Err(Error::data(
                    path,
                    &field,
                    format!(
                        "{} numbers; expected 76 (19 joints x (x, y, z, confidence))",
                        b.joints19.len()
                    ),
                ));
            }
            if let Some(i) = b.joints19.iter().position(|v| !v.is_finite()) {
                return Err(Error::data(
                    path,
                    &field,
                    format!("value at position {i} is not finite"),
                ));
            }
            let mut pose = Pose3d::missing(BODY_JOINTS);
            for (k, &src) in map.iter().enumerate() {
                let q = &b.joints19[4 * src..4 * src + 4];
                let zero = q[0] == 0.0 && q[1] == 0.0 && q[2] == 0.0;
                if q[3] > MIN_CONFIDENCE_3D && !zero {
                    pose.joints[k] = Vec3::new(q[0] as f32, q[1] as f32, q[2] as f32) * CM_TO_MM;
                    pose.weight[k] = 1.0;
                }
            }
            Ok(Body3d { id: b.id, pose })
        })
        .collect()
}

#[derive(Deserialize)]
struct RawHands {
    people: Vec<RawHandPerson>,
}

#[derive(Deserialize)]
struct RawHandPerson {
    #[serde(default)]
    id: Option<i64>,
    #[serde(default)]
    left_hand: Option<RawHand>,
    #[serde(default)]
    right_hand: Option<RawHand>,
}

#[derive(Deserialize)]
struct RawHand {
    landmarks: Vec<f64>,
}

/// Reads `handRecon3D_hd%08d.json`: per person, the hands present, mm. An all-zero landmark is
/// missing.
pub fn read_hands(path: &Path) -> Result<Vec<Hands3d>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let raw: RawHands =
        serde_json::from_str(&text).map_err(|e| json_error(path, &text, &e, "people"))?;
    raw.people
        .iter()
        .enumerate()
        .map(|(pi, p)| {
            let hand = |h: &Option<RawHand>, side: &str| -> Result<Option<Pose3d>> {
                let Some(h) = h else { return Ok(None) };
                let field = format!("people[{pi}].{side}.landmarks");
                if h.landmarks.len() != 3 * HAND_JOINTS {
                    return Err(Error::data(
                        path,
                        &field,
                        format!("{} numbers; expected 63 (21 x 3)", h.landmarks.len()),
                    ));
                }
                if h.landmarks.iter().any(|v| !v.is_finite()) {
                    return Err(Error::data(path, &field, "non-finite value"));
                }
                let mut pose = Pose3d::missing(HAND_JOINTS);
                for (k, q) in h.landmarks.chunks_exact(3).enumerate() {
                    if q.iter().any(|&v| v != 0.0) {
                        pose.joints[k] =
                            Vec3::new(q[0] as f32, q[1] as f32, q[2] as f32) * CM_TO_MM;
                        pose.weight[k] = 1.0;
                    }
                }
                Ok(Some(pose))
            };
            Ok(Hands3d {
                id: p.id,
                left: hand(&p.left_hand, "left_hand")?,
                right: hand(&p.right_hand, "right_hand")?,
            })
        })
        .collect()
}

/// Writes one body as Panoptic `body3DScene_%08d.json` (`id` 0): [`write_bodies3d`] of one.
pub fn write_body3d(path: &Path, pose: &Pose3d) -> Result<()> {
    write_bodies3d(path, &[(0, pose)])
}

/// Writes the bodies of one frame as Panoptic `body3DScene_%08d.json` (coco19 order, cm), each
/// with its `id`: a drop-in replacement for the dataset's 3D truth. Each pose is COCO-18 first
/// (18 or 60 joints, world mm). BodyCenter, which COCO-18 lacks, is the midpoint of the hips when
/// both are present. A missing joint is written `0, 0, 0, -1`; a present one has its weight as
/// confidence (for a triangulated pose, the triangulation's own confidence), so that, as in
/// Panoptic's files, a weight of 0.1 or less reads back as missing ([`MIN_CONFIDENCE_3D`]).
pub fn write_bodies3d(path: &Path, bodies: &[(i64, &Pose3d)]) -> Result<()> {
    let map = coco19_to_coco18();
    let mut out = Vec::with_capacity(bodies.len());
    for &(id, pose) in bodies {
        if pose.len() < BODY_JOINTS {
            return Err(Error::shape("body pose", &[BODY_JOINTS], &[pose.len()]));
        }
        let mut joints19 = vec![0.0f64; 76];
        for q in 0..19 {
            joints19[4 * q + 3] = -1.0;
        }
        let mut put = |q: usize, x: Vec3, w: f32| {
            let c = x / CM_TO_MM;
            joints19[4 * q..4 * q + 4].copy_from_slice(&[
                c.x as f64,
                c.y as f64,
                c.z as f64,
                w.min(1.0) as f64,
            ]);
        };
        for (k, &q) in map.iter().enumerate() {
            if pose.has(k) {
                put(q, pose.joints[k], pose.weight[k]);
            }
        }
        let (lhip, rhip) = (11, 8); // COCO-18
        if pose.has(lhip) && pose.has(rhip) {
            put(
                2,
                (pose.joints[lhip] + pose.joints[rhip]) * 0.5,
                pose.weight[lhip].min(pose.weight[rhip]),
            );
        }
        out.push(serde_json::json!({"id": id, "joints19": joints19}));
    }
    let json = serde_json::json!({
        "version": 0.7,
        "univTime": -1.0,
        "fpsType": "hd_29_97",
        "source": "mvlift triangulate",
        "bodies": out,
    });
    write_json(path, &json)
}

/// Writes the hands of a 60-joint pose as Panoptic `handRecon3D_hd%08d.json` (`id` 0):
/// [`write_people_hands3d`] of one.
pub fn write_hands3d(path: &Path, pose: &Pose3d) -> Result<()> {
    write_people_hands3d(path, &[(0, pose)])
}

/// Writes the hands of one frame's 60-joint poses as Panoptic `handRecon3D_hd%08d.json` (cm),
/// each person with its `id`; a hand with no joint present is left out, a missing landmark is
/// written `0, 0, 0`. Each hand's `averageScore` (21) holds the weights (the triangulation's
/// confidences; 0 where missing), as Panoptic's hand files carry a score per landmark.
pub fn write_people_hands3d(path: &Path, people: &[(i64, &Pose3d)]) -> Result<()> {
    let mut out = Vec::with_capacity(people.len());
    for &(id, pose) in people {
        if pose.len() != BODY_JOINTS + 2 * HAND_JOINTS {
            return Err(Error::shape(
                "body-and-hands pose",
                &[BODY_JOINTS + 2 * HAND_JOINTS],
                &[pose.len()],
            ));
        }
        let mut person = serde_json::Map::new();
        person.insert("id".into(), id.into());
        for (offset, key) in [(LEFT_HAND_OFFSET, "left_hand"), (RIGHT_HAND_OFFSET, "right_hand")] {
            if !(offset..offset + HAND_JOINTS).any(|k| pose.has(k)) {
                continue;
            }
            let landmarks: Vec<f64> = (offset..offset + HAND_JOINTS)
                .flat_map(|k| {
                    let c = if pose.has(k) { pose.joints[k] / CM_TO_MM } else { Vec3::ZERO };
                    [c.x as f64, c.y as f64, c.z as f64]
                })
                .collect();
            let scores: Vec<f64> = (offset..offset + HAND_JOINTS)
                .map(|k| if pose.has(k) { pose.weight[k].min(1.0) as f64 } else { 0.0 })
                .collect();
            person.insert(
                key.into(),
                serde_json::json!({ "landmarks": landmarks, "averageScore": scores }),
            );
        }
        out.push(serde_json::Value::Object(person));
    }
    write_json(path, &serde_json::json!({"version": 0.5, "people": out}))
}

fn write_json(path: &Path, v: &serde_json::Value) -> Result<()> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    let text = serde_json::to_string(v).map_err(|e| Error::data(path, "<json>", e.to_string()))?;
    crate::files::faults::check(path)
        .and_then(|_| std::fs::write(path, text))
        .map_err(|e| Error::io(path, e))
}
