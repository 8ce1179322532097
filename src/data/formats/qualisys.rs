//! Qualisys calibrations (`Calib.qca.txt`, XML), read as pose2sim's calibration step converts
//! them (`calibration_type = 'convert'`, `convert_from = 'qualisys'`): the same cameras, numbers
//! and order as the `Calib_qualisys.toml` pose2sim would write, so a project whose calibration
//! folder holds only the `.qca.txt` is read as it is.
//!
//! Followed line by line: `read_qca` and `calib_qca_fun` of `Pose2Sim/calibration.py`, and
//! `world_to_camera_persp`, `rotate_cam` and `natural_sort` of `Pose2Sim/common.py` (pose2sim
//! 0.8.4). Per `cameras/camera`, with `b` the binning factor (`[calibration.convert.qualisys]
//! binning_factor`, 1 by default):
//!
//! ```text
//! size         = [(right - left + 1) / b, (bottom - top + 1) / b]         of fov_video
//! K            = [[fu, 0, cu], [0, fv, cv], [0, 0, 1]]
//!                fu = focalLengthU / 64 / b,  cu = centerPointU / 64 / b - fov_video.left
//!                fv = focalLengthV / 64 / b,  cv = centerPointV / 64 / b - fov_video.top
//! distortions  = [radialDistortion1, radialDistortion2, tangentalDistortion1, tangentalDistortion2] / 64 / b
//! M            = [[r11, r12, r13], [r21, r22, r23], [r31, r32, r33]],  T = (x, y, z) / 1000 m
//! R            = Rx(pi) M,  t = -Rx(pi) M T                 (world -> camera, Rx(pi) = diag(1, -1, -1))
//! ```
//!
//! `R` and `t` unfold pose2sim's steps: it reads `R_q = M^T` ("by-column to by-line"), turns the
//! camera-to-world pose into world-to-camera (`r = R_q^T = M`, `t = -r T`) and rotates the camera
//! by pi about its x axis (`rotate_cam(ang_x = pi)`: Qualisys' cameras look down their -z axis,
//! OpenCV's down +z). Only video cameras are kept (`model` = `Miqus Video`, `Miqus Video
//! UnderWater` or `none`), in the natural order of their serials, each named by its serial (the
//! table and the name pose2sim writes).

use std::cmp::Ordering;
use std::path::Path;

use crate::camera::{Camera, KeyNames};
use crate::data::formats::pose2sim::toml_calib::{TableCamera, M_TO_MM};
use crate::error::{Error, Result};

/// The camera models pose2sim converts (`read_qca`: the others are marker-only cameras).
pub const VIDEO_MODELS: [&str; 3] = ["Miqus Video", "Miqus Video UnderWater", "none"];

/// What errors call the parts of a Qualisys camera.
const KEYS: KeyNames = KeyNames {
    k: "intrinsic",
    r: "transform r11..r33",
    t: "transform x, y, z",
    dist: "intrinsic distortion",
};

/// Reads a Qualisys `.qca.txt` as pose2sim converts it (module docs), `binning` its binning
/// factor. Errors name the file, the camera (by serial) and the attribute.
pub fn read_qca(path: &Path, binning: f64) -> Result<Vec<TableCamera>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let doc = roxmltree::Document::parse(&text)
        .map_err(|e| Error::data(path, "(XML syntax)", e.to_string()))?;
    if !(binning.is_finite() && binning > 0.0) {
        return Err(Error::data(
            path,
            "binning_factor",
            format!("{binning}: must be a positive number"),
        ));
    }
    let cameras = doc
        .root_element()
        .children()
        .filter(|n| n.has_tag_name("cameras"))
        .flat_map(|n| n.children().filter(|c| c.has_tag_name("camera")))
        .collect::<Vec<_>>();
    let mut out = Vec::new();
    let mut models = Vec::new();
    for (i, cam) in cameras.iter().enumerate() {
        let model = cam.attribute("model").unwrap_or("(none given)");
        if !VIDEO_MODELS.contains(&model) {
            models.push(model.to_string());
            continue;
        }
        out.push(read_camera(path, i, cam, binning)?);
    }
    if out.is_empty() {
        return Err(Error::data(
            path,
            "cameras/camera.model",
            format!(
                "no video camera among {} cameras (models: {}); pose2sim converts only {}",
                cameras.len(),
                if models.is_empty() { "none".into() } else { models.join(", ") },
                VIDEO_MODELS.map(|m| format!("`{m}`")).join(", ")
            ),
        ));
    }
    out.sort_by(|a, b| natural_cmp(&a.table, &b.table));
    for w in out.windows(2) {
        if w[0].table == w[1].table {
            return Err(Error::data(
                path,
                "cameras/camera.serial",
                format!("two video cameras have the serial `{}`", w[0].table),
            ));
        }
    }
    Ok(out)
}

/// One video camera (module docs); `i` is its position in the file, for messages.
fn read_camera(path: &Path, i: usize, cam: &roxmltree::Node, b: f64) -> Result<TableCamera> {
    let serial = cam.attribute("serial").filter(|s| !s.trim().is_empty()).map(str::to_string);
    let who = serial
        .as_ref()
        .map_or_else(|| format!("cameras/camera[{i}]"), |s| format!("cameras/camera[serial={s}]"));
    let Some(serial) = serial else {
        return Err(Error::data(path, &who, "no `serial`: pose2sim names the camera by it"));
    };
    let child = |tag: &str| {
        cam.children()
            .find(|n| n.has_tag_name(tag))
            .ok_or_else(|| Error::data(path, format!("{who}/{tag}"), "missing"))
    };
    let num = |node: &roxmltree::Node, tag: &str, key: &str| -> Result<f64> {
        let field = format!("{who}/{tag}.{key}");
        let v = node.attribute(key).ok_or_else(|| Error::data(path, &field, "missing"))?;
        match v.trim().parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(x),
            _ => Err(Error::data(path, &field, format!("`{v}` is not a finite number"))),
        }
    };
    let fov = child("fov_video")?;
    let (left, right, top, bottom) = (
        num(&fov, "fov_video", "left")?,
        num(&fov, "fov_video", "right")?,
        num(&fov, "fov_video", "top")?,
        num(&fov, "fov_video", "bottom")?,
    );
    let size = [(right - left + 1.0) / b, (bottom - top + 1.0) / b];
    if size.iter().any(|s| *s < 1.0 || (s - s.round()).abs() > 1e-6) {
        return Err(Error::data(
            path,
            format!("{who}/fov_video"),
            format!(
                "image size {size:?} (binning factor {b}): expected whole positive pixel counts"
            ),
        ));
    }

    let intr = child("intrinsic")?;
    let q = |key: &str| num(&intr, "intrinsic", key).map(|v| v / 64.0 / b);
    let (fu, fv) = (q("focalLengthU")?, q("focalLengthV")?);
    let (cu, cv) = (q("centerPointU")? - left, q("centerPointV")? - top);
    let dist = [
        q("radialDistortion1")?,
        q("radialDistortion2")?,
        q("tangentalDistortion1")?,
        q("tangentalDistortion2")?,
        0.0,
    ];

    let tr = child("transform")?;
    let mut m = [[0.0f64; 3]; 3];
    for (r, row) in m.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            *v = num(&tr, "transform", &format!("r{}{}", r + 1, c + 1))?;
        }
    }
    let big_t = [
        num(&tr, "transform", "x")? / 1000.0,
        num(&tr, "transform", "y")? / 1000.0,
        num(&tr, "transform", "z")? / 1000.0,
    ];
    // R = Rx(pi) M: rows 2 and 3 of M change sign; t = -R T
    let flip = [1.0, -1.0, -1.0];
    let rot: [[f64; 3]; 3] = std::array::from_fn(|r| m[r].map(|v| v * flip[r]));
    let t: [f64; 3] = std::array::from_fn(|r| -(0..3).map(|c| rot[r][c] * big_t[c]).sum::<f64>());

    let f32s = |a: [[f64; 3]; 3]| a.map(|row| row.map(|v| v as f32));
    let k = [[fu, 0.0, cu], [0.0, fv, cv], [0.0, 0.0, 1.0]];
    let camera = Camera::from_rows(
        serial.clone(),
        f32s(k),
        f32s(rot),
        t.map(|v| v as f32 * M_TO_MM),
        dist.map(|v| v as f32),
        [size[0].round() as u32, size[1].round() as u32],
    );
    camera.validate_as(path, &who, &KEYS)?;
    Ok(TableCamera { table: serial, camera })
}

/// pose2sim's `natural_sort` order: names split into runs of digits (compared as numbers) and
/// of other characters (compared lower-cased), so `cam_2` comes before `cam_10`.
pub fn natural_cmp(a: &str, b: &str) -> Ordering {
    let (ka, kb) = (natural_key(a), natural_key(b));
    ka.cmp(&kb).then_with(|| a.cmp(b))
}

/// One run of a name for [`natural_cmp`]: text runs and digit runs alternate, starting with a
/// text run (possibly empty), as `re.split('([0-9]+)', name)` gives them.
#[derive(Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Run {
    Text(String),
    // (value without leading zeros, as a decimal string compared by length then digits)
    Number(usize, String),
}

fn natural_key(s: &str) -> Vec<Run> {
    let mut out = Vec::new();
    let mut rest = s;
    while !rest.is_empty() || out.is_empty() {
        let t = rest.find(|c: char| c.is_ascii_digit()).unwrap_or(rest.len());
        out.push(Run::Text(rest[..t].to_lowercase()));
        rest = &rest[t..];
        if rest.is_empty() {
            break;
        }
        let d = rest.find(|c: char| !c.is_ascii_digit()).unwrap_or(rest.len());
        let digits = rest[..d].trim_start_matches('0');
        out.push(Run::Number(digits.len(), digits.to_string()));
        rest = &rest[d..];
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn natural_order_reads_numbers_as_numbers() {
        let mut names = vec!["cam_10", "cam_2", "Cam_1", "cam_02b", "cam_01"];
        names.sort_by(|a, b| natural_cmp(a, b));
        assert_eq!(names, ["Cam_1", "cam_01", "cam_2", "cam_02b", "cam_10"]);
    }
}
