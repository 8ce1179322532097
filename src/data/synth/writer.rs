//! Writers of the Panoptic layout, hand-rolled for speed (a dataset is tens of thousands of small
//! files). Every file is written whole by one `fs::write`; units are centimetres for 3D (four
//! decimals, 1 um) and distorted pixels for 2D (three decimals).

use std::fmt::Write as _;
use std::path::Path;

use glam::Vec3;

use super::detector::RawDetection;
use super::keypoints::Keypoints;
use super::rig::RigCamera;
use crate::error::{Error, Result};

pub fn write_file(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).map_err(|e| Error::io(path, e))
}

pub fn create_dir(path: &Path) -> Result<()> {
    std::fs::create_dir_all(path).map_err(|e| Error::io(path, e))
}

/// Writes `v` with up to `decimals` decimals, trimming trailing zeros (`1.5`, `0`, `-12.25`).
fn num(out: &mut String, v: f64, decimals: usize) {
    let start = out.len();
    let _ = write!(out, "{v:.decimals$}");
    if out[start..].contains('.') {
        while out.ends_with('0') {
            out.pop();
        }
        if out.ends_with('.') {
            out.pop();
        }
    }
    if &out[start..] == "-0" {
        out.truncate(start);
        out.push('0');
    }
}

fn list(out: &mut String, vals: impl IntoIterator<Item = f64>, decimals: usize) {
    out.push('[');
    for (i, v) in vals.into_iter().enumerate() {
        if i > 0 {
            out.push(',');
        }
        num(out, v, decimals);
    }
    out.push(']');
}

/// `calibration_<seq>.json`: every camera with `K`, `distCoef`, `R`, and `t` in cm as a 3x1 list.
pub fn calibration_json(source: &str, cams: &[RigCamera]) -> String {
    let mut s = String::with_capacity(1024 * cams.len());
    let _ = write!(s, "{{\"calibDataSource\":{},\"cameras\":[", serde_json::Value::from(source));
    for (i, c) in cams.iter().enumerate() {
        if i > 0 {
            s.push(',');
        }
        let _ = write!(
            s,
            "\n{{\"name\":\"{}\",\"type\":\"{}\",\"resolution\":[{},{}],\"panel\":{},\"node\":{},\"K\":[",
            c.name, c.kind, c.width, c.height, c.panel, c.node
        );
        for (r, row) in c.k.iter().enumerate() {
            if r > 0 {
                s.push(',');
            }
            list(&mut s, row.iter().copied(), 9);
        }
        s.push_str("],\"distCoef\":");
        list(&mut s, c.dist.iter().copied(), 12);
        s.push_str(",\"R\":[");
        for (r, row) in c.r.iter().enumerate() {
            if r > 0 {
                s.push(',');
            }
            list(&mut s, row.iter().copied(), 15);
        }
        s.push_str("],\"t\":[");
        for (r, v) in c.t.iter().enumerate() {
            if r > 0 {
                s.push(',');
            }
            list(&mut s, [v / 10.0], 9);
        }
        s.push_str("]}");
    }
    s.push_str("\n]}\n");
    s
}

fn points_cm(out: &mut String, pts: &[Vec3], conf: Option<f64>) {
    out.push('[');
    for (i, p) in pts.iter().enumerate() {
        if i > 0 {
            out.push(',');
        }
        for (k, v) in [p.x, p.y, p.z].iter().enumerate() {
            if k > 0 {
                out.push(',');
            }
            num(out, *v as f64 / 10.0, 4);
        }
        if let Some(c) = conf {
            out.push(',');
            num(out, c, 3);
        }
    }
    out.push(']');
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

/// `hdPose3d_stage1_coco19/body3DScene_%08d.json`: the subject as body 0, truth confidence 1.
pub fn body3d_json(kp: &Keypoints, univ_time: f64, fps_type: &str) -> String {
    let mut s = String::with_capacity(1200);
    s.push_str("{\"version\":0.7,\"univTime\":");
    num(&mut s, univ_time, 3);
    let _ = write!(s, ",\"fpsType\":\"{fps_type}\",\"bodies\":[{{\"id\":0,\"joints19\":");
    points_cm(&mut s, &kp.body, Some(1.0));
    s.push_str("}]}\n");
    s
}

/// `hdHand3d/handRecon3D_hd%08d.json`: both hands of the subject, 21 landmarks each.
pub fn hands3d_json(kp: &Keypoints) -> String {
    let mut s = String::with_capacity(3000);
    s.push_str("{\"people\":[{\"id\":0,\"left_hand\":{\"landmarks\":");
    points_cm(&mut s, &kp.hands[0], None);
    s.push_str("},\"right_hand\":{\"landmarks\":");
    points_cm(&mut s, &kp.hands[1], None);
    s.push_str("}}]}\n");
    s
}

/// `body3DScene` of a crowd scene: one body per person, `id` = the person's index.
pub fn body3d_people_json(
    people: &[(usize, &Keypoints)],
    univ_time: f64,
    fps_type: &str,
) -> String {
    let mut s = String::with_capacity(1200 * people.len());
    s.push_str("{\"version\":0.7,\"univTime\":");
    num(&mut s, univ_time, 3);
    let _ = write!(s, ",\"fpsType\":\"{fps_type}\",\"bodies\":[");
    for (i, (id, kp)) in people.iter().enumerate() {
        if i > 0 {
            s.push(',');
        }
        let _ = write!(s, "{{\"id\":{id},\"joints19\":");
        points_cm(&mut s, &kp.body, Some(1.0));
        s.push('}');
    }
    s.push_str("]}\n");
    s
}

/// `handRecon3D` of a crowd scene: both hands of every person, `id` as in [`body3d_people_json`].
pub fn hands3d_people_json(people: &[(usize, &Keypoints)]) -> String {
    let mut s = String::with_capacity(3000 * people.len());
    s.push_str("{\"people\":[");
    for (i, (id, kp)) in people.iter().enumerate() {
        if i > 0 {
            s.push(',');
        }
        let _ = write!(s, "{{\"id\":{id},\"left_hand\":{{\"landmarks\":");
        points_cm(&mut s, &kp.hands[0], None);
        s.push_str("},\"right_hand\":{\"landmarks\":");
        points_cm(&mut s, &kp.hands[1], None);
        s.push_str("}}");
    }
    s.push_str("]}\n");
    s
}

fn triples(out: &mut String, kps: &[[f32; 3]]) {
    out.push('[');
    for (i, k) in kps.iter().enumerate() {
        if i > 0 {
            out.push(',');
        }
        if k[2] <= 0.0 {
            out.push_str("0,0,0");
            continue;
        }
        num(out, k[0] as f64, 3);
        out.push(',');
        num(out, k[1] as f64, 3);
        out.push(',');
        num(out, k[2] as f64, 3);
    }
    out.push(']');
}

/// `openpose/hd_00_NN/<seq>_%012d_keypoints.json`: OpenPose 1.3 output for one view.
pub fn openpose_json(people: &[RawDetection], hands: bool) -> String {
    let mut s = String::with_capacity(200 + people.len() * 2600);
    s.push_str("{\"version\":1.3,\"people\":[");
    for (i, p) in people.iter().enumerate() {
        if i > 0 {
            s.push(',');
        }
        s.push_str("{\"person_id\":[-1],\"pose_keypoints_2d\":");
        triples(&mut s, &p.body);
        s.push_str(",\"face_keypoints_2d\":[],\"hand_left_keypoints_2d\":");
        let empty: [[f32; 3]; 0] = [];
        triples(&mut s, if hands { &p.hands[0][..] } else { &empty[..] });
        s.push_str(",\"hand_right_keypoints_2d\":");
        triples(&mut s, if hands { &p.hands[1][..] } else { &empty[..] });
        s.push_str(",\"pose_keypoints_3d\":[],\"face_keypoints_3d\":[],\"hand_left_keypoints_3d\":[],\"hand_right_keypoints_3d\":[]}");
    }
    s.push_str("]}\n");
    s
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

    #[test]
    fn numbers_are_short_and_valid_json() {
        let mut s = String::new();
        list(&mut s, [1.5, 0.0, -0.00001, 12.25, -3.0, 1e-4], 4);
        assert_eq!(s, "[1.5,0,0,12.25,-3,0.0001]");
        let v: serde_json::Value = serde_json::from_str(&s).unwrap();
        assert_eq!(v[3], 12.25);
    }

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
        assert_eq!(pose[0], 0);
        assert_eq!(v["people"][0]["hand_left_keypoints_2d"].as_array().unwrap().len(), 63);
        let no_hands: serde_json::Value = serde_json::from_str(&openpose_json(&[], false)).unwrap();
        assert_eq!(no_hands["people"].as_array().unwrap().len(), 0);
    }
}
