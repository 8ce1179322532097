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
use crate::data::formats::openpose::{keypoints_text, PersonOut};
use crate::data::formats::panoptic::calibration::{read_calibration, CameraSelection};
use crate::data::formats::panoptic::sequence_dirs;
use crate::data::formats::pose2sim::toml_calib::{rotation_vector, M_TO_MM};
use crate::error::{Error, Result};
use crate::keypoint_sets::{KeypointSet, SetRule};
use crate::skeleton::HAND_JOINTS;

/// Writes every sequence of the Panoptic dataset at `src` as a trial of a pose2sim batch at
/// `dst` (which must not exist yet); returns the number of keypoint files written.
pub fn write_batch(src: &Path, dst: &Path, set: KeypointSet) -> Result<usize> {
    let mut files = 0;
    for seq_dir in sequence_dirs(src)? {
        let seq = seq_dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let cameras = read_calibration(
            &seq_dir.join(format!("calibration_{seq}.json")),
            &CameraSelection::default(),
        )?;
        let trial = dst.join(&seq);
        let calib_dir = trial.join("calibration");
        std::fs::create_dir_all(&calib_dir).map_err(|e| Error::io(&calib_dir, e))?;
        let calib = calib_dir.join(format!("Calib_{seq}.toml"));
        std::fs::write(&calib, calibration_toml(&cameras)).map_err(|e| Error::io(&calib, e))?;
        for (i, cam) in cameras.iter().enumerate() {
            let from = seq_dir
                .join("openpose")
                .join(crate::data::formats::openpose::folder_name(&cam.name));
            let to = trial.join("pose").join(format!("cam{:02}_json", i + 1));
            std::fs::create_dir_all(&to).map_err(|e| Error::io(&to, e))?;
            for (n, path) in crate::data::formats::openpose::list_frames(&from)? {
                let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
                let out = to.join(format!("cam{:02}.{n:06}.json", i + 1));
                std::fs::write(&out, convert_file(&text, &path, set)?)
                    .map_err(|e| Error::io(&out, e))?;
                files += 1;
            }
        }
    }
    Ok(files)
}

/// A pose2sim calibration of `cameras` (tables `cam_01`...; sorted names match the sorted
/// `camNN_json` folders).
pub fn calibration_toml(cameras: &[Camera]) -> String {
    let list = |v: &[f64]| {
        format!("[ {},]", v.iter().map(|x| format!("{x:?}")).collect::<Vec<_>>().join(", "))
    };
    let mut s = String::new();
    for (i, c) in cameras.iter().enumerate() {
        let k: Vec<f64> = c.k_rows().iter().map(|&v| v as f64).collect();
        let r = rows_of(&c.r).map(|v| v as f64);
        let w = rotation_vector([[r[0], r[1], r[2]], [r[3], r[4], r[5]], [r[6], r[7], r[8]]]);
        let t: Vec<f64> = c.t.to_array().iter().map(|&v| v as f64 / M_TO_MM as f64).collect();
        // a fisheye lens has four coefficients (k1..k4); the fifth slot is unused
        let fisheye = c.lens == crate::camera::Lens::Fisheye;
        let dist: Vec<f64> =
            c.dist[..if fisheye { 4 } else { 5 }].iter().map(|&v| v as f64).collect();
        let _ = writeln!(s, "[cam_{:02}]\nname = \"{}\"", i + 1, c.name);
        let _ = writeln!(s, "size = {}", list(&[c.resolution[0] as f64, c.resolution[1] as f64]));
        let _ =
            writeln!(s, "matrix = [ {}, {}, {},]", list(&k[0..3]), list(&k[3..6]), list(&k[6..9]));
        let _ = writeln!(s, "distortions = {}", list(&dist));
        let _ = writeln!(s, "rotation = {}\ntranslation = {}", list(&w.to_array()), list(&t));
        let _ = writeln!(s, "fisheye = {fisheye}\n");
    }
    s + "[metadata]\nadjusted = false\nerror = 0.0\n"
}

/// One OpenPose file rewritten in keypoint set `set`, through the format's one writer
/// ([`keypoints_text`]).
fn convert_file(text: &str, path: &Path, set: KeypointSet) -> Result<String> {
    let doc: serde_json::Value = serde_json::from_str(text)
        .map_err(|e| crate::data::formats::json::json_error(path, text, &e, "people"))?;
    let Some(people) = doc.get("people").and_then(|p| p.as_array()) else {
        return Err(Error::data(path, "people", "missing or not a list"));
    };
    let nums = |p: &serde_json::Value, key: &str| -> Vec<f64> {
        p.get(key)
            .and_then(|v| v.as_array())
            .map(|a| a.iter().filter_map(|x| x.as_f64()).collect())
            .unwrap_or_default()
    };
    let mut written = Vec::with_capacity(people.len());
    for (pi, person) in people.iter().enumerate() {
        let body = nums(person, "pose_keypoints_2d");
        let mut hands =
            [nums(person, "hand_left_keypoints_2d"), nums(person, "hand_right_keypoints_2d")];
        let pose_keypoints_2d = if body.is_empty() {
            body
        } else {
            let source = SetRule::OPENPOSE
                .resolve(body.len() / 3)
                .map_err(|why| Error::data(path, format!("people[{pi}].pose_keypoints_2d"), why))?;
            let src_names = source.body_names();
            let mut out = vec![0.0f64; 3 * set.len()];
            for (i, name) in set.body_names().iter().enumerate() {
                if let Some(j) = src_names.iter().position(|n| n.eq_ignore_ascii_case(name)) {
                    out[3 * i..3 * i + 3].copy_from_slice(&body[3 * j..3 * j + 3]);
                }
            }
            // a set with its hands in the body array (COCO-WholeBody) has no hand arrays
            if let Some((left, right)) = set.hands_in_body() {
                for (offset, hand) in [left, right].into_iter().zip(&mut hands) {
                    if hand.len() == 3 * HAND_JOINTS {
                        out[3 * offset..3 * (offset + HAND_JOINTS)].copy_from_slice(hand);
                    }
                    hand.clear();
                }
            }
            out
        };
        let [hand_left_keypoints_2d, hand_right_keypoints_2d] = hands;
        written.push(PersonOut {
            pose_keypoints_2d,
            hand_left_keypoints_2d,
            hand_right_keypoints_2d,
        });
    }
    Ok(keypoints_text(&written))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::formats::openpose::{parse_keypoints, ReadOptions};
    use crate::data::formats::pose2sim::toml_calib::read_toml_calibration;
    use crate::skeleton::SkeletonKind;

    fn camera() -> Camera {
        let r =
            crate::data::formats::pose2sim::toml_calib::rodrigues(glam::DVec3::new(0.3, -1.1, 0.2))
                .map(|row| row.map(|v| v as f32));
        Camera::from_rows(
            "00_07",
            [[1400.0, 0.5, 950.0], [0.0, 1390.0, 545.0], [0.0, 0.0, 1.0]],
            r,
            [120.0, -40.0, 3100.0],
            [-0.02, 0.003, -0.0004, 0.00002, 0.0],
            [1920, 1080],
        )
    }

    #[test]
    fn calibration_reads_back_as_written_fisheye_included() {
        let cams = [camera(), Camera { name: "00_08".into(), ..camera().with_fisheye() }];
        let path =
            std::env::temp_dir().join(format!("mvlift-p2s-write-{}.toml", std::process::id()));
        std::fs::write(&path, calibration_toml(&cams)).unwrap();
        let back = read_toml_calibration(&path).unwrap();
        let _ = std::fs::remove_file(&path);
        for (c, b) in cams.iter().zip(&back) {
            let b = &b.camera;
            assert_eq!(
                (&c.name, c.k, c.dist, c.resolution, c.lens),
                (&b.name, b.k, b.dist, b.resolution, b.lens)
            );
            assert!(
                c.r.abs_diff_eq(b.r, 1e-6) && c.t.abs_diff_eq(b.t, 1e-3),
                "{:?} {:?}",
                c.r,
                b.r
            );
        }
    }

    #[test]
    fn a_wholebody_file_reads_back_to_the_same_body_and_hands() {
        // COCO-18 keypoint k at (300 + 7 k, 200 + 3 k); hands' keypoint k at (800 + 2 k, 600 + k)
        let body: Vec<f64> =
            (0..18).flat_map(|k| [300.0 + 7.0 * k as f64, 200.0 + 3.0 * k as f64, 0.8]).collect();
        let hand = |dx: f64| -> Vec<f64> {
            (0..21).flat_map(|k| [800.0 + dx + 2.0 * k as f64, 600.0 + k as f64, 0.6]).collect()
        };
        let text = serde_json::json!({"people": [{"pose_keypoints_2d": body, "hand_left_keypoints_2d": hand(0.0), "hand_right_keypoints_2d": hand(100.0)}]}).to_string();
        let cam = camera();
        let path = Path::new("f.json");
        let opts = ReadOptions::new(SkeletonKind::BodyHands, &cam);
        let original = parse_keypoints(&text, path, &opts).unwrap().people.remove(0);
        let converted = convert_file(&text, path, KeypointSet::Wholebody133).unwrap();
        let any_set = ReadOptions { rule: SetRule::new(None, None), ..opts };
        let parsed = parse_keypoints(&converted, path, &any_set).unwrap();
        let (people, set) = (parsed.people, parsed.set);
        assert_eq!(set, Some(KeypointSet::Wholebody133));
        let back = &people[0];
        for k in (0..60).filter(|&k| k != 1) {
            assert_eq!(
                (back.joints[k], back.vis[k]),
                (original.joints[k], original.vis[k]),
                "joint {k}"
            );
        }
        // no Neck in COCO-WholeBody: read back as the shoulders' midpoint
        let mid = (original.joints[2] + original.joints[5]) / 2.0;
        assert!((back.joints[1] - mid).length() < 0.05, "{} vs {mid}", back.joints[1]);
    }
}
