//! The synthetic dataset's files in the Panoptic layout, through the formats' own writers
//! ([`crate::data::formats::panoptic`], [`crate::data::formats::openpose`]): this module only
//! turns the generator's keypoints and cameras into those files' rows. Every file is written
//! whole by one `fs::write`; units are centimetres for 3D (rounded to four decimals, 1 um) and
//! distorted pixels for 2D (three decimals), which keeps a dataset of tens of thousands of small
//! files short.

use std::path::Path;

use glam::Vec3;

use super::detector::RawDetection;
use super::keypoints::Keypoints;
use super::rig::RigCamera;
use crate::data::formats::json::rounded;
use crate::data::formats::openpose::{keypoints_text, PersonOut};
use crate::data::formats::panoptic::calibration::{calibration_text, CameraOut};
pub use crate::data::formats::panoptic::truth3d::fps_type;
use crate::data::formats::panoptic::truth3d::{
    bodies3d_text, hands3d_text, Coco19Body, HandOut, HandsPersonOut, SceneHeader,
};
use crate::error::{Error, Result};

pub fn write_file(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).map_err(|e| Error::io(path, e))
}

pub fn create_dir(path: &Path) -> Result<()> {
    std::fs::create_dir_all(path).map_err(|e| Error::io(path, e))
}

fn rows<const N: usize>(m: &[[f64; N]; 3], decimals: usize) -> [[f64; N]; 3] {
    m.map(|row| row.map(|v| rounded(v, decimals)))
}

/// `calibration_<seq>.json`: every camera with `K`, `distCoef`, `R`, and `t` in cm as a 3x1 list.
pub fn calibration_json(source: &str, cams: &[RigCamera]) -> String {
    let cameras: Vec<CameraOut> = cams
        .iter()
        .map(|c| CameraOut {
            name: c.name.clone(),
            kind: c.kind.to_string(),
            resolution: [c.width, c.height],
            panel: c.panel,
            node: c.node,
            k: rows(&c.k, 9),
            dist: c.dist.map(|v| rounded(v, 12)),
            r: rows(&c.r, 15),
            t: rows(&c.t.map(|v| [v / 10.0]), 9),
        })
        .collect();
    calibration_text(source, &cameras)
}

/// World mm to cm, four decimals; `conf` after each point when given.
fn points_cm(pts: &[Vec3], conf: Option<f64>) -> Vec<f64> {
    let mut out = Vec::with_capacity(pts.len() * 4);
    for p in pts {
        out.extend([p.x, p.y, p.z].map(|v| rounded(v as f64 / 10.0, 4)));
        out.extend(conf.map(|c| rounded(c, 3)));
    }
    out
}

/// `body3DScene` of a crowd scene: one body per person, `id` = the person's index, truth
/// confidence 1.
pub fn body3d_people_json(
    people: &[(usize, &Keypoints)],
    univ_time: f64,
    fps_type: &str,
) -> String {
    let bodies: Vec<Coco19Body> = people
        .iter()
        .map(|&(id, kp)| Coco19Body { id: id as i64, joints19: points_cm(&kp.body, Some(1.0)) })
        .collect();
    let header = SceneHeader { univ_time: rounded(univ_time, 3), fps_type, source: None };
    bodies3d_text(&header, &bodies)
}

/// `hdPose3d_stage1_coco19/body3DScene_%08d.json`: the subject as body 0, truth confidence 1.
pub fn body3d_json(kp: &Keypoints, univ_time: f64, fps_type: &str) -> String {
    body3d_people_json(&[(0, kp)], univ_time, fps_type)
}

/// `handRecon3D` of a crowd scene: both hands of every person, `id` as in [`body3d_people_json`].
pub fn hands3d_people_json(people: &[(usize, &Keypoints)]) -> String {
    let hand = |pts: &[Vec3]| HandOut { landmarks: points_cm(pts, None), average_score: None };
    let people: Vec<HandsPersonOut> = people
        .iter()
        .map(|&(id, kp)| HandsPersonOut {
            id: id as i64,
            left_hand: Some(hand(&kp.hands[0])),
            right_hand: Some(hand(&kp.hands[1])),
        })
        .collect();
    hands3d_text(&people)
}

/// `hdHand3d/handRecon3D_hd%08d.json`: both hands of the subject, 21 landmarks each.
pub fn hands3d_json(kp: &Keypoints) -> String {
    hands3d_people_json(&[(0, kp)])
}

/// Flat `[x, y, c, ...]`, three decimals; a keypoint not reported (confidence 0) is `0, 0, 0`.
fn triples(kps: &[[f32; 3]]) -> Vec<f64> {
    kps.iter()
        .flat_map(|k| if k[2] <= 0.0 { [0.0; 3] } else { k.map(|v| rounded(v as f64, 3)) })
        .collect()
}

/// `openpose/hd_00_NN/<seq>_%012d_keypoints.json`: OpenPose 1.3 output for one view.
pub fn openpose_json(people: &[RawDetection], hands: bool) -> String {
    let people: Vec<PersonOut> = people
        .iter()
        .map(|p| PersonOut {
            pose_keypoints_2d: triples(&p.body),
            hand_left_keypoints_2d: if hands { triples(&p.hands[0]) } else { Vec::new() },
            hand_right_keypoints_2d: if hands { triples(&p.hands[1]) } else { Vec::new() },
        })
        .collect();
    keypoints_text(&people)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn openpose_file_parses_with_missing_joints_as_zeros() {
        let mut d = RawDetection {
            body: [[0.0; 3]; crate::skeleton::BODY_JOINTS],
            hands: [[[0.0; 3]; 21]; 2],
        };
        d.body[1] = [100.25, 200.5, 0.75];
        let text = openpose_json(&[d.clone(), d], true);
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        let pose = v["people"][1]["pose_keypoints_2d"].as_array().unwrap();
        assert_eq!(pose.len(), 54);
        assert_eq!(pose[3], 100.25);
        assert_eq!(pose[0], 0.0);
        assert_eq!(v["people"][0]["hand_left_keypoints_2d"].as_array().unwrap().len(), 63);
        let no_hands: serde_json::Value = serde_json::from_str(&openpose_json(&[], false)).unwrap();
        assert_eq!(no_hands["people"].as_array().unwrap().len(), 0);
    }
}
