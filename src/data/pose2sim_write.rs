//! Writes a Panoptic-layout dataset (what `mvlift synth` generates) as a pose2sim batch: each
//! sequence becomes a trial `<out>/<seq>/` with its own `calibration/Calib_<seq>.toml` (Rodrigues
//! rotations, metres) and `pose/camNN_json/camNN.%06d.json` in the chosen keypoint set.
//!
//! Keypoints are carried over by name from the OpenPose file (COCO-18 or BODY_25); points the
//! source does not have (feet, face, head top, hip centre) are written missing (0, 0, 0), and
//! COCO-17 and COCO-WholeBody, which have no Neck, lose it (the reader puts it back as the
//! shoulders' midpoint). COCO-WholeBody's hands go into its body array (91..133), as MMPose
//! writes them; OpenPose sets keep the separate hand arrays. The 3D truth is not written
//! (pose2sim projects have none).

use std::fmt::Write as _;
use std::path::Path;

use crate::camera::{rows_of, Camera};
use crate::data::calibration::{read_calibration, CameraSelection};
use crate::data::panoptic::sequence_dirs;
use crate::data::pose2sim_calib::{rotation_vector, M_TO_MM};
use crate::error::{Error, Result};
use crate::keypoint_sets::{KeypointSet, SetRule};
use crate::skeleton::HAND_JOINTS;

/// Writes every sequence of the Panoptic dataset at `src` as a trial of a pose2sim batch at
/// `dst` (which must not exist yet); returns the number of keypoint files written.
pub fn write_batch(src: &Path, dst: &Path, set: KeypointSet) -> Result<usize> {
    let mut files = 0;
    for seq_dir in sequence_dirs(src)? {
        let seq = seq_dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let cameras = read_calibration(&seq_dir.join(format!("calibration_{seq}.json")), &CameraSelection::default())?;
        let trial = dst.join(&seq);
        let calib_dir = trial.join("calibration");
        std::fs::create_dir_all(&calib_dir).map_err(|e| Error::io(&calib_dir, e))?;
        let calib = calib_dir.join(format!("Calib_{seq}.toml"));
        std::fs::write(&calib, calibration_toml(&cameras)).map_err(|e| Error::io(&calib, e))?;
        for (i, cam) in cameras.iter().enumerate() {
            let from = seq_dir.join("openpose").join(crate::data::openpose::folder_name(&cam.name));
            let to = trial.join("pose").join(format!("cam{:02}_json", i + 1));
            std::fs::create_dir_all(&to).map_err(|e| Error::io(&to, e))?;
            for (n, path) in crate::data::openpose::list_frames(&from)? {
                let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
                let out = to.join(format!("cam{:02}.{n:06}.json", i + 1));
                std::fs::write(&out, convert_file(&text, &path, set)?).map_err(|e| Error::io(&out, e))?;
                files += 1;
            }
        }
    }
    Ok(files)
}

/// A pose2sim calibration of `cameras` (tables `cam_01`...; sorted names match the sorted
/// `camNN_json` folders).
pub fn calibration_toml(cameras: &[Camera]) -> String {
    let list = |v: &[f64]| format!("[ {},]", v.iter().map(|x| format!("{x:?}")).collect::<Vec<_>>().join(", "));
    let mut s = String::new();
    for (i, c) in cameras.iter().enumerate() {
        let k: Vec<f64> = c.k_rows().iter().map(|&v| v as f64).collect();
        let r = rows_of(&c.r).map(|v| v as f64);
        let w = rotation_vector([[r[0], r[1], r[2]], [r[3], r[4], r[5]], [r[6], r[7], r[8]]]);
        let t: Vec<f64> = c.t.to_array().iter().map(|&v| v as f64 / M_TO_MM as f64).collect();
        let dist: Vec<f64> = c.dist.iter().map(|&v| v as f64).collect();
        let _ = writeln!(s, "[cam_{:02}]\nname = \"{}\"", i + 1, c.name);
        let _ = writeln!(s, "size = {}", list(&[c.resolution[0] as f64, c.resolution[1] as f64]));
        let _ = writeln!(s, "matrix = [ {}, {}, {},]", list(&k[0..3]), list(&k[3..6]), list(&k[6..9]));
        let _ = writeln!(s, "distortions = {}", list(&dist));
        let _ = writeln!(s, "rotation = {}\ntranslation = {}", list(&w.to_array()), list(&t));
        let _ = writeln!(s, "fisheye = {}\n", c.lens == crate::camera::Lens::Fisheye);
    }
    s + "[metadata]\nadjusted = false\nerror = 0.0\n"
}

/// One OpenPose file rewritten in keypoint set `set`.
fn convert_file(text: &str, path: &Path, set: KeypointSet) -> Result<String> {
    let mut doc: serde_json::Value = serde_json::from_str(text).map_err(|e| crate::data::json::json_error(path, text, &e, "people"))?;
    let Some(people) = doc.get_mut("people").and_then(|p| p.as_array_mut()) else {
        return Err(Error::data(path, "people", "missing or not a list"));
    };
    for (pi, person) in people.iter_mut().enumerate() {
        let nums = |key: &str, p: &serde_json::Value| -> Vec<f64> {
            p.get(key).and_then(|v| v.as_array()).map(|a| a.iter().filter_map(|x| x.as_f64()).collect()).unwrap_or_default()
        };
        let body = nums("pose_keypoints_2d", person);
        if body.is_empty() {
            continue;
        }
        let source = SetRule::OPENPOSE.resolve(body.len() / 3).map_err(|why| Error::data(path, format!("people[{pi}].pose_keypoints_2d"), why))?;
        let src_names = source.body_names();
        let mut out = vec![0.0f64; 3 * set.len()];
        for (i, name) in set.body_names().iter().enumerate() {
            if let Some(j) = src_names.iter().position(|n| n.eq_ignore_ascii_case(name)) {
                out[3 * i..3 * i + 3].copy_from_slice(&body[3 * j..3 * j + 3]);
            }
        }
        let obj = person.as_object_mut().expect("a person with a body array is an object");
        if let Some((left, right)) = set.hands_in_body() {
            for (offset, key) in [(left, "hand_left_keypoints_2d"), (right, "hand_right_keypoints_2d")] {
                let hand = obj.remove(key).map(|v| nums("h", &serde_json::json!({ "h": v }))).unwrap_or_default();
                if hand.len() == 3 * HAND_JOINTS {
                    out[3 * offset..3 * (offset + HAND_JOINTS)].copy_from_slice(&hand);
                }
            }
        }
        obj.insert("pose_keypoints_2d".into(), serde_json::json!(out));
    }
    Ok(doc.to_string())
}
