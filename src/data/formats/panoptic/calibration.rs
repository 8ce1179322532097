//! Panoptic calibration files (`calibration_<seq>.json`) and which of their cameras a run uses.
//!
//! `cameras[]` holds `name`, `type`, `resolution`, `K` (3 x 3), `distCoef` (`k1, k2, p1, p2, k3`),
//! `R` (3 x 3) and `t` (3 x 1, cm, `x_cam = R X + t`); only HD cameras are used.

use serde::{Deserialize, Serialize};
use std::path::Path;

use crate::camera::Camera;
use crate::data::formats::json::json_error;
use crate::data::formats::panoptic::truth3d::CM_TO_MM;
use crate::error::{Error, Result};

/// Which cameras to use.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum CameraSelection {
    /// Every camera of a type (`"hd"`).
    Kind(CameraKind),
    /// These HD cameras by name (`["00_03", "00_07"]`).
    Names(Vec<String>),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CameraKind {
    Hd,
}

impl Default for CameraSelection {
    fn default() -> Self {
        CameraSelection::Kind(CameraKind::Hd)
    }
}

impl CameraSelection {
    /// Number of cameras named; `None` for every HD camera.
    pub fn count(&self) -> Option<usize> {
        match self {
            CameraSelection::Kind(_) => None,
            CameraSelection::Names(names) => Some(names.len()),
        }
    }

    /// Checks a list of names: none empty, none twice, at least two (multi-view needs two).
    /// `key` names the setting in the error (`data.cameras`).
    pub fn check(&self, key: &str) -> Result<()> {
        let CameraSelection::Names(names) = self else { return Ok(()) };
        let bad = |msg: String| Err(Error::Config { key: key.into(), msg });
        for (i, name) in names.iter().enumerate() {
            if name.trim().is_empty() {
                return bad("holds an empty camera name".into());
            }
            if names[..i].contains(name) {
                return bad(format!("camera `{name}` is listed twice"));
            }
        }
        if names.len() < 2 {
            return bad(format!("names {} camera(s); multi-view needs at least 2", names.len()));
        }
        Ok(())
    }
}

impl std::str::FromStr for CameraSelection {
    type Err = Error;
    /// `"hd"`, or a comma-separated list of camera names.
    fn from_str(s: &str) -> Result<Self> {
        if s == "hd" {
            return Ok(CameraSelection::default());
        }
        let names: Vec<String> =
            s.split(',').map(|n| n.trim().to_string()).filter(|n| !n.is_empty()).collect();
        if names.is_empty() {
            return Err(Error::Config {
                key: "cameras".into(),
                msg: format!("`{s}`: expected \"hd\" or camera names like \"00_03,00_07\""),
            });
        }
        Ok(CameraSelection::Names(names))
    }
}

/// One camera of a calibration file as written (the fields [`read_calibration`] reads, and the
/// panel and node Panoptic numbers its cameras by).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CameraOut {
    pub name: String,
    #[serde(rename = "type")]
    pub kind: String,
    pub resolution: [u32; 2],
    pub panel: u32,
    pub node: u32,
    #[serde(rename = "K")]
    pub k: [[f64; 3]; 3],
    #[serde(rename = "distCoef")]
    pub dist: [f64; 5],
    #[serde(rename = "R")]
    pub r: [[f64; 3]; 3],
    /// cm, as a 3 x 1 list.
    pub t: [[f64; 1]; 3],
}

#[derive(Serialize)]
struct CalibrationOut<'a> {
    #[serde(rename = "calibDataSource")]
    source: &'a str,
    cameras: &'a [CameraOut],
}

/// The text of a `calibration_<seq>.json` holding `cameras`, `source` its `calibDataSource`: the
/// one writer of the format.
pub fn calibration_text(source: &str, cameras: &[CameraOut]) -> String {
    serde_json::to_string(&CalibrationOut { source, cameras }).expect("numbers serialise") + "\n"
}

/// Reads a Panoptic calibration file, keeps the selected cameras (in file order), converts `t`
/// to mm and validates each camera.
pub fn read_calibration(path: &Path, select: &CameraSelection) -> Result<Vec<Camera>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let root: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| json_error(path, &text, &e, "cameras"))?;
    let list = root
        .get("cameras")
        .and_then(|c| c.as_array())
        .ok_or_else(|| Error::data(path, "cameras", "missing or not a list"))?;
    let mut cameras = Vec::new();
    for (i, c) in list.iter().enumerate() {
        let field = |f: &str| format!("cameras[{i}].{f}");
        let name = c
            .get("name")
            .and_then(|v| v.as_str())
            .ok_or_else(|| Error::data(path, field("name"), "missing or not a string"))?;
        let kind = c
            .get("type")
            .and_then(|v| v.as_str())
            .ok_or_else(|| Error::data(path, field("type"), "missing or not a string"))?;
        let wanted = match select {
            CameraSelection::Kind(CameraKind::Hd) => kind == "hd",
            CameraSelection::Names(names) => kind == "hd" && names.iter().any(|n| n == name),
        };
        if !wanted {
            continue;
        }
        let k = numbers(c, "K", 9, path, &field("K"))?;
        let r = numbers(c, "R", 9, path, &field("R"))?;
        let t = numbers(c, "t", 3, path, &field("t"))?;
        let d = numbers(c, "distCoef", 0, path, &field("distCoef"))?;
        if d.len() != 5 && d.len() != 4 {
            return Err(Error::data(
                path,
                field("distCoef"),
                format!("{} numbers; expected 5 (k1, k2, p1, p2, k3)", d.len()),
            ));
        }
        let res = numbers(c, "resolution", 2, path, &field("resolution"))?;
        let rows = |m: &[f64]| {
            [[m[0], m[1], m[2]], [m[3], m[4], m[5]], [m[6], m[7], m[8]]]
                .map(|r| r.map(|v| v as f32))
        };
        let mut dist = [0.0f32; 5];
        for (o, v) in dist.iter_mut().zip(&d) {
            *o = *v as f32;
        }
        let cam = Camera::from_rows(
            name,
            rows(&k),
            rows(&r),
            [t[0] as f32 * CM_TO_MM, t[1] as f32 * CM_TO_MM, t[2] as f32 * CM_TO_MM],
            dist,
            [res[0].max(0.0) as u32, res[1].max(0.0) as u32],
        );
        cam.validate(path, &format!("cameras[{i}]"))?;
        cameras.push(cam);
    }
    if let CameraSelection::Names(names) = select {
        for n in names {
            if !cameras.iter().any(|c| &c.name == n) {
                return Err(Error::data(path, "cameras", format!("no HD camera named `{n}`")));
            }
        }
    }
    if cameras.is_empty() {
        return Err(Error::data(path, "cameras", "no HD camera (type \"hd\") in the calibration"));
    }
    Ok(cameras)
}

/// The numbers of `obj[key]`, flattening nested lists (`t` is written `[[x], [y], [z]]`);
/// `expect` = 0 accepts any count.
fn numbers(
    obj: &serde_json::Value,
    key: &str,
    expect: usize,
    path: &Path,
    field: &str,
) -> Result<Vec<f64>> {
    fn flatten(v: &serde_json::Value, out: &mut Vec<f64>) -> bool {
        match v {
            serde_json::Value::Array(a) => a.iter().all(|x| flatten(x, out)),
            serde_json::Value::Number(n) => n.as_f64().map(|x| out.push(x)).is_some(),
            _ => false,
        }
    }
    let v = obj.get(key).ok_or_else(|| Error::data(path, field, "missing"))?;
    let mut out = Vec::new();
    if !flatten(v, &mut out) {
        return Err(Error::data(path, field, "expected numbers (a list, possibly nested)"));
    }
    if expect != 0 && out.len() != expect {
        return Err(Error::data(path, field, format!("{} numbers; expected {expect}", out.len())));
    }
    if out.iter().any(|x| !x.is_finite()) {
        return Err(Error::data(path, field, "non-finite value"));
    }
    Ok(out)
}
