//! TRC files (OpenSim's marker trajectories) of a triangulated sequence, laid out as pose2sim
//! writes them: five tab-separated header lines, then one row per frame (`Frame#`, `Time`, then
//! X, Y, Z of each marker in metres). Missing joints are empty fields, as pandas writes NaN, and
//! frames from the first to the last triangulated one are all listed (OpenSim wants an even time
//! base), the untriangulated ones empty.
//!
//! Axes: the calibration's world frame as it is; with `y_up`, pose2sim's `zup2yup` permutation
//! for OpenSim (Y up): `(X, Y, Z)_trc = (Y, Z, X)_world`, a cyclic permutation, so a right-handed
//! frame stays right-handed.

use std::fmt::Write as _;

use crate::data::frame::Sequence;

/// mvlift's millimetres to TRC's metres.
const MM_TO_M: f64 = 1e-3;

/// The TRC text of `seq`'s triangulated poses; `markers` are the joint names, `fps` the frame
/// rate, `file_name` what the first header line names.
pub fn trc_text(seq: &Sequence, markers: &[String], fps: f64, y_up: bool, file_name: &str) -> String {
    let posed: Vec<_> = seq.frames.iter().filter_map(|f| f.triangulated.as_ref().map(|p| (f.frame, p))).collect();
    let (first, last) = match (posed.first(), posed.last()) {
        (Some(a), Some(b)) => (a.0, b.0),
        _ => (0, 0),
    };
    let rows = if posed.is_empty() { 0 } else { (last - first + 1) as usize };
    let mut s = format!("PathFileType\t4\t(X/Y/Z)\t{file_name}\n");
    s += "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n";
    let _ = writeln!(s, "{fps}\t{fps}\t{rows}\t{}\tm\t{fps}\t{first}\t{rows}", markers.len());
    let _ = writeln!(s, "Frame#\tTime\t{}\t\t", markers.join("\t\t\t"));
    let axes: Vec<String> = (1..=markers.len()).map(|i| format!("X{i}\tY{i}\tZ{i}")).collect();
    let _ = writeln!(s, "\t\t{}", axes.join("\t"));
    let mut next = posed.iter().peekable();
    for n in first..first + rows as u32 {
        let _ = write!(s, "{n}\t{:.6}", (n - first) as f64 / fps);
        let pose = next.next_if(|(m, _)| *m == n).map(|(_, p)| *p);
        for j in 0..markers.len() {
            match pose.filter(|p| p.weight[j] > 0.0) {
                Some(p) => {
                    let x = p.joints[j].as_dvec3() * MM_TO_M;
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::frame::{MultiViewFrame, Pose3d};
    use glam::Vec3;

    fn frame(n: u32, joints: Option<[Vec3; 2]>) -> MultiViewFrame {
        let triangulated = joints.map(|j| {
            let mut p = Pose3d::missing(2);
            p.joints.copy_from_slice(&j);
            p.weight = vec![1.0, if j[1] == Vec3::ZERO { 0.0 } else { 1.0 }];
            p
        });
        MultiViewFrame { frame: n, person: 0, views: Vec::new(), truth: None, truth_id: None, triangulated }
    }

    #[test]
    fn trc_matches_pose2sim_layout_by_hand() {
        let seq = Sequence {
            name: "t".into(),
            cameras: Vec::new(),
            frames: vec![
                frame(4, Some([Vec3::new(1000.0, 2000.0, 3000.0), Vec3::new(-500.0, 0.0, 250.0)])),
                frame(6, Some([Vec3::new(10.0, 20.0, 30.0), Vec3::ZERO])),
            ],
        };
        let names = vec!["Nose".to_string(), "Neck".to_string()];
        let text = trc_text(&seq, &names, 50.0, false, "t.trc");
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "PathFileType\t4\t(X/Y/Z)\tt.trc");
        assert_eq!(lines[2], "50\t50\t3\t2\tm\t50\t4\t3");
        assert_eq!(lines[3], "Frame#\tTime\tNose\t\t\tNeck\t\t");
        assert_eq!(lines[4], "\t\tX1\tY1\tZ1\tX2\tY2\tZ2");
        assert_eq!(lines[5], "4\t0.000000\t1.000000\t2.000000\t3.000000\t-0.500000\t0.000000\t0.250000");
        assert_eq!(lines[6], "5\t0.020000\t\t\t\t\t\t", "frame 5 was not triangulated: empty");
        assert_eq!(lines[7], "6\t0.040000\t0.010000\t0.020000\t0.030000\t\t\t", "missing joint: empty");
        // Y up: (X, Y, Z) = (Y, Z, X) of the world, as pose2sim's zup2yup
        let up = trc_text(&seq, &names, 50.0, true, "t.trc");
        assert!(up.lines().nth(5).unwrap().starts_with("4\t0.000000\t2.000000\t3.000000\t1.000000\t"), "{up}");
    }
}
