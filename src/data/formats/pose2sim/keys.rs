//! Which keys a pose2sim / anipose / caliscope calibration TOML may hold. Unknown keys are errors
//! that name the table and the key (as the config's are), so that a typo such as `fishye = true`
//! is not read as a standard lens; the keys these tools themselves write are accepted, and those
//! that carry no geometry are ignored. Read from their sources:
//!
//! - **pose2sim** (`Pose2Sim/calibration.py`, `toml_write`, and every `Utilities/calib_*_to_toml.py`
//!   converter): `[<camera>]` tables with `name`, `size`, `matrix`, `distortions`, `rotation`,
//!   `translation`, `fisheye`; then `[metadata]` with `adjusted`, `error`.
//! - **aniposelib** (`aniposelib/cameras.py`, `Camera.get_dict`, `FisheyeCamera.get_dict`,
//!   `CameraGroup.dump`): `[cam_N]` tables with the same six keys, plus `fisheye = true` for a
//!   fisheye camera only; `[metadata]` holds whatever the caller put there.
//! - **caliscope** (`caliscope/cameras/camera_array.py`): its aniposelib export
//!   (`to_aniposelib_toml`) writes the seven keys above and `[metadata]` `adjusted`, `error`; its own
//!   `camera_array.toml` (`to_toml`) nests the cameras as `[cameras.N]` with `cam_id`,
//!   `rotation_count`, `error`, `exposure`, `grid_count` (and reads `ignore`) beside the geometry,
//!   and no `name`: those bookkeeping keys are accepted in a camera table and ignored, and the
//!   nested layout is named in the error, since it needs exporting first.
//!
//! `[metadata]` is never read, so its keys are not checked.

use std::path::Path;

use crate::error::{Error, Result};

/// The keys of a camera table that mvlift reads (`fisheye` optional).
pub const CAMERA_KEYS: [&str; 7] =
    ["name", "size", "matrix", "distortions", "rotation", "translation", "fisheye"];

/// Keys caliscope writes in a camera table that carry no geometry: accepted and ignored.
pub const IGNORED_CAMERA_KEYS: [&str; 6] =
    ["cam_id", "rotation_count", "error", "exposure", "grid_count", "ignore"];

/// The table that is not a camera.
pub const METADATA: &str = "metadata";

/// Checks the top level of the file: only tables, and not caliscope's nested `[cameras.N]`.
pub fn check_top_level(path: &Path, root: &toml::Table) -> Result<()> {
    for (key, v) in root {
        let Some(t) = v.as_table() else {
            return Err(Error::data(path, key, format!("`{key} = {v}` at the top level: a calibration holds only camera tables ([cam_01], ...) and [metadata]")));
        };
        let nested = !t.contains_key("name")
            && !t.is_empty()
            && t.values().all(|c| c.as_table().is_some_and(|c| c.contains_key("matrix")));
        if nested {
            return Err(Error::data(
                path,
                format!("[{key}]"),
                format!("holds camera tables ([{key}.<id>]), as caliscope's own camera_array.toml does; export the calibration in the aniposelib format (caliscope's CameraArray.to_aniposelib_toml), which pose2sim reads too"),
            ));
        }
    }
    Ok(())
}

/// Checks a camera table's keys: each one mvlift reads or one the tools above write.
pub fn check_camera_keys(path: &Path, table: &str, t: &toml::Table) -> Result<()> {
    for key in t.keys() {
        if CAMERA_KEYS.contains(&key.as_str()) || IGNORED_CAMERA_KEYS.contains(&key.as_str()) {
            continue;
        }
        let hint = CAMERA_KEYS
            .iter()
            .find(|k| edit_distance(k, key) <= 2)
            .map_or(String::new(), |k| format!(" (did you mean `{k}`?)"));
        return Err(Error::data(
            path,
            format!("[{table}].{key}"),
            format!(
                "unknown key{hint}; a camera table holds {} (and caliscope's {}, ignored)",
                CAMERA_KEYS.join(", "),
                IGNORED_CAMERA_KEYS.join(", ")
            ),
        ));
    }
    Ok(())
}

/// Levenshtein distance of two short ASCII keys.
fn edit_distance(a: &str, b: &str) -> usize {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, &ca) in a.iter().enumerate() {
        let mut row = vec![i + 1; b.len() + 1];
        for (j, &cb) in b.iter().enumerate() {
            row[j + 1] = (prev[j] + usize::from(ca != cb)).min(prev[j + 1] + 1).min(row[j] + 1);
        }
        prev = row;
    }
    prev[b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn typos_are_near_their_key() {
        assert_eq!(edit_distance("fishye", "fisheye"), 1);
        assert_eq!(edit_distance("matrx", "matrix"), 1);
        assert_eq!(edit_distance("fisheye", "fisheye"), 0);
        assert!(edit_distance("translation", "rotation") > 2);
    }
}
