//! Panoptic 3D files: reading the ground truth (`hdPose3d_stage1_coco19/body3DScene_%08d.json`,
//! `hdHand3d/handRecon3D_hd%08d.json`) and writing them: the synthetic truth and triangulated
//! poses, through one writer per file ([`bodies3d_text`], [`hands3d_text`]).
//!
//! Bodies are Panoptic coco19 (19 x (x, y, z, confidence), cm) and come out in COCO-18 order
//! (BodyCenter dropped), mm; a joint with confidence <= 0.1 or at (0, 0, 0) is missing. Hands are
//! 21 OpenPose-order landmarks (63 numbers, cm); an all-zero landmark is missing.

use glam::Vec3;
use serde::{Deserialize, Serialize};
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

/// What a `body3DScene` file says besides its bodies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SceneHeader<'a> {
    /// Panoptic's capture clock, s (-1 where there is none).
    pub univ_time: f64,
    /// `hd_29_97` for Panoptic's HD cameras ([`fps_type`]).
    pub fps_type: &'a str,
    /// Who wrote the file (`mvlift triangulate`); left out when `None`.
    pub source: Option<&'a str>,
}

/// One body of a `body3DScene` file as written: coco19 order, 19 x (x, y, z, confidence), cm.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Coco19Body {
    pub id: i64,
    pub joints19: Vec<f64>,
}

#[derive(Serialize)]
struct SceneOut<'a> {
    version: f64,
    #[serde(rename = "univTime")]
    univ_time: f64,
    #[serde(rename = "fpsType")]
    fps_type: &'a str,
    #[serde(skip_serializing_if = "Option::is_none")]
    source: Option<&'a str>,
    bodies: &'a [Coco19Body],
}

/// The text of a `body3DScene_%08d.json` holding `bodies` (Panoptic's version 0.7): the one
/// writer of the format, for `mvlift synth`'s truth and `mvlift triangulate`'s output.
pub fn bodies3d_text(header: &SceneHeader, bodies: &[Coco19Body]) -> String {
    let out = SceneOut {
        version: 0.7,
        univ_time: header.univ_time,
        fps_type: header.fps_type,
        source: header.source,
        bodies,
    };
    serde_json::to_string(&out).expect("numbers and strings serialise") + "\n"
}

/// Panoptic's `fpsType` for a frame rate (`hd_29_97` for its HD cameras).
pub fn fps_type(fps: f32) -> String {
    if (fps - 29.97).abs() < 0.01 {
        "hd_29_97".into()
    } else {
        format!(
            "hd_{}",
            format!("{fps:.2}").trim_end_matches('0').trim_end_matches('.').replace('.', "_")
        )
    }
}

/// The header `mvlift triangulate` writes: no capture clock, Panoptic's HD rate.
const TRIANGULATED: SceneHeader<'static> =
    SceneHeader { univ_time: -1.0, fps_type: "hd_29_97", source: Some("mvlift triangulate") };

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
        out.push(Coco19Body { id, joints19 });
    }
    write_text(path, &bodies3d_text(&TRIANGULATED, &out))
}

/// One hand of a `handRecon3D` file as written: 21 x (x, y, z), cm, OpenPose's hand order.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HandOut {
    pub landmarks: Vec<f64>,
    /// A score per landmark (Panoptic's files carry one); left out when `None`.
    #[serde(rename = "averageScore", skip_serializing_if = "Option::is_none")]
    pub average_score: Option<Vec<f64>>,
}

/// One person of a `handRecon3D` file as written; a hand that is `None` is left out.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HandsPersonOut {
    pub id: i64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub left_hand: Option<HandOut>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub right_hand: Option<HandOut>,
}

#[derive(Serialize)]
struct HandsOut<'a> {
    version: f64,
    people: &'a [HandsPersonOut],
}

/// The text of a `handRecon3D_hd%08d.json` holding `people` (Panoptic's version 0.5): the one
/// writer of the format.
pub fn hands3d_text(people: &[HandsPersonOut]) -> String {
    serde_json::to_string(&HandsOut { version: 0.5, people }).expect("numbers serialise") + "\n"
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
        let hand = |offset: usize| {
            let joints = offset..offset + HAND_JOINTS;
            joints.clone().any(|k| pose.has(k)).then(|| HandOut {
                landmarks: joints
                    .clone()
                    .flat_map(|k| {
                        let c = if pose.has(k) { pose.joints[k] / CM_TO_MM } else { Vec3::ZERO };
                        [c.x as f64, c.y as f64, c.z as f64]
                    })
                    .collect(),
                average_score: Some(
                    joints
                        .map(|k| if pose.has(k) { pose.weight[k].min(1.0) as f64 } else { 0.0 })
                        .collect(),
                ),
            })
        };
        out.push(HandsPersonOut {
            id,
            left_hand: hand(LEFT_HAND_OFFSET),
            right_hand: hand(RIGHT_HAND_OFFSET),
        });
    }
    write_text(path, &hands3d_text(&out))
}

fn write_text(path: &Path, text: &str) -> Result<()> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    crate::files::faults::check(path)
        .and_then(|_| std::fs::write(path, text))
        .map_err(|e| Error::io(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fps_types_read_like_panoptic() {
        assert_eq!(fps_type(29.97), "hd_29_97");
        assert_eq!(fps_type(60.0), "hd_60");
        assert_eq!(fps_type(25.5), "hd_25_5");
    }
}
