//! pose2sim / anipose TOML calibrations: the hand-written fixture read to hand-computed values,
//! and every bad input an error naming the file, the table and the key.

use glam::{DVec3, Vec2, Vec3};
use mvlift::camera::Lens;
use mvlift::data::formats::pose2sim::toml_calib::{read_toml_calibration, rodrigues};
use std::fs;
use std::path::{Path, PathBuf};

fn fixture() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/pose2sim/calib/Calib_board.toml")
}

/// The fixture with `edit` applied, written to a fresh temp file.
fn broken(name: &str, edit: impl FnOnce(String) -> String) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mvlift-p2s-calib-{}-{name}", std::process::id()));
    fs::create_dir_all(&dir).unwrap();
    let path = dir.join("Calib.toml");
    fs::write(&path, edit(fs::read_to_string(fixture()).unwrap())).unwrap();
    path
}

fn err(path: &Path) -> String {
    read_toml_calibration(path).expect_err("bad calibration must fail").to_string()
}

#[test]
fn fixture_reads_to_hand_computed_cameras() {
    let cams = read_toml_calibration(&fixture()).unwrap();
    let tables: Vec<&str> = cams.iter().map(|c| c.table.as_str()).collect();
    // the fixture writes [cam_02] first: pose2sim pairs tables with camera folders in the file's
    // order (computeP iterates the TOML's keys), not sorted
    assert_eq!(tables, ["cam_02", "cam_01"], "in the file's order, [metadata] skipped");
    let c1 = &cams[1].camera;
    assert_eq!(c1.name, "cam01");
    assert_eq!(c1.resolution, [1920, 1080]);
    assert_eq!(c1.lens, Lens::Standard);
    assert_eq!(c1.k_rows(), [1500.0, 0.5, 960.0, 0.0, 1480.0, 540.0, 0.0, 0.0, 1.0]);
    assert_eq!(c1.dist, [-0.1, 0.05, 0.001, -0.002, 0.0]);
    assert_eq!(c1.t, Vec3::new(500.0, -250.0, 3000.0), "metres -> mm");
    // Rodrigues (0.1, -0.2, 0.3): angle 0.374166, R = I cos + (1 - cos) u u^T + sin [u]x, by hand
    let want = [
        0.935_754_8,
        -0.302_932_7,
        -0.180_540_1,
        0.283_165,
        0.950_580_6,
        -0.127_334_6,
        0.210_191_7,
        0.068_031_3,
        0.975_290_3,
    ];
    for (got, want) in c1.r_rows().iter().zip(want) {
        assert!((got - want).abs() < 1e-6, "{:?}", c1.r_rows());
    }
    let c2 = &cams[0].camera;
    assert_eq!(c2.lens, Lens::Fisheye);
    assert_eq!(c2.dist, [-0.02, 0.003, -0.0004, 0.00002, 0.0], "fisheye k1..k4");
    assert_eq!(c2.resolution, [1280, 720]);
    // rotation (0, pi/2, 0) is R_y(90 deg) = [[0, 0, 1], [0, 1, 0], [-1, 0, 0]]
    let want = [0.0, 0.0, 1.0, 0.0, 1.0, 0.0, -1.0, 0.0, 0.0];
    for (got, want) in c2.r_rows().iter().zip(want) {
        assert!((got - want).abs() < 1e-6, "{:?}", c2.r_rows());
    }
    // the world point whose camera coordinates are x_cam = (900, 1200, 3000), n = (0.3, 0.4):
    // X = R^T (x_cam - t) = R^T (1400, 1200, -1000) = (1000, 1200, 1400)
    let p = c2.project(Vec3::new(1000.0, 1200.0, 1400.0)).unwrap();
    // fisheye of n = (0.3, 0.4) is (0.277030, 0.369373) (src/fisheye.rs), pixels 600 n + (640, 360)
    assert!(
        (p - Vec2::new(640.0 + 600.0 * 0.277_030, 360.0 + 600.0 * 0.369_373)).length() < 2e-3,
        "{p}"
    );
}

#[test]
fn rodrigues_keeps_the_axis_and_matches_small_angles() {
    let w = DVec3::new(0.1, -0.2, 0.3);
    let r = rodrigues(w);
    let rw = DVec3::new(
        r[0][0] * w.x + r[0][1] * w.y + r[0][2] * w.z,
        r[1][0] * w.x + r[1][1] * w.y + r[1][2] * w.z,
        r[2][0] * w.x + r[2][1] * w.y + r[2][2] * w.z,
    );
    assert!((rw - w).length() < 1e-12, "the axis is fixed: {rw}");
    let tiny = rodrigues(DVec3::new(1e-13, 0.0, 0.0));
    assert_eq!(tiny[1][2], -1e-13);
}

#[test]
fn bad_inputs_name_file_table_and_key() {
    // (name, how the fixture's text is broken, what the error must say)
    type Case = (&'static str, fn(String) -> String, &'static [&'static str]);
    let cases: [Case; 11] = [
        (
            "missing-key",
            |s| s.replace("rotation = [ 0.1, -0.2, 0.3,]\n", ""),
            &["[cam_01].rotation", "missing"],
        ),
        (
            "matrix-shape",
            |s| {
                s.replace(", [ 0.0, 0.0, 1.0,],]\ndistortions = [ -0.1", ",]\ndistortions = [ -0.1")
            },
            &["[cam_01].matrix", "3 rows of 3"],
        ),
        (
            "non-finite",
            |s| s.replace("translation = [ 0.5,", "translation = [ nan,"),
            &["[cam_01].translation", "non-finite"],
        ),
        (
            "inf-matrix",
            |s| s.replace("[ 1500.0, 0.5,", "[ inf, 0.5,"),
            &["[cam_01].matrix", "non-finite"],
        ),
        (
            "dist-count",
            |s| {
                s.replace(
                    "[ -0.02, 0.003, -0.0004, 0.00002,]",
                    "[ -0.02, 0.003, -0.0004, 0.00002, 0.1,]",
                )
            },
            &["[cam_02].distortions", "5 numbers; expected 4"],
        ),
        (
            "fisheye-type",
            |s| s.replace("fisheye = true", "fisheye = \"yes\""),
            &["[cam_02].fisheye", "true or false"],
        ),
        ("name", |s| s.replace("name = \"cam02\"\n", ""), &["[cam_02].name", "missing"]),
        (
            "dup-name",
            |s| s.replace("name = \"cam02\"", "name = \"cam01\""),
            &["[cam_01].name", "also the name of [cam_02]"],
        ),
        (
            "size",
            |s| s.replace("size = [ 1280, 720,]", "size = [ 1280.5, 720,]"),
            &["[cam_02].size", "whole positive"],
        ),
        (
            "k-row3",
            |s| {
                s.replace(
                    "[ 0.0, 0.0, 1.0,],]\ndistortions = [ -0.1",
                    "[ 0.0, 0.1, 1.0,],]\ndistortions = [ -0.1",
                )
            },
            &["[cam_01].matrix", "last row"],
        ),
        ("syntax", |s| s.replace("[cam_01]", "[cam_01"), &["TOML syntax"]),
    ];
    for (name, edit, want) in cases {
        let path = broken(name, edit);
        let e = err(&path);
        assert!(e.contains(&path.display().to_string()), "{name}: no file in `{e}`");
        for w in want {
            assert!(e.contains(w), "{name}: `{w}` not in `{e}`");
        }
    }
    let only_meta = broken("only-meta", |_| "[metadata]\nadjusted = false\n".into());
    assert!(err(&only_meta).contains("no camera table"), "{}", err(&only_meta));
}

#[test]
fn unknown_keys_are_refused_by_name_and_the_tools_own_keys_accepted() {
    // a typo read as a standard lens used to pass without a word
    let typo = broken("typo", |s| s.replace("fisheye = true", "fishye = true"));
    let e = err(&typo);
    assert!(
        e.contains("[cam_02].fishye")
            && e.contains("unknown key")
            && e.contains("did you mean `fisheye`"),
        "{e}"
    );
    let stray = broken("stray", |s| {
        s + "\n[cam_03]\nname = \"cam03\"\nsize = [ 640, 480,]\nmatrix = [ [ 500.0, 0.0, 320.0,], [ 0.0, 500.0, 240.0,], [ 0.0, 0.0, 1.0,],]\ndistortions = [ 0.0, 0.0, 0.0, 0.0,]\nrotation = [ 0.0, 0.0, 0.0,]\ntranslation = [ 0.0, 0.0, 3.0,]\nfocal_mm = 4.2\n"
    });
    assert!(err(&stray).contains("[cam_03].focal_mm"), "{}", err(&stray));
    let top = broken("top", |s| format!("units = \"mm\"\n{s}"));
    assert!(err(&top).contains("units") && err(&top).contains("top level"), "{}", err(&top));
    // caliscope's bookkeeping keys (its camera_array.toml) carry no geometry: accepted
    let caliscope = broken("caliscope", |s| {
        s.replace("fisheye = false", "fisheye = false\ncam_id = 1\nrotation_count = 0\nerror = 0.31\nexposure = -6\ngrid_count = 12\nignore = false")
    });
    assert_eq!(read_toml_calibration(&caliscope).unwrap().len(), 2);
    // caliscope's own nested layout is named, with the export that pose2sim reads
    let nested = broken("nested", |_| {
        "[cameras.0]\ncam_id = 0\nsize = [ 1280, 720,]\nmatrix = [ [ 900.0, 0.0, 640.0,], [ 0.0, 900.0, 360.0,], [ 0.0, 0.0, 1.0,],]\ndistortions = [ 0.0, 0.0, 0.0, 0.0, 0.0,]\n".into()
    });
    assert!(
        err(&nested).contains("[cameras]") && err(&nested).contains("to_aniposelib_toml"),
        "{}",
        err(&nested)
    );
}

#[test]
fn a_calibration_given_by_path_is_read_in_its_own_format() {
    use mvlift::data::formats::calibration_file::{
        detect, read_any_calibration, CalibrationFormat,
    };
    use mvlift::data::formats::panoptic::calibration::CameraSelection;
    assert_eq!(detect(&fixture()).unwrap(), CalibrationFormat::Pose2simToml);
    let names: Vec<String> = read_any_calibration(&fixture(), &CameraSelection::default())
        .unwrap()
        .into_iter()
        .map(|c| c.name)
        .collect();
    assert_eq!(names, ["cam02", "cam01"], "in the file's order, as pose2sim pairs them");
    let panoptic = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/panoptic/fx_seq/calibration_fx_seq.json");
    assert_eq!(detect(&panoptic).unwrap(), CalibrationFormat::PanopticJson);
    assert!(!read_any_calibration(&panoptic, &CameraSelection::default()).unwrap().is_empty());
    let neither = broken("neither", |_| "cameras: [1, 2]\n".into());
    let e = detect(&neither).unwrap_err().to_string();
    assert!(e.contains("neither a Panoptic calibration") && e.contains("pose2sim"), "{e}");
}
