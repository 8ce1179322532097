//! TRC files (OpenSim's marker trajectories), laid out as pose2sim 0.8 writes them (`make_trc` in
//! `Pose2Sim/triangulation.py`): five tab-separated header lines, then one row per frame,
//! `Frame#` counting from 1, `Time = Frame# / rate`, then X, Y, Z of each marker in metres.
//! Missing markers are empty fields, as pandas writes NaN, and frames from the first to the last
//! triangulated one are all listed (OpenSim wants an even time base), the untriangulated ones
//! empty. The third line's `OrigDataStartFrame` and `OrigNumFrames` are pose2sim's
//! `f_range[0]` and `f_range[1]`: the first frame's number and one past the last's.
//!
//! [`read_trc`] reads such a file back (for `mvlift view`). One file is one person's
//! [`MarkerTrack`]: [`MarkerTrack::from_poses`] takes that person's triangulated poses (loaded
//! with the detector's markers, [`crate::data::formats::pose2sim::markers`]), and a caller with
//! several people builds one track, and writes one file, per person.
//!
//! Axes: the calibration's world frame as it is; with `y_up`, pose2sim's `zup2yup` permutation
//! for OpenSim (Y up): `(X, Y, Z)_trc = (Y, Z, X)_world`, a cyclic permutation, so a right-handed
//! frame stays right-handed.

use std::fmt::Write as _;

use glam::Vec3;

use crate::data::formats::pose2sim::markers::TrcMarkers;
use crate::data::frame::Pose3d;

/// mvlift's millimetres to TRC's metres.
const MM_TO_M: f64 = 1e-3;

/// One person's marker trajectories: names, and per frame number each marker's world position
/// (mm) or `None` where it is missing.
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerTrack {
    pub names: Vec<String>,
    /// In increasing frame number; each `(frame, positions)` holds one entry per name.
    pub frames: Vec<(u32, Vec<Option<Vec3>>)>,
}

impl MarkerTrack {
    /// The markers `markers` of the triangulated poses `poses` (frame number, pose with the
    /// slots `markers` names), in frame order.
    pub fn from_poses<'a>(
        markers: &TrcMarkers,
        poses: impl IntoIterator<Item = (u32, &'a Pose3d)>,
    ) -> Self {
        let mut frames: Vec<(u32, Vec<Option<Vec3>>)> = poses
            .into_iter()
            .map(|(n, p)| {
                (n, markers.slots.iter().map(|&s| p.has(s).then(|| p.joints[s])).collect())
            })
            .collect();
        frames.sort_by_key(|f| f.0);
        MarkerTrack { names: markers.names.clone(), frames }
    }
}

/// The TRC text of one track; `fps` the frame rate, `file_name` what the first header line names.
pub fn trc_text(track: &MarkerTrack, fps: f64, y_up: bool, file_name: &str) -> String {
    let (first, last) = match (track.frames.first(), track.frames.last()) {
        (Some(a), Some(b)) => (a.0, b.0),
        _ => (0, 0),
    };
    let rows = if track.frames.is_empty() { 0 } else { (last - first + 1) as usize };
    let markers = &track.names;
    let mut s = format!("PathFileType\t4\t(X/Y/Z)\t{file_name}\n");
    s += "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n";
    let _ = writeln!(
        s,
        "{fps}\t{fps}\t{rows}\t{}\tm\t{fps}\t{first}\t{}",
        markers.len(),
        first as usize + rows
    );
    let _ = writeln!(s, "Frame#\tTime\t{}\t\t", markers.join("\t\t\t"));
    let axes: Vec<String> = (1..=markers.len()).map(|i| format!("X{i}\tY{i}\tZ{i}")).collect();
    let _ = writeln!(s, "\t\t{}", axes.join("\t"));
    let mut next = track.frames.iter().peekable();
    for (row, n) in (first..first + rows as u32).enumerate() {
        // pose2sim: `Q.index = range(0, f_range[1] - f_range[0]) + 1`, `t = Q.index / frame_rate`
        let frame_no = row + 1;
        let _ = write!(s, "{frame_no}\t{:.6}", frame_no as f64 / fps);
        let pose = next.next_if(|(m, _)| *m == n).map(|(_, p)| p);
        for j in 0..markers.len() {
            match pose.and_then(|p| p[j]) {
                Some(x) => {
                    let x = x.as_dvec3() * MM_TO_M;
                    let v = if y_up { [x.y, x.z, x.x] } else { x.to_array() };
                    let _ = write!(s, "\t{:.6}\t{:.6}\t{:.6}", v[0], v[1], v[2]);
                }
                None => s += "\t\t\t",
            }
        }
        s.push('\n');
    }
    s
}

/// A TRC file read back ([`read_trc`]): its markers' track and its `DataRate`.
#[derive(Debug, Clone, PartialEq)]
pub struct TrcFile {
    pub track: MarkerTrack,
    /// Frames per second (`DataRate`).
    pub rate: f64,
}

/// Reads a TRC file as [`trc_text`] and pose2sim write it: the header's `DataRate`, `Units` (m,
/// cm or mm) and `OrigDataStartFrame` (the first row's frame number; 1 without it), the marker
/// names of the fourth line, then one row per frame whose empty fields are missing markers.
/// Blank lines are skipped; positions come out in mm, axes as the file has them.
pub fn read_trc(path: &std::path::Path) -> crate::Result<TrcFile> {
    use crate::error::Error;
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let bad = |line: usize, msg: String| Error::data(path, format!("line {line}"), msg);
    let lines: Vec<(usize, &str)> = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l))
        .filter(|(_, l)| !l.trim().is_empty())
        .collect();
    if lines.len() < 5 || !lines[0].1.starts_with("PathFileType") {
        return Err(bad(
            1,
            "not a TRC file: expected `PathFileType` and four more header lines".into(),
        ));
    }
    let keys: Vec<&str> = lines[1].1.split('\t').map(str::trim).collect();
    let values: Vec<&str> = lines[2].1.split('\t').map(str::trim).collect();
    let value =
        |key: &str| keys.iter().position(|k| *k == key).and_then(|i| values.get(i).copied());
    let rate: f64 = value("DataRate")
        .and_then(|v| v.parse().ok())
        .filter(|r: &f64| r.is_finite() && *r > 0.0)
        .ok_or_else(|| bad(lines[2].0, "no positive DataRate".into()))?;
    let scale = match value("Units").unwrap_or("m") {
        "m" => 1000.0,
        "cm" => 10.0,
        "mm" => 1.0,
        u => return Err(bad(lines[2].0, format!("Units `{u}`: expected m, cm or mm"))),
    };
    let start: u32 = match value("OrigDataStartFrame") {
        Some(v) => v.parse().map_err(|_| {
            bad(lines[2].0, format!("OrigDataStartFrame `{v}` is not a frame number"))
        })?,
        None => 1,
    };
    let names: Vec<String> = lines[3]
        .1
        .split('\t')
        .skip(2)
        .map(str::trim)
        .filter(|n| !n.is_empty())
        .map(String::from)
        .collect();
    if names.is_empty() {
        return Err(bad(lines[3].0, "no marker names after `Frame#` and `Time`".into()));
    }
    let mut frames = Vec::new();
    for &(no, line) in &lines[5..] {
        let fields: Vec<&str> = line.split('\t').map(str::trim).collect();
        let row: u32 = fields[0]
            .parse()
            .map_err(|_| bad(no, format!("`{}` is not a frame number", fields[0])))?;
        let mut markers = Vec::with_capacity(names.len());
        for m in 0..names.len() {
            let xyz: Vec<&str> =
                (0..3).map(|k| fields.get(2 + 3 * m + k).copied().unwrap_or("")).collect();
            if xyz.iter().all(|f| f.is_empty() || f.eq_ignore_ascii_case("nan")) {
                markers.push(None);
                continue;
            }
            let mut v = [0.0f64; 3];
            for (k, f) in xyz.iter().enumerate() {
                v[k] = f.parse().ok().filter(|x: &f64| x.is_finite()).ok_or_else(|| {
                    bad(no, format!("marker `{}`: `{f}` is not a finite number", names[m]))
                })?;
            }
            markers.push(Some(glam::DVec3::from_array(v).as_vec3() * scale as f32));
        }
        if row == 0 {
            return Err(bad(no, "Frame# counts from 1".into()));
        }
        frames.push((start + row - 1, markers));
    }
    Ok(TrcFile { track: MarkerTrack { names, frames }, rate })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trc_matches_pose2sim_layout_by_hand() {
        let track = MarkerTrack {
            names: vec!["Nose".to_string(), "Neck".to_string()],
            frames: vec![
                (
                    4,
                    vec![
                        Some(Vec3::new(1000.0, 2000.0, 3000.0)),
                        Some(Vec3::new(-500.0, 0.0, 250.0)),
                    ],
                ),
                (6, vec![Some(Vec3::new(10.0, 20.0, 30.0)), None]),
            ],
        };
        let text = trc_text(&track, 50.0, false, "t.trc");
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "PathFileType\t4\t(X/Y/Z)\tt.trc");
        assert_eq!(
            lines[2], "50\t50\t3\t2\tm\t50\t4\t7",
            "OrigDataStartFrame 4, OrigNumFrames = f_range[1] = 4 + 3"
        );
        assert_eq!(lines[3], "Frame#\tTime\tNose\t\t\tNeck\t\t");
        assert_eq!(lines[4], "\t\tX1\tY1\tZ1\tX2\tY2\tZ2");
        assert_eq!(
            lines[5], "1\t0.020000\t1.000000\t2.000000\t3.000000\t-0.500000\t0.000000\t0.250000",
            "Frame# 1 at 1 / rate"
        );
        assert_eq!(lines[6], "2\t0.040000\t\t\t\t\t\t", "frame 5 was not triangulated: empty");
        assert_eq!(
            lines[7], "3\t0.060000\t0.010000\t0.020000\t0.030000\t\t\t",
            "missing marker: empty"
        );
        // Y up: (X, Y, Z) = (Y, Z, X) of the world, as pose2sim's zup2yup
        let up = trc_text(&track, 50.0, true, "t.trc");
        assert!(
            up.lines().nth(5).unwrap().starts_with("1\t0.020000\t2.000000\t3.000000\t1.000000\t"),
            "{up}"
        );
    }

    #[test]
    fn a_written_track_reads_back() {
        let track = MarkerTrack {
            names: vec!["Nose".to_string(), "Neck".to_string()],
            frames: vec![
                (4, vec![Some(Vec3::new(1000.0, 2000.0, 3000.0)), None]),
                (6, vec![Some(Vec3::new(10.0, 20.0, 30.0)), Some(Vec3::new(-500.0, 0.0, 250.0))]),
            ],
        };
        let dir = std::env::temp_dir().join(format!("mvlift-trc-read-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("t.trc");
        std::fs::write(&path, trc_text(&track, 50.0, false, "t.trc")).unwrap();
        let back = read_trc(&path).unwrap();
        assert_eq!(back.rate, 50.0);
        assert_eq!(back.track.names, track.names);
        // frame 5 is an empty row: every marker missing
        let numbers: Vec<u32> = back.track.frames.iter().map(|f| f.0).collect();
        assert_eq!(numbers, [4, 5, 6]);
        assert_eq!(back.track.frames[1].1, vec![None, None]);
        for (want, got) in
            [(&track.frames[0], &back.track.frames[0]), (&track.frames[1], &back.track.frames[2])]
        {
            for (a, b) in want.1.iter().zip(&got.1) {
                match (a, b) {
                    (Some(a), Some(b)) => assert!((*a - *b).length() < 1e-3, "{a} {b}"),
                    (a, b) => assert_eq!(a.is_some(), b.is_some()),
                }
            }
        }
        std::fs::write(&path, "hello\n").unwrap();
        assert!(read_trc(&path).unwrap_err().to_string().contains("not a TRC file"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
