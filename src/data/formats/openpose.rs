//! OpenPose JSON output: one folder per camera, one file per frame.
//!
//! Layout: `openpose/hd_<panel>_<node>/<anything>_%012d_keypoints.json`, each holding
//! `{"people": [{"pose_keypoints_2d": [x, y, c, ...], "hand_left_keypoints_2d": [...],
//! "hand_right_keypoints_2d": [...]}]}` in raw (distorted) image pixels. The body is any set of
//! [`crate::keypoint_sets`] (COCO-18, BODY_25, BODY_25B, COCO-17, HALPE-26, COCO-WholeBody-133),
//! told apart by the length or said by the user; each hand is 63 numbers or absent/empty
//! (COCO-WholeBody holds its hands in the body array). A keypoint at (0, 0, 0) is missing.
//!
//! [`parse_keypoints`] maps each person to the run's skeleton (COCO-18 body, then the hands) and
//! removes lens distortion with the camera, so what comes out is pinhole pixels.

use glam::Vec2;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::camera::Camera;
use crate::data::formats::pose2sim::markers::Extra;
use crate::error::{Error, Result};
use crate::keypoint_sets::{BodySource, KeypointSet, SetRule};
use crate::skeleton::{SkeletonKind, HAND_JOINTS, LEFT_HAND_OFFSET, RIGHT_HAND_OFFSET};

/// One detected person in the run's joint order, undistorted.
#[derive(Debug, Clone, PartialEq)]
pub struct PersonKeypoints {
    /// Undistorted pixels, (J); (0, 0) where missing.
    pub joints: Vec<Vec2>,
    /// Confidence clamped to (0, 1], 0 where missing, (J).
    pub vis: Vec<f32>,
}

impl PersonKeypoints {
    pub fn visible(&self) -> usize {
        self.vis.iter().filter(|&&v| v > 0.0).count()
    }
}

/// What reading a file changed or left out, counted so that nothing is dropped without a word.
/// Keypoints read as missing although the detector reported them (a confidence above 0): one
/// coordinate exactly 0 (OpenPose clamps a keypoint it places off the image to the edge, with a
/// confidence that looks normal), or a position outside the calibrated image. People left out for
/// an empty `pose_keypoints_2d` (a detector run for hands only). Confidences above 1 read as 1:
/// OpenPose's are in [0, 1], but pose2sim writes RTMPose's raw SimCC scores, which can exceed 1,
/// so they are clamped and counted rather than refused.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct DroppedKeypoints {
    pub edge_clamped: usize,
    pub outside_image: usize,
    #[serde(default)]
    pub people_without_body: usize,
    #[serde(default)]
    pub confidence_above_one: usize,
    /// Keypoints with a confidence below 0 (no detector writes one: a broken file or converter),
    /// read as missing.
    #[serde(default)]
    pub negative_confidence: usize,
}

impl DroppedKeypoints {
    pub fn add(&mut self, o: DroppedKeypoints) {
        self.edge_clamped += o.edge_clamped;
        self.outside_image += o.outside_image;
        self.people_without_body += o.people_without_body;
        self.confidence_above_one += o.confidence_above_one;
        self.negative_confidence += o.negative_confidence;
    }

    /// Keypoints read as missing (edge-clamped or outside the image).
    pub fn total(&self) -> usize {
        self.edge_clamped + self.outside_image
    }

    /// One line on the people left out and the confidences clamped over `counts` (per camera),
    /// when there were any.
    pub fn oddities<'a>(counts: impl IntoIterator<Item = &'a DroppedKeypoints>) -> Option<String> {
        let mut sum = DroppedKeypoints::default();
        counts.into_iter().for_each(|d| sum.add(*d));
        let mut parts = Vec::new();
        if sum.people_without_body > 0 {
            parts.push(format!(
                "{} people without body keypoints (empty pose_keypoints_2d) left out",
                sum.people_without_body
            ));
        }
        if sum.confidence_above_one > 0 {
            parts.push(format!(
                "{} keypoint confidences above 1 read as 1",
                sum.confidence_above_one
            ));
        }
        if sum.negative_confidence > 0 {
            parts.push(format!(
                "{} keypoints with a negative confidence (no detector writes one: check the files' converter) read as missing",
                sum.negative_confidence
            ));
        }
        (!parts.is_empty()).then(|| parts.join("; "))
    }
}

#[derive(Deserialize)]
struct RawFile {
    people: Vec<RawPerson>,
}

#[derive(Deserialize)]
struct RawPerson {
    /// Required: OpenPose writes it for every person (empty when it found no body).
    pose_keypoints_2d: Option<Vec<f64>>,
    #[serde(default)]
    hand_left_keypoints_2d: Option<Vec<f64>>,
    #[serde(default)]
    hand_right_keypoints_2d: Option<Vec<f64>>,
}

/// One person of a keypoints file as written: flat `[x, y, c, ...]` lists in raw image pixels,
/// a missing keypoint `0, 0, 0`; a hand list may be empty.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PersonOut {
    pub pose_keypoints_2d: Vec<f64>,
    pub hand_left_keypoints_2d: Vec<f64>,
    pub hand_right_keypoints_2d: Vec<f64>,
}

/// A person as OpenPose 1.3 writes it: the lists it fills and the ones it leaves empty.
#[derive(Serialize)]
struct RawPersonOut<'a> {
    person_id: [i64; 1],
    #[serde(flatten)]
    person: &'a PersonOut,
    face_keypoints_2d: [f64; 0],
    pose_keypoints_3d: [f64; 0],
    face_keypoints_3d: [f64; 0],
    hand_left_keypoints_3d: [f64; 0],
    hand_right_keypoints_3d: [f64; 0],
}

#[derive(Serialize)]
struct RawFileOut<'a> {
    version: f64,
    people: Vec<RawPersonOut<'a>>,
}

/// The text of an OpenPose 1.3 keypoints file holding `people` (`person_id` -1, no face, no 3D):
/// the one writer of the format, read back by [`parse_keypoints`].
pub fn keypoints_text(people: &[PersonOut]) -> String {
    let people: Vec<RawPersonOut> = people
        .iter()
        .map(|person| RawPersonOut {
            person_id: [-1],
            person,
            face_keypoints_2d: [],
            pose_keypoints_3d: [],
            face_keypoints_3d: [],
            hand_left_keypoints_3d: [],
            hand_right_keypoints_3d: [],
        })
        .collect();
    serde_json::to_string(&RawFileOut { version: 1.3, people }).expect("numbers serialise") + "\n"
}

/// The name of a camera's OpenPose folder: `hd_00_03` for camera `00_03`.
pub fn folder_name(camera: &str) -> String {
    format!("hd_{camera}")
}

/// Frame number of an OpenPose file name `<anything>_%012d_keypoints.json`, if it is one.
pub fn frame_number(file_name: &str) -> Option<u32> {
    let stem = file_name.strip_suffix("_keypoints.json")?;
    let digits = stem.rsplit('_').next()?;
    if digits.len() != 12 || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    digits.parse().ok()
}

/// The keypoint files of one camera folder, by frame number. Errors if the folder is missing,
/// or if two files claim the same frame.
pub fn list_frames(dir: &Path) -> Result<BTreeMap<u32, PathBuf>> {
    let entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
    let mut out = BTreeMap::new();
    for entry in entries {
        let entry = entry.map_err(|e| Error::io(dir, e))?;
        let name = entry.file_name();
        let Some(name) = name.to_str() else { continue };
        if let Some(n) = frame_number(name) {
            crate::data::formats::frame_files::require_regular(&entry.path())?;
            if let Some(prev) = out.insert(n, entry.path()) {
                return Err(Error::data(
                    dir,
                    "<file name>",
                    format!("two files for frame {n}: {} and {name}", prev.display()),
                ));
            }
        }
    }
    Ok(out)
}

/// How [`parse_keypoints`] reads a file: the run's skeleton, the camera that undistorts, which
/// keypoint set the file holds and the extra keypoints to keep.
#[derive(Debug, Clone, Copy)]
pub struct ReadOptions<'a> {
    pub skeleton: SkeletonKind,
    pub camera: &'a Camera,
    /// Which keypoint set the file holds ([`SetRule::OPENPOSE`]: told by the length).
    pub rule: SetRule,
    /// Kept after the skeleton's joints ([`crate::data::formats::pose2sim::markers`]).
    pub extras: &'a [Extra],
}

impl<'a> ReadOptions<'a> {
    /// OpenPose's sets told by their length, no extras.
    pub fn new(skeleton: SkeletonKind, camera: &'a Camera) -> Self {
        ReadOptions { skeleton, camera, rule: SetRule::OPENPOSE, extras: &[] }
    }
}

/// What [`parse_keypoints`] read from one file.
#[derive(Debug, Clone, PartialEq)]
pub struct ParsedKeypoints {
    /// Every person with a keypoint left, mapped to the skeleton and undistorted.
    pub people: Vec<PersonKeypoints>,
    /// The keypoints read as missing and the people left out.
    pub dropped: DroppedKeypoints,
    /// The file's keypoint set, one for all its people (`None`: it holds no body).
    pub set: Option<KeypointSet>,
}

/// Parses the text of a keypoints file: every person, mapped to the skeleton (COCO-18 body, then
/// the hands, then the extras) and undistorted with the camera; `path` is for messages.
pub fn parse_keypoints(text: &str, path: &Path, opts: &ReadOptions) -> Result<ParsedKeypoints> {
    let ReadOptions { skeleton, camera, rule, extras } = *opts;
    let raw: RawFile = serde_json::from_str(text)
        .map_err(|e| crate::data::formats::json::json_error(path, text, &e, "people"))?;
    let j = skeleton.joints() + extras.len();
    let mut out = Vec::with_capacity(raw.people.len());
    let mut dropped = DroppedKeypoints::default();
    let mut file_set: Option<KeypointSet> = None;
    for (pi, person) in raw.people.iter().enumerate() {
        let field = |name: &str| format!("people[{pi}].{name}");
        let Some(pose) = &person.pose_keypoints_2d else {
            return Err(Error::data(path, field("pose_keypoints_2d"), "missing: OpenPose writes it for every person (an empty list when no body was found)"));
        };
        let n = pose.len();
        if n == 0 {
            // a person with hands only: no body to anchor it; left out, and counted
            dropped.people_without_body += 1;
            continue;
        }
        let set = (n % 3 == 0)
            .then_some(n / 3)
            .ok_or_else(|| format!("{n} numbers is not (x, y, confidence) triples"))
            .and_then(|k| rule.resolve(k))
            .map_err(|why| {
                Error::data(path, field("pose_keypoints_2d"), format!("{n} numbers: {why}"))
            })?;
        if let Some(first) = file_set.filter(|&f| f != set) {
            return Err(Error::data(
                path,
                field("pose_keypoints_2d"),
                format!(
                    "{} but people[0] is {}: one keypoint set per file",
                    set.label(),
                    first.label()
                ),
            ));
        }
        file_set = Some(set);
        let body = triples(pose, path, &field("pose_keypoints_2d"))?;
        let mut det = PersonKeypoints { joints: vec![Vec2::ZERO; j], vis: vec![0.0; j] };
        for (k, src) in set.body_sources().into_iter().enumerate() {
            let triple = match src {
                BodySource::Index(i) => body[i],
                BodySource::Midpoint(a, b) => midpoint(body[a], body[b]),
            };
            set_joint(&mut det, k, triple, camera, &mut dropped);
        }
        if let (true, Some((left, right))) = (skeleton.has_hands(), set.hands_in_body()) {
            for offset in [left, right] {
                let target = if offset == left { LEFT_HAND_OFFSET } else { RIGHT_HAND_OFFSET };
                for k in 0..HAND_JOINTS {
                    set_joint(&mut det, target + k, body[offset + k], camera, &mut dropped);
                }
            }
        } else if skeleton.has_hands() {
            for (raw_hand, offset, name) in [
                (&person.hand_left_keypoints_2d, LEFT_HAND_OFFSET, "hand_left_keypoints_2d"),
                (&person.hand_right_keypoints_2d, RIGHT_HAND_OFFSET, "hand_right_keypoints_2d"),
            ] {
                let Some(hand) = raw_hand.as_ref().filter(|h| !h.is_empty()) else { continue };
                if hand.len() != 3 * HAND_JOINTS {
                    return Err(Error::data(
                        path,
                        field(name),
                        format!("{} numbers; expected 63 (21 x 3) or none", hand.len()),
                    ));
                }
                let t = triples(hand, path, &field(name))?;
                for (k, &tr) in t.iter().enumerate() {
                    set_joint(&mut det, offset + k, tr, camera, &mut dropped);
                }
            }
        }
        for (e, extra) in extras.iter().enumerate() {
            if let Some(i) = extra.source(set) {
                set_joint(&mut det, skeleton.joints() + e, body[i], camera, &mut dropped);
            }
        }
        if det.visible() > 0 {
            out.push(det);
        }
    }
    Ok(ParsedKeypoints { people: out, dropped, set: file_set })
}

/// A point between two keypoints (a Neck from the shoulders), as sure as the less sure of the two:
/// missing when either is.
fn midpoint(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    let missing = |p: [f64; 3]| p[2] <= 0.0 || (p[0] == 0.0 && p[1] == 0.0);
    if missing(a) || missing(b) {
        return [0.0; 3];
    }
    [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0, a[2].min(b[2])]
}

/// Splits a flat `[x, y, c, ...]` list into triples, rejecting non-finite values.
fn triples(v: &[f64], path: &Path, field: &str) -> Result<Vec<[f64; 3]>> {
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(Error::data(
            path,
            field,
            format!("value {} at position {i} is not finite", v[i]),
        ));
    }
    Ok(v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect())
}

/// Stores one keypoint: missing when the confidence is not positive, when a coordinate is exactly
/// 0 (all three 0 is OpenPose's "missing"; one 0 is its edge clamp, counted) or when it lies
/// outside the calibrated image (counted); otherwise undistorted, confidence clamped to (0, 1].
fn set_joint(
    det: &mut PersonKeypoints,
    k: usize,
    [x, y, c]: [f64; 3],
    camera: &Camera,
    dropped: &mut DroppedKeypoints,
) {
    if c < 0.0 {
        dropped.negative_confidence += 1;
        return;
    }
    if c == 0.0 || (x == 0.0 && y == 0.0) {
        return;
    }
    if x == 0.0 || y == 0.0 {
        dropped.edge_clamped += 1;
        return;
    }
    // a camera of resolution 0 x 0 is uncalibrated (`mvlift predict` without a calibration):
    // it has no image bounds to check against
    let [w, h] = camera.resolution;
    let calibrated = w > 0 && h > 0;
    if calibrated && (x < 0.0 || y < 0.0 || x >= w as f64 || y >= h as f64) {
        dropped.outside_image += 1;
        return;
    }
    let Some(p) = camera.undistort_pixel(Vec2::new(x as f32, y as f32)) else { return };
    if c > 1.0 {
        dropped.confidence_above_one += 1;
    }
    det.joints[k] = p;
    det.vis[k] = (c as f32).min(1.0);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::BODY_JOINTS;

    fn cam() -> Camera {
        Camera::from_rows(
            "00_00",
            [[1000.0, 0.0, 960.0], [0.0, 1000.0, 540.0], [0.0, 0.0, 1.0]],
            [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            [0.0; 3],
            [0.0; 5],
            [1920, 1080],
        )
    }

    /// `f.json` read as OpenPose's sets, no extras.
    fn read(text: &str, skeleton: SkeletonKind, camera: &Camera) -> Result<ParsedKeypoints> {
        parse_keypoints(text, Path::new("f.json"), &ReadOptions::new(skeleton, camera))
    }

    #[test]
    fn frame_numbers_from_names() {
        assert_eq!(frame_number("171204_pose1_000000001234_keypoints.json"), Some(1234));
        assert_eq!(frame_number("000000000007_keypoints.json"), Some(7)); // OpenPose on an image folder
        assert_eq!(frame_number("x_00000007_keypoints.json"), None);
        assert_eq!(frame_number("x_000000000007.json"), None);
    }

    #[test]
    fn body25_is_mapped_and_hands_optional() {
        let mut pose = vec![0.0; 75];
        for k in 0..25 {
            pose[3 * k] = 100.0 + k as f64;
            pose[3 * k + 1] = 200.0;
            pose[3 * k + 2] = 0.5;
        }
        let text = serde_json::json!({"people": [{"pose_keypoints_2d": pose, "hand_right_keypoints_2d": []}]}).to_string();
        let d = read(&text, SkeletonKind::BodyHands, &cam()).unwrap().people;
        assert_eq!(d.len(), 1);
        // COCO-18 RHip (8) is BODY_25 9
        assert_eq!(d[0].joints[8].x, 109.0);
        assert_eq!(d[0].vis[LEFT_HAND_OFFSET], 0.0);
        assert_eq!(d[0].visible(), BODY_JOINTS);
    }

    #[test]
    fn edge_clamped_and_outside_keypoints_are_missing_and_counted() {
        let mut pose = vec![0.0; 54];
        let mut put =
            |k: usize, x: f64, y: f64| pose[3 * k..3 * k + 3].copy_from_slice(&[x, y, 0.65]);
        put(0, 0.0, 412.0); // nose clamped to the left edge
        put(1, 900.0, 0.0); // neck clamped to the top edge
        put(2, 1920.0, 500.0); // one past the last column of a 1920-wide image
        put(3, -3.0, 500.0);
        put(4, 800.0, 600.0); // a good one
        let text = serde_json::json!({"people": [{"pose_keypoints_2d": pose}]}).to_string();
        let cam = cam();
        let ParsedKeypoints { people: d, dropped, .. } =
            read(&text, SkeletonKind::Body, &cam).unwrap();
        assert_eq!(
            dropped,
            DroppedKeypoints { edge_clamped: 2, outside_image: 2, ..Default::default() }
        );
        assert_eq!(d[0].visible(), 1);
        assert_eq!(d[0].vis[4], 0.65);
        // an uncalibrated camera (0 x 0, `predict` without a calibration) has no bounds, but
        // a coordinate of exactly 0 is still OpenPose's clamp
        let mut free = cam.clone();
        free.resolution = [0, 0];
        let ParsedKeypoints { people: d, dropped, .. } =
            read(&text, SkeletonKind::Body, &free).unwrap();
        assert_eq!(
            dropped,
            DroppedKeypoints { edge_clamped: 2, outside_image: 0, ..Default::default() }
        );
        assert_eq!(d[0].visible(), 3);
    }

    #[test]
    fn people_without_a_body_and_confidences_above_one_are_counted_or_refused() {
        let mut pose = vec![0.0; 54];
        pose[3..6].copy_from_slice(&[900.0, 400.0, 1.7]); // neck, an RTMPose-like score
        pose[6..9].copy_from_slice(&[950.0, 420.0, 0.8]);
        let text = serde_json::json!({"people": [{"pose_keypoints_2d": pose}, {"pose_keypoints_2d": [], "hand_left_keypoints_2d": [1.0, 2.0, 0.5]}]}).to_string();
        let ParsedKeypoints { people: d, dropped, .. } =
            read(&text, SkeletonKind::Body, &cam()).unwrap();
        assert_eq!((d.len(), dropped.people_without_body, dropped.confidence_above_one), (1, 1, 1));
        assert_eq!(d[0].vis[1], 1.0, "read as 1");
        let line = DroppedKeypoints::oddities([&dropped]).unwrap();
        assert!(
            line.contains("1 people without body keypoints")
                && line.contains("1 keypoint confidences above 1"),
            "{line}"
        );
        // a person with no pose_keypoints_2d at all is a malformed file, not a person to drop
        let text = r#"{"people": [{"pose_keypoints_2d": []}, {"hand_right_keypoints_2d": []}]}"#;
        let e = read(text, SkeletonKind::Body, &cam()).unwrap_err().to_string();
        assert!(
            e.contains("f.json")
                && e.contains("people[1].pose_keypoints_2d")
                && e.contains("missing"),
            "{e}"
        );
    }

    #[test]
    fn wrong_length_names_the_field() {
        let text = r#"{"people": [{"pose_keypoints_2d": [1, 2, 3]}]}"#;
        let e = read(text, SkeletonKind::Body, &cam()).unwrap_err().to_string();
        assert!(
            e.contains("f.json") && e.contains("people[0].pose_keypoints_2d") && e.contains("54"),
            "{e}"
        );
    }
}
