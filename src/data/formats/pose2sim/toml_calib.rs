//! pose2sim / anipose calibration files (`calibration/*.toml`; the two tools share the format).
//!
//! One table per camera (`[cam_01]`, ...); a `[metadata]` table, when present, is not a camera.
//! Each camera table holds:
//! ```text
//! name         = "cam01"
//! size         = [w, h]                  pixels
//! matrix       = [[fx, s, cx], [0, fy, cy], [0, 0, 1]]
//! distortions  = [k1, k2, p1, p2(, k3)]  OpenCV; [k1, k2, k3, k4] when fisheye = true
//! rotation     = [rx, ry, rz]            Rodrigues vector, world -> camera
//! translation  = [tx, ty, tz]            metres, world -> camera: x_cam = R X + t
//! fisheye      = false                   optional (aniposelib writes it only for fisheye lenses)
//! ```
//! Any other key is an error naming it, except the bookkeeping keys these tools write
//! ([`crate::data::formats::pose2sim::keys`] lists them, with where each tool writes them). Metres become
//! millimetres, mvlift's unit.

use glam::DVec3;
use std::path::Path;

use crate::camera::{Camera, KeyNames};
use crate::data::formats::pose2sim::keys;
use crate::error::{Error, Result};

/// pose2sim and anipose write translations in metres; mvlift works in millimetres.
pub const M_TO_MM: f32 = 1000.0;

/// A camera read from a calibration table, with the table's name (`cam_01`).
#[derive(Debug, Clone, PartialEq)]
pub struct TableCamera {
    pub table: String,
    pub camera: Camera,
}

/// Reads a pose2sim / anipose calibration, cameras in the file's order (the order pose2sim pairs
/// them with the camera folders: `computeP` in `Pose2Sim/common.py` iterates the TOML's keys),
/// each validated as a Panoptic camera is. Errors name the file, the table and the key
/// (`[cam_02].matrix`).
pub fn read_toml_calibration(path: &Path) -> Result<Vec<TableCamera>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let root: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| Error::data(path, "(TOML syntax)", e.to_string()))?;
    keys::check_top_level(path, &root)?;
    // the file's order (toml's `preserve_order`), not sorted: anipose's [cam_10] follows [cam_9]
    let tables: Vec<(&String, &toml::Table)> = root
        .iter()
        .filter(|(key, _)| key.as_str() != keys::METADATA)
        .filter_map(|(key, v)| v.as_table().map(|t| (key, t)))
        .collect();
    let mut cameras: Vec<TableCamera> = Vec::with_capacity(tables.len());
    for (table, t) in tables {
        let camera = read_camera(path, table, t)?;
        if let Some(other) = cameras.iter().find(|c| c.camera.name == camera.name) {
            return Err(Error::data(
                path,
                format!("[{table}].name"),
                format!("`{}` is also the name of [{}]", camera.name, other.table),
            ));
        }
        cameras.push(TableCamera { table: table.clone(), camera });
    }
    if cameras.is_empty() {
        return Err(Error::data(
            path,
            "(tables)",
            "no camera table (only [metadata] or nothing); expected [cam_01], [cam_02], ...",
        ));
    }
    Ok(cameras)
}

/// One camera table.
fn read_camera(path: &Path, table: &str, t: &toml::Table) -> Result<Camera> {
    let field = |key: &str| format!("[{table}].{key}");
    keys::check_camera_keys(path, table, t)?;
    let name = match t.get("name") {
        Some(toml::Value::String(s)) if !s.trim().is_empty() => s.clone(),
        Some(_) => return Err(Error::data(path, field("name"), "not a non-empty string")),
        None => return Err(Error::data(path, field("name"), "missing")),
    };
    let size = numbers(path, table, t, "size", &[2])?;
    if size.iter().any(|&v| v < 1.0 || v.fract() != 0.0) {
        return Err(Error::data(
            path,
            field("size"),
            format!("{size:?}: expected whole positive pixel counts [width, height]"),
        ));
    }
    let k = matrix3(path, table, t)?;
    let fisheye = match t.get("fisheye") {
        None => false,
        Some(toml::Value::Boolean(b)) => *b,
        Some(v) => {
            return Err(Error::data(path, field("fisheye"), format!("`{v}` is not true or false")))
        }
    };
    let d = numbers(path, table, t, "distortions", if fisheye { &[4] } else { &[4, 5] })?;
    let rot = numbers(path, table, t, "rotation", &[3])?;
    let tr = numbers(path, table, t, "translation", &[3])?;
    let r = rodrigues(DVec3::new(rot[0], rot[1], rot[2]));
    let mut dist = [0.0f32; 5];
    for (o, v) in dist.iter_mut().zip(&d) {
        *o = *v as f32;
    }
    let f32s = |m: [[f64; 3]; 3]| m.map(|row| row.map(|v| v as f32));
    let translation = [tr[0], tr[1], tr[2]].map(|v| v as f32 * M_TO_MM);
    let mut cam = Camera::from_rows(
        name,
        f32s(k),
        f32s(r),
        translation,
        dist,
        [size[0] as u32, size[1] as u32],
    );
    if fisheye {
        cam = cam.with_fisheye();
    }
    cam.validate_as(path, &format!("[{table}]"), &KeyNames::POSE2SIM)?;
    Ok(cam)
}

/// The numbers of `t[key]`, a flat list whose length is one of `lens`; integers accepted
/// (TOML writes `1920` and `1920.0` alike), non-finite values (`nan`, `inf` are valid TOML) not.
fn numbers(
    path: &Path,
    table: &str,
    t: &toml::Table,
    key: &str,
    lens: &[usize],
) -> Result<Vec<f64>> {
    let field = format!("[{table}].{key}");
    let v = t.get(key).ok_or_else(|| Error::data(path, &field, "missing"))?;
    let list = v
        .as_array()
        .ok_or_else(|| Error::data(path, &field, format!("`{v}` is not a list of numbers")))?;
    let out = list
        .iter()
        .map(|x| match x {
            toml::Value::Float(f) => Some(*f),
            toml::Value::Integer(i) => Some(*i as f64),
            _ => None,
        })
        .collect::<Option<Vec<f64>>>()
        .ok_or_else(|| Error::data(path, &field, format!("`{v}` is not a flat list of numbers")))?;
    if !lens.contains(&out.len()) {
        let want = lens.iter().map(|n| n.to_string()).collect::<Vec<_>>().join(" or ");
        return Err(Error::data(path, &field, format!("{} numbers; expected {want}", out.len())));
    }
    if out.iter().any(|x| !x.is_finite()) {
        return Err(Error::data(path, &field, format!("non-finite value in {out:?}")));
    }
    Ok(out)
}

/// `matrix`: exactly three rows of three numbers.
fn matrix3(path: &Path, table: &str, t: &toml::Table) -> Result<[[f64; 3]; 3]> {
    let field = format!("[{table}].matrix");
    let shape_err = || {
        Error::data(
            path,
            &field,
            "expected 3 rows of 3 numbers, [[fx, s, cx], [0, fy, cy], [0, 0, 1]]",
        )
    };
    let rows = t
        .get("matrix")
        .ok_or_else(|| Error::data(path, &field, "missing"))?
        .as_array()
        .ok_or_else(shape_err)?;
    if rows.len() != 3 {
        return Err(shape_err());
    }
    let mut k = [[0.0; 3]; 3];
    for (i, row) in rows.iter().enumerate() {
        let row = row.as_array().filter(|r| r.len() == 3).ok_or_else(shape_err)?;
        for (j, x) in row.iter().enumerate() {
            k[i][j] = match x {
                toml::Value::Float(f) => *f,
                toml::Value::Integer(n) => *n as f64,
                _ => return Err(shape_err()),
            };
            if !k[i][j].is_finite() {
                return Err(Error::data(path, &field, format!("non-finite value in row {i}")));
            }
        }
    }
    Ok(k)
}

/// Rotation matrix (row-major) of a Rodrigues vector `w` (axis times angle, radians), as
/// `cv::Rodrigues`: `R = I + sin(a) [u]x + (1 - cos(a)) [u]x^2` with `a = |w|`, `u = w / a`.
pub fn rodrigues(w: DVec3) -> [[f64; 3]; 3] {
    let a = w.length();
    if a < 1e-12 {
        // first order: I + [w]x (exact to rounding at this angle)
        return [[1.0, -w.z, w.y], [w.z, 1.0, -w.x], [-w.y, w.x, 1.0]];
    }
    let u = w / a;
    let (s, c) = a.sin_cos();
    let v = 1.0 - c;
    [
        [c + u.x * u.x * v, u.x * u.y * v - u.z * s, u.x * u.z * v + u.y * s],
        [u.y * u.x * v + u.z * s, c + u.y * u.y * v, u.y * u.z * v - u.x * s],
        [u.z * u.x * v - u.y * s, u.z * u.y * v + u.x * s, c + u.z * u.z * v],
    ]
}

/// Rodrigues vector of a rotation matrix (row-major), the inverse of [`rodrigues`] (angle in
/// `[0, pi]`); `mvlift synth --layout pose2sim` writes calibrations with it.
pub fn rotation_vector(r: [[f64; 3]; 3]) -> DVec3 {
    let cos = ((r[0][0] + r[1][1] + r[2][2] - 1.0) / 2.0).clamp(-1.0, 1.0);
    let a = cos.acos();
    let skew = DVec3::new(r[2][1] - r[1][2], r[0][2] - r[2][0], r[1][0] - r[0][1]);
    if a < 1e-8 {
        return skew / 2.0;
    }
    if a < std::f64::consts::PI - 1e-3 {
        return skew * (a / (2.0 * a.sin()));
    }
    // near pi the skew part vanishes: the axis comes from the symmetric part,
    // (R + R^T) / 2 = cos I + (1 - cos) u u^T, its largest diagonal entry fixing the signs of the
    // others, and the (small) skew part the overall sign
    let b = |i: usize, j: usize| {
        ((r[i][j] + r[j][i]) / 2.0 - if i == j { cos } else { 0.0 }) / (1.0 - cos)
    };
    let m = (0..3).max_by(|&i, &j| b(i, i).total_cmp(&b(j, j))).unwrap_or(0);
    let um = b(m, m).max(0.0).sqrt();
    let mut u = DVec3::new(b(m, 0), b(m, 1), b(m, 2)) / um;
    u[m] = um;
    if u.dot(skew) < 0.0 {
        u = -u;
    }
    u.normalize() * a
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_vector_inverts_rodrigues_at_every_angle() {
        for (i, w) in [
            DVec3::ZERO,
            DVec3::new(1e-10, 0.0, 0.0),
            DVec3::new(0.1, -0.2, 0.3),
            DVec3::new(-1.2, 0.4, 2.0),
            DVec3::new(0.0, std::f64::consts::PI - 1e-4, 0.0),
            DVec3::new(1.0, 2.0, -2.0).normalize() * (std::f64::consts::PI - 1e-6),
        ]
        .into_iter()
        .enumerate()
        {
            let back = rodrigues(rotation_vector(rodrigues(w)));
            let r = rodrigues(w);
            let err =
                (0..9).map(|k| (back[k / 3][k % 3] - r[k / 3][k % 3]).abs()).fold(0.0, f64::max);
            assert!(err < 1e-9, "case {i}: {w} -> max |dR| {err}");
        }
    }
}
