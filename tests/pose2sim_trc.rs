//! TRC for OpenSim: `mvlift triangulate --format trc` on pose2sim's own layouts writes every
//! marker pose2sim's skeleton of the detector's keypoint set names (feet and head included),
//! under pose2sim's names, rows from `Frame# 1` at `Time = Frame# / rate`, read back here the
//! way pose2sim's own TRC reader reads it, and each marker where the fixture's 3D truth puts it
//! (tests/fixtures/make_pose2sim_batch.py).

use mvlift::data::formats::pose2sim::markers::{extras, pose2sim_markers, slot, trc_markers};
use mvlift::keypoint_sets::KeypointSet;
use mvlift::skeleton::SkeletonKind;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

fn fixtures() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/pose2sim")
}

/// A TRC file as pose2sim reads it. The rules, from `read_trc` in `Pose2Sim/common.py`
/// (pose2sim 0.9 and later) and `extract_trc_data` (0.8.4, which pose2sim 0.8's filtering and
/// marker augmentation use):
/// 1. the header is the first 5 lines (`[next(trc_file) for _ in range(5)]`);
/// 2. the markers are `header[3].split('\t')[2::3]`, each stripped, empty ones dropped;
/// 3. the data is `pd.read_csv(sep='\t', skiprows=4)`: line 5 (`\t\tX1\tY1\tZ1...`) is the
///    column header, every later line a row; a row with more fields than that header is a
///    pandas error, and `np.genfromtxt(skip_header=5, delimiter='\t')` (0.8.4) needs every row
///    to have the same number of fields: so each row has exactly the header's count; an empty
///    field is NaN, anything else must parse as a number;
/// 4. column 0 is `Frame#`, column 1 `Time`; the others, less the `Unnamed` ones (empty header
///    fields), are renamed `[m, m, m] for m in markers`, which pandas refuses unless there are
///    exactly 3 per marker.
struct Trc {
    header: Vec<String>,
    markers: Vec<String>,
    frames: Vec<f64>,
    times: Vec<f64>,
    /// Per row, per marker, (X, Y, Z) or `None` where the fields are empty (NaN).
    rows: Vec<Vec<Option<[f64; 3]>>>,
}

fn read_trc_as_pose2sim(text: &str) -> Result<Trc, String> {
    let lines: Vec<&str> = text.lines().collect();
    if lines.len() < 5 {
        return Err(format!("{} lines: the header alone is 5", lines.len()));
    }
    let header: Vec<String> = lines[..5].iter().map(|l| l.to_string()).collect();
    let markers: Vec<String> = header[3]
        .split('\t')
        .skip(2)
        .step_by(3)
        .map(|m| m.trim().to_string())
        .filter(|m| !m.is_empty())
        .collect();
    let columns: Vec<&str> = lines[4].split('\t').collect();
    let named: Vec<usize> = (2..columns.len()).filter(|&i| !columns[i].trim().is_empty()).collect();
    if named.len() != 3 * markers.len() {
        return Err(format!(
            "{} named coordinate columns for {} markers: pandas' Length mismatch",
            named.len(),
            markers.len()
        ));
    }
    let (mut frames, mut times, mut rows) = (Vec::new(), Vec::new(), Vec::new());
    for (i, line) in lines[5..].iter().enumerate() {
        let fields: Vec<&str> = line.split('\t').collect();
        if fields.len() != columns.len() {
            return Err(format!(
                "data line {}: {} fields, the header has {}",
                i + 1,
                fields.len(),
                columns.len()
            ));
        }
        let num = |s: &str| -> Result<Option<f64>, String> {
            if s.is_empty() {
                Ok(None)
            } else {
                s.parse().map(Some).map_err(|_| format!("`{s}` is not a number"))
            }
        };
        frames.push(num(fields[0])?.ok_or("empty Frame#")?);
        times.push(num(fields[1])?.ok_or("empty Time")?);
        let mut row = Vec::new();
        for m in 0..markers.len() {
            let v: Vec<Option<f64>> =
                (0..3).map(|k| num(fields[named[3 * m + k]])).collect::<Result<_, _>>()?;
            row.push(match (v[0], v[1], v[2]) {
                (Some(x), Some(y), Some(z)) => Some([x, y, z]),
                (None, None, None) => None,
                _ => {
                    return Err(format!("data line {}: marker {} half written", i + 1, markers[m]))
                }
            });
        }
        rows.push(row);
    }
    Ok(Trc { header, markers, frames, times, rows })
}

/// The fixture's 3D truth: trial -> frame -> keypoint name -> world metres.
fn truth() -> BTreeMap<String, BTreeMap<String, BTreeMap<String, [f64; 3]>>> {
    serde_json::from_str(&std::fs::read_to_string(fixtures().join("fx_truth.json")).unwrap())
        .unwrap()
}

/// `mvlift triangulate` with `args`, into a fresh folder; the folder.
fn triangulate(name: &str, data: &Path, args: &[&str]) -> PathBuf {
    let out = std::env::temp_dir().join(format!("mvlift-trc-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let run = Command::new(env!("CARGO_BIN_EXE_mvlift"))
        .args([
            "triangulate",
            "--data",
            data.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--format",
            "trc",
        ])
        .args(args)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&run.stdout),
        String::from_utf8_lossy(&run.stderr)
    );
    out
}

// pose2sim's marker names, written here from Pose2Sim/skeletons.py (the nodes with an id, in
// the tree's order)
const BODY_25B: [&str; 21] = [
    "RHip",
    "RKnee",
    "RAnkle",
    "RBigToe",
    "RSmallToe",
    "RHeel",
    "LHip",
    "LKnee",
    "LAnkle",
    "LBigToe",
    "LSmallToe",
    "LHeel",
    "Neck",
    "Head",
    "Nose",
    "RShoulder",
    "RElbow",
    "RWrist",
    "LShoulder",
    "LElbow",
    "LWrist",
];
const HALPE_26: [&str; 22] = [
    "Hip",
    "RHip",
    "RKnee",
    "RAnkle",
    "RBigToe",
    "RSmallToe",
    "RHeel",
    "LHip",
    "LKnee",
    "LAnkle",
    "LBigToe",
    "LSmallToe",
    "LHeel",
    "Neck",
    "Head",
    "Nose",
    "RShoulder",
    "RElbow",
    "RWrist",
    "LShoulder",
    "LElbow",
    "LWrist",
];

/// Checks a TRC's rows against the truth of `trial` (frames 0.. in the fixture), `tol` metres;
/// `fold` maps a world point to the TRC's axes; `truth_name` a pose2sim name to the fixture's.
fn check_against_truth(
    trc: &Trc,
    trial: &str,
    fold: impl Fn([f64; 3]) -> [f64; 3],
    truth_name: impl Fn(&str) -> String,
    tol: f64,
) -> f64 {
    let t = truth();
    let frames = &t[trial];
    assert_eq!(trc.rows.len(), frames.len(), "{trial}: one row per frame");
    let mut worst = 0.0f64;
    for (r, row) in trc.rows.iter().enumerate() {
        let want = &frames[&r.to_string()];
        for (m, got) in trc.markers.iter().zip(row) {
            let got = got.unwrap_or_else(|| panic!("{trial} frame {r}: {m} missing"));
            let w = fold(want[&truth_name(m)]);
            let d = ((got[0] - w[0]).powi(2) + (got[1] - w[1]).powi(2) + (got[2] - w[2]).powi(2))
                .sqrt();
            assert!(
                d < tol,
                "{trial} frame {r}: {m} at {got:?}, truth {w:?} ({:.1} mm off)",
                d * 1e3
            );
            worst = worst.max(d);
        }
    }
    worst
}

#[test]
fn a_batch_trc_has_pose2sims_body_25b_markers_feet_and_head_included() {
    // no --keypoints nor --fps: the batch's Config.toml says BODY_25B at 60 fps; the calibration
    // is a Qualisys file
    let out = triangulate("batch", &fixtures().join("fx_batch"), &[]);
    let text = std::fs::read_to_string(out.join("S00_P00_T01_BalancingTrial.trc")).unwrap();
    let trc = read_trc_as_pose2sim(&text).unwrap();
    assert_eq!(trc.markers, BODY_25B);
    assert_eq!(trc.header[0], "PathFileType\t4\t(X/Y/Z)\tS00_P00_T01_BalancingTrial.trc");
    // DataRate CameraRate NumFrames NumMarkers Units OrigDataRate OrigDataStartFrame OrigNumFrames
    assert_eq!(trc.header[2], "60\t60\t4\t21\tm\t60\t0\t4");
    assert_eq!(trc.frames, [1.0, 2.0, 3.0, 4.0], "Frame# from 1, as pose2sim 0.8's make_trc");
    for (f, t) in trc.frames.iter().zip(&trc.times) {
        assert!((t - f / 60.0).abs() < 1e-6, "Time = Frame# / rate: {f} {t}");
    }
    // world axes (no --y-up); the head marker is BODY_25B's HeadTop; 0.3 px noise at 3-4 m is
    // ~1 mm: 5 mm
    let worst = check_against_truth(
        &trc,
        "S00_P00_T01_BalancingTrial",
        |p| p,
        |m| if m == "Head" { "HeadTop".into() } else { m.into() },
        5e-3,
    );
    assert!(worst > 1e-5, "the noise is there: {worst}");
    let static_trc = read_trc_as_pose2sim(
        &std::fs::read_to_string(out.join("S00_P00_T00_StaticTrial.trc")).unwrap(),
    )
    .unwrap();
    assert_eq!(static_trc.markers, BODY_25B);
    check_against_truth(
        &static_trc,
        "S00_P00_T00_StaticTrial",
        |p| p,
        |m| if m == "Head" { "HeadTop".into() } else { m.into() },
        5e-3,
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_halpe_26_trc_in_opensims_axes_from_pose_sync() {
    // --keypoints in pose2sim's spelling, any case; --y-up is pose2sim's zup2yup
    let out = triangulate(
        "halpe",
        &fixtures().join("fx_halpe"),
        &["--fps", "30", "--y-up", "--keypoints", "Halpe_26"],
    );
    let trc =
        read_trc_as_pose2sim(&std::fs::read_to_string(out.join("fx_halpe.trc")).unwrap()).unwrap();
    assert_eq!(trc.markers, HALPE_26);
    assert_eq!(trc.frames, [1.0, 2.0, 3.0]);
    assert!((trc.times[2] - 0.1).abs() < 1e-6);
    // (X, Y, Z)_trc = (Y, Z, X)_world; pose-sync/ read (pose/ is 0.4 m off)
    check_against_truth(&trc, "fx_halpe", |p| [p[1], p[2], p[0]], |m| m.into(), 5e-3);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_project_given_as_dot_is_named_by_its_folder() {
    // `mvlift triangulate --data .` from inside the project (as pose2sim is run from a trial)
    let out = std::env::temp_dir().join(format!("mvlift-trc-dot-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let run = Command::new(env!("CARGO_BIN_EXE_mvlift"))
        .current_dir(fixtures().join("fx_halpe"))
        .args([
            "triangulate",
            "--data",
            ".",
            "--out",
            out.to_str().unwrap(),
            "--format",
            "trc",
            "--fps",
            "30",
        ])
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    assert!(
        out.join("fx_halpe.trc").is_file(),
        "{:?}",
        std::fs::read_dir(&out).unwrap().map(|e| e.unwrap().file_name()).collect::<Vec<_>>()
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn the_reader_rejects_what_pose2sim_would() {
    let good = "PathFileType\t4\t(X/Y/Z)\tt.trc\nDataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n30\t30\t1\t1\tm\t30\t0\t1\nFrame#\tTime\tNose\t\t\n\t\tX1\tY1\tZ1\n1\t0.033333\t1\t2\t3\n";
    assert!(read_trc_as_pose2sim(good).is_ok());
    assert!(
        read_trc_as_pose2sim(&good.replace("1\t0.033333\t1\t2\t3", "1\t0.033333\t1\t2\t3\t"))
            .is_err(),
        "an extra field"
    );
    assert!(
        read_trc_as_pose2sim(&good.replace("Nose\t\t", "Nose\t\t\tNeck\t\t")).is_err(),
        "a marker without columns"
    );
}

#[test]
fn every_pose2sim_marker_of_every_set_has_a_slot() {
    for set in KeypointSet::ALL {
        for skeleton in [SkeletonKind::Body, SkeletonKind::BodyHands] {
            let m = trc_markers(set, skeleton).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(m.names.len(), pose2sim_markers(set).len());
            let len = skeleton.joints() + extras(skeleton).len();
            assert!(m.slots.iter().all(|&s| s < len), "{set:?} {skeleton:?}: {:?}", m.slots);
            let mut sorted = m.slots.clone();
            sorted.sort();
            sorted.dedup();
            assert_eq!(sorted.len(), m.slots.len(), "{set:?}: two markers in one slot");
        }
    }
    // BODY_25B, by hand: body joints where COCO-18 has them (RHip 8, Neck 1 from UpperNeck 17),
    // the extras after the 18 joints (RBigToe the 5th extra: 18 + 4; Head the 8th: 18 + 7)
    let m = trc_markers(KeypointSet::Body25b, SkeletonKind::Body).unwrap();
    let at = |name: &str| m.slots[m.names.iter().position(|n| n == name).unwrap()];
    assert_eq!(
        (at("RHip"), at("Neck"), at("RBigToe"), at("LHeel"), at("Head"), at("LWrist")),
        (8, 1, 22, 21, 25, 7)
    );
    // COCO-WholeBody's thumb: an extra with the body, the left hand's Thumb2 with body-hands
    assert_eq!(slot(KeypointSet::Wholebody133, SkeletonKind::Body, 93), Some(18 + 8));
    assert_eq!(slot(KeypointSet::Wholebody133, SkeletonKind::BodyHands, 93), Some(18 + 2));
    // BODY_25's CHip is its MidHip (8): the hip-centre extra
    assert_eq!(slot(KeypointSet::Body25, SkeletonKind::Body, 8), Some(18));
}
