//! pose2sim's projects as pose2sim lays them out (tests/fixtures/make_pose2sim_batch.py): a 0.8
//! batch (session / participant / trial, `S00_Calibration/Calib.qca.txt`, Config.toml at each
//! level, `Static_cam_01.00000.json`, `*.json.old` copies, `pose-associated/`), a HALPE_26
//! project with `pose-sync/`; the Qualisys conversion against pose2sim's own output; pose2sim's
//! keypoint-set spellings; and every layout problem said (a note or an error naming the folder),
//! never swallowed.

mod common;

use common::{copy_dir, scratch};
use mvlift::data::formats::layout::{detect, RootLayout};
use mvlift::data::formats::pose2sim::layout::{discover, CalibrationFile};
use mvlift::data::formats::pose2sim::toml_calib::read_toml_calibration;
use mvlift::data::formats::qualisys::read_qca;
use mvlift::data::formats::DataFormat;
use mvlift::keypoint_sets::KeypointSet;
use mvlift::loader::load_dataset;
use mvlift::loader::LoadOptions;
use mvlift::loader::LoadReport;
use std::fs;
use std::path::{Path, PathBuf};

fn fixtures() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/pose2sim")
}

fn batch() -> PathBuf {
    fixtures().join("fx_batch")
}

const PARTICIPANT: &str = "S00_P00_SingleParticipant";
const STATIC: &str = "S00_P00_T00_StaticTrial";
const BALANCING: &str = "S00_P00_T01_BalancingTrial";

fn load(dir: &Path) -> (mvlift::data::frame::Dataset, LoadReport) {
    load_dataset(dir, &LoadOptions::default()).unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
}

fn load_err(dir: &Path) -> String {
    load_dataset(dir, &LoadOptions::default()).expect_err("must fail").to_string()
}

fn names(data: &mvlift::data::frame::Dataset) -> Vec<&str> {
    data.sequences.iter().map(|s| s.name.as_str()).collect()
}

#[test]
fn a_pose2sim_08_batch_is_read_as_it_is() {
    assert_eq!(detect(&batch(), DataFormat::Auto).unwrap(), RootLayout::Pose2sim);
    let (data, report) = load(&batch());
    assert_eq!(names(&data), [STATIC, BALANCING]);
    let frames: Vec<usize> = data.sequences.iter().map(|s| s.frames.len()).collect();
    assert_eq!(frames, [3, 4], "every frame of both trials");
    assert!(data.sequences.iter().flat_map(|s| &s.frames).all(|f| f.views.len() == 4));
    // the calibration: S00_Calibration/ of the session, only a Qualisys file there
    assert!(
        report.layout.contains("S00_Calibration/Calib.qca.txt")
            && report.layout.contains("Qualisys"),
        "{}",
        report.layout
    );
    let cams: Vec<&str> = data.sequences[0].cameras.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(cams, ["cam_01", "cam_02", "cam_03", "cam_04"]);
    assert_eq!(report.pairing[0], "cam01_json -> [cam_01] cam_01");
    // 25 keypoints, no --keypoints: the session's Config.toml says pose_model = 'BODY_25B'
    assert!(
        report.keypoint_sets.values().all(|&s| s == KeypointSet::Body25b),
        "{:?}",
        report.keypoint_sets
    );
    assert_eq!(report.keypoint_sets.len(), 2);
    // pose-associated/ (the subject alone) was read, not pose/ (a second person listed first)
    assert_eq!(report.multi_person_frames, 0);
    assert!(report.layout.contains("pose-associated/"), "{}", report.layout);
    let text = report.to_string();
    assert!(
        text.contains("note:")
            && text.contains("hold no pose/")
            && text.contains("S00_P01_SecondParticipant/S00_P01_T00_StaticTrial"),
        "{text}"
    );
    assert!(text.contains("S00_P00_OpenSim"), "pose2sim's OpenSim folder is said too: {text}");
}

#[test]
fn files_that_are_not_frames_are_ignored_and_counted() {
    // the balancing trial alone, read from pose/: its *.json.old copies and notes.txt are there
    let trial = scratch("p2s-ignored").join("trial");
    copy_dir(&batch().join(PARTICIPANT).join(BALANCING), &trial);
    fs::remove_dir_all(trial.join("pose-associated")).unwrap();
    copy_dir(&batch().join("S00_Calibration"), &trial.join("S00_Calibration"));
    // no Config.toml above it any more to say which 25-keypoint set: the error asks
    let e = load_err(&trial);
    assert!(e.contains("BODY_25 or BODY_25B") && e.contains("--keypoints"), "{e}");
    let opts = LoadOptions { keypoints: Some(KeypointSet::Body25b), ..LoadOptions::default() };
    let (data, report) = load_dataset(&trial, &opts).unwrap();
    // pose/ holds the subject and a second person in each of its 4 frames: everyone is read
    let frames: std::collections::BTreeSet<u32> =
        data.sequences[0].frames.iter().map(|f| f.frame).collect();
    assert_eq!(
        (frames.len(), data.sequences[0].frames.len(), report.people),
        (4, 8, 2),
        "{report}"
    );
    assert_eq!(report.ignored_files, 5, "{report}");
    let text = report.to_string();
    assert!(
        text.contains("ignored 5 files") && text.contains("cam01_json/cam01.0000.json.old"),
        "{text}"
    );
}

#[test]
fn qualisys_calibration_reads_as_pose2sim_converts_it() {
    // pose2sim's own conversion of this file (its repository, commit a948c20)
    let ours = read_qca(&fixtures().join("qualisys/Calib.qca.txt"), 1.0).unwrap();
    let theirs = read_toml_calibration(&fixtures().join("qualisys/Calib_qualisys.toml")).unwrap();
    assert_eq!(ours.len(), 4);
    for (a, b) in ours.iter().zip(&theirs) {
        assert_eq!(
            (&a.table, &a.camera.name, a.camera.resolution),
            (&b.table, &b.camera.name, b.camera.resolution)
        );
        let (ka, kb) = (a.camera.k_rows(), b.camera.k_rows());
        for (x, y) in ka.iter().zip(kb) {
            // ~1700 px in f32: 1.2e-4 px spacing
            assert!((x - y).abs() <= 2e-4, "{}: K {ka:?} vs {kb:?}", a.table);
        }
        assert_eq!(a.camera.dist, b.camera.dist, "{}", a.table);
        // pose2sim wrote the rotation as a Rodrigues vector: R agrees to f32 rounding
        assert!(
            a.camera.r.abs_diff_eq(b.camera.r, 2e-6),
            "{}: R {:?} vs {:?}",
            a.table,
            a.camera.r,
            b.camera.r
        );
        // t ~ 4000 mm in f32: 4.9e-4 mm spacing
        assert!(
            a.camera.t.abs_diff_eq(b.camera.t, 2e-3),
            "{}: t {} vs {}",
            a.table,
            a.camera.t,
            b.camera.t
        );
    }
}

/// The demo's Qualisys file with `edit` applied, in a fresh folder.
fn qca_with(name: &str, edit: impl FnOnce(String) -> String) -> PathBuf {
    let dir = scratch(name);
    fs::create_dir_all(&dir).unwrap();
    let path = dir.join("Calib.qca.txt");
    fs::write(&path, edit(fs::read_to_string(fixtures().join("qualisys/Calib.qca.txt")).unwrap()))
        .unwrap();
    path
}

#[test]
fn qualisys_keeps_video_cameras_in_natural_order_and_names_bad_attributes() {
    // a marker-only camera is left out; serials in natural order (cam_4 before cam_10)
    let path = qca_with("p2s-qca-order", |s| {
        s.replacen(
            "model=\"none\" point-count=\"999999999\" serial=\"cam_01\"",
            "model=\"none\" point-count=\"999999999\" serial=\"cam_10\"",
            1,
        )
        .replacen("serial=\"cam_04\"", "serial=\"cam_4\"", 1)
        .replacen(
            "model=\"none\" point-count=\"999999999\" serial=\"cam_02\"",
            "model=\"Miqus M3\" point-count=\"999999999\" serial=\"cam_02\"",
            1,
        )
    });
    let cams = read_qca(&path, 1.0).unwrap();
    let tables: Vec<&str> = cams.iter().map(|c| c.table.as_str()).collect();
    assert_eq!(tables, ["cam_03", "cam_4", "cam_10"]);
    // binning 2 halves the image and the intrinsics (pose2sim divides them all by it)
    let full = read_qca(&fixtures().join("qualisys/Calib.qca.txt"), 1.0).unwrap();
    let half = read_qca(&fixtures().join("qualisys/Calib.qca.txt"), 2.0).unwrap();
    assert_eq!(half[0].camera.resolution, [544, 960]);
    assert!((half[0].camera.k.x_axis.x * 2.0 - full[0].camera.k.x_axis.x).abs() < 1e-3);
    // errors name the file, the camera and the attribute
    let path = qca_with("p2s-qca-bad", |s| s.replacen("focalLengthU=\"107118.695313\"", "", 1));
    let e = read_qca(&path, 1.0).unwrap_err().to_string();
    assert!(
        e.contains("Calib.qca.txt")
            && e.contains("serial=cam_02")
            && e.contains("focalLengthU")
            && e.contains("missing"),
        "{e}"
    );
    let path = qca_with("p2s-qca-nan", |s| s.replacen("x=\"1460.2323709212087\"", "x=\"abc\"", 1));
    let e = read_qca(&path, 1.0).unwrap_err().to_string();
    assert!(e.contains("serial=cam_01") && e.contains("transform.x") && e.contains("`abc`"), "{e}");
    let path = qca_with("p2s-qca-none", |s| s.replace("model=\"none\"", "model=\"Oqus 7+\""));
    let e = read_qca(&path, 1.0).unwrap_err().to_string();
    assert!(e.contains("no video camera") && e.contains("Oqus 7+"), "{e}");
    let path = qca_with("p2s-qca-xml", |s| s.replacen("</cameras>", "", 1));
    assert!(read_qca(&path, 1.0).unwrap_err().to_string().contains("XML"));
}

#[test]
fn a_toml_wins_over_the_qualisys_file_and_binning_comes_from_the_session_config() {
    let root = scratch("p2s-toml-wins").join("batch");
    copy_dir(&batch(), &root);
    let session_config = root.join("Config.toml");
    let text = fs::read_to_string(&session_config)
        .unwrap()
        .replace("binning_factor = 1 ", "binning_factor = 2 ");
    fs::write(&session_config, text).unwrap();
    let (data, report) = load(&root);
    assert!(report.layout.contains("binning factor 2"), "{}", report.layout);
    assert_eq!(data.sequences[0].cameras[0].resolution, [544, 960]);
    // pose2sim's converted TOML beside it: the TOML is the calibration (pose2sim reads *.toml)
    fs::copy(
        fixtures().join("qualisys/Calib_qualisys.toml"),
        root.join("S00_Calibration/Calib_qualisys.toml"),
    )
    .unwrap();
    let found = discover(&root).unwrap();
    assert!(
        matches!(&found.trials[0].calibration, CalibrationFile::Toml(p) if p.ends_with("Calib_qualisys.toml")),
        "{:?}",
        found.trials[0].calibration
    );
    let (data, _) = load(&root);
    assert_eq!(data.sequences[0].cameras[0].resolution, [1088, 1920]);
}

#[test]
fn trials_are_found_at_any_depth_with_the_calibration_of_their_session() {
    // the batch one level deeper: the session's Config.toml still marks where the calibration is
    let outer = scratch("p2s-depth");
    copy_dir(&batch(), &outer.join("group_a").join("session"));
    let (data, _) = load(&outer);
    assert_eq!(names(&data), [STATIC, BALANCING]);

    // pose2sim 0.9's session / trial, no participant level
    let session = scratch("p2s-09").join("session");
    copy_dir(&batch().join("S00_Calibration"), &session.join("S00_Calibration"));
    fs::copy(batch().join("Config.toml"), session.join("Config.toml")).unwrap();
    for t in [STATIC, BALANCING] {
        copy_dir(&batch().join(PARTICIPANT).join(t), &session.join(t));
    }
    let (data, report) = load(&session);
    assert_eq!(names(&data), [STATIC, BALANCING]);
    assert!(report.layout.contains("pose2sim batch"), "{}", report.layout);

    // one trial given alone: its session's calibration two levels up, and the session's
    // Config.toml for the keypoint set (pose2sim's trial level reads ../../Config.toml)
    let (data, report) = load(&batch().join(PARTICIPANT).join(BALANCING));
    assert_eq!(names(&data), [BALANCING]);
    assert!(
        report.layout.contains("pose2sim project") && report.layout.contains("Calib.qca.txt"),
        "{}",
        report.layout
    );
    assert_eq!(report.keypoint_sets[BALANCING], KeypointSet::Body25b);

    // two trials of one name under two participants: named by their path
    let dup = scratch("p2s-dup");
    copy_dir(&batch().join("S00_Calibration"), &dup.join("S00_Calibration"));
    fs::copy(batch().join("Config.toml"), dup.join("Config.toml")).unwrap();
    for p in ["P01", "P02"] {
        copy_dir(&batch().join(PARTICIPANT).join(STATIC), &dup.join(p).join("T00"));
    }
    let (data, _) = load(&dup);
    assert_eq!(names(&data), ["P01_T00", "P02_T00"]);
}

#[test]
fn pose_associated_then_pose_sync_then_pose() {
    let found = discover(&batch()).unwrap();
    assert!(found.trials[1].pose_dir.ends_with("pose-associated"));
    assert!(found.trials[0].pose_dir.ends_with("pose"));
    let halpe = discover(&fixtures().join("fx_halpe")).unwrap();
    assert!(
        halpe.project && halpe.trials[0].pose_dir.ends_with("pose-sync"),
        "{:?}",
        halpe.trials[0].pose_dir
    );
    let (_, report) = load(&fixtures().join("fx_halpe"));
    assert_eq!(report.keypoint_sets["fx_halpe"], KeypointSet::Halpe26);

    // pose-associated/ without one camera's folder: not read (pose2sim's try falls through)
    let trial = scratch("p2s-assoc-partial").join("trial");
    copy_dir(&batch().join(PARTICIPANT).join(BALANCING), &trial);
    copy_dir(&batch().join("S00_Calibration"), &trial.join("calibration"));
    fs::remove_dir_all(trial.join("pose-associated/cam03_json")).unwrap();
    let opts = LoadOptions { keypoints: Some(KeypointSet::Body25b), ..LoadOptions::default() };
    let (_, report) = load_dataset(&trial, &opts).unwrap();
    let text = report.to_string();
    assert!(text.contains("pose-associated/ lacks cam03_json"), "{text}");
    assert!(report.multi_person_frames > 0, "pose/ was read: it holds two people");
}

#[test]
fn keypoint_sets_are_named_in_pose2sims_spellings_too() {
    for (name, set) in [
        ("BODY_25B", KeypointSet::Body25b),
        ("body_25b", KeypointSet::Body25b),
        ("Body25B", KeypointSet::Body25b),
        ("body25b", KeypointSet::Body25b),
        ("HALPE_26", KeypointSet::Halpe26),
        ("halpe26", KeypointSet::Halpe26),
        ("COCO_17", KeypointSet::Coco17),
        ("COCO_133", KeypointSet::Wholebody133),
        ("wholebody133", KeypointSet::Wholebody133),
        ("COCO", KeypointSet::Coco18),
        ("coco18", KeypointSet::Coco18),
        ("BODY_25", KeypointSet::Body25),
    ] {
        assert_eq!(KeypointSet::from_name(name), Ok(set), "{name}");
    }
    let e = KeypointSet::from_name("BODY_135").unwrap_err();
    assert!(
        e.contains("BODY_135")
            && e.contains("body25b (BODY_25B)")
            && e.contains("halpe26 (HALPE_26"),
        "{e}"
    );
    // in the config, and written back in mvlift's spelling
    let cfg = mvlift::config::Config::from_toml_str("[data]\nkeypoints = \"BODY_25B\"\n").unwrap();
    assert_eq!(cfg.data.keypoints, Some(KeypointSet::Body25b));
    assert!(cfg.to_toml_string().contains("keypoints = \"body25b\""));
    let cfg = mvlift::config::Config::from_toml_str("[data]\nkeypoints = \"Coco_133\"\n").unwrap();
    assert_eq!(cfg.data.keypoints, Some(KeypointSet::Wholebody133));
    let e = mvlift::config::Config::from_toml_str("[data]\nkeypoints = \"MPII\"\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("MPII") && e.contains("BODY_25B"), "{e}");
    // on the command line, any case
    for (arg, set) in [
        ("HALPE_26", KeypointSet::Halpe26),
        ("Body_25b", KeypointSet::Body25b),
        ("coco_17", KeypointSet::Coco17),
        ("body25", KeypointSet::Body25),
    ] {
        assert_eq!(triangulate_args(&["--keypoints", arg]).keypoints, Some(set), "{arg}");
    }
}

#[derive(clap::Parser)]
struct Cli {
    #[command(flatten)]
    args: mvlift::commands::triangulate::Args,
}

fn triangulate_args(extra: &[&str]) -> mvlift::commands::triangulate::Args {
    let argv = ["mvlift-triangulate", "--data", "d", "--out", "o"]
        .into_iter()
        .chain(extra.iter().copied());
    <Cli as clap::Parser>::try_parse_from(argv).unwrap_or_else(|e| panic!("{e}")).args
}

/// Issue 21's layout cases: each a counted note or an error naming the folder.
#[test]
fn layout_problems_are_said_not_swallowed() {
    let fx_project = fixtures().join("fx_project");
    // an empty camera folder: said, its camera contributes no view
    let dir = scratch("p2s-empty-cam").join("proj");
    copy_dir(&fx_project, &dir);
    for f in fs::read_dir(dir.join("pose/cam02_json")).unwrap() {
        fs::remove_file(f.unwrap().path()).unwrap();
    }
    let (data, report) = load(&dir);
    let text = report.to_string();
    assert!(text.contains("cam02_json holds no JSON frame"), "{text}");
    assert!(data.sequences[0].frames.iter().all(|f| f.views.iter().all(|v| v.camera != 1)));

    // a trial without pose/ in a batch: said, with its name
    let root = scratch("p2s-trial-no-pose");
    copy_dir(&fx_project.join("calibration"), &root.join("calibration"));
    copy_dir(&fx_project.join("pose"), &root.join("Trial_1/pose"));
    fs::create_dir_all(root.join("Trial_2/videos")).unwrap();
    let (data, report) = load(&root);
    assert_eq!(names(&data), ["Trial_1"]);
    let text = report.to_string();
    assert!(
        text.contains("1 folders beside the trials hold no pose/") && text.contains("Trial_2"),
        "{text}"
    );

    // a project without a calibration folder: says what is missing, and where it looked
    let dir = scratch("p2s-no-calib").join("proj");
    copy_dir(&fx_project, &dir);
    fs::remove_dir_all(dir.join("calibration")).unwrap();
    let e = load_err(&dir);
    assert!(
        !e.contains("no known layout")
            && e.contains("calibration folder")
            && e.contains("`calib`")
            && e.contains("proj"),
        "{e}"
    );
    let e = detect(&dir, DataFormat::Auto).unwrap_err().to_string();
    assert!(e.contains("calibration folder"), "auto detection says it too: {e}");

    // a calibration folder and no trial
    let dir = scratch("p2s-no-pose").join("proj");
    copy_dir(&fx_project.join("calibration"), &dir.join("calibration"));
    let e = load_err(&dir);
    assert!(
        e.contains("a calibration folder (calibration) but no trial") && e.contains("pose/"),
        "{e}"
    );

    // pose/ without a folder pose2sim reads as a camera (`json` in the name)
    let dir = scratch("p2s-no-json").join("proj");
    copy_dir(&fx_project.join("calibration"), &dir.join("calibration"));
    copy_dir(&fx_project.join("pose/cam01_json"), &dir.join("pose/cam01"));
    let e = load_err(&dir);
    assert!(e.contains("no camera folder") && e.contains("`json`"), "{e}");

    // two calibration folders that both hold a calibration: pose2sim would take either
    let dir = scratch("p2s-two-calib").join("proj");
    copy_dir(&fx_project, &dir);
    copy_dir(&fx_project.join("calibration"), &dir.join("calib_old"));
    let e = load_err(&dir);
    assert!(e.contains("2 folders whose name holds `calib`") && e.contains("calib_old"), "{e}");
}

#[test]
fn camera_folders_pair_with_tables_in_pose2sims_order() {
    // cam1_json, cam2_json, cam10_json, cam11_json: by their last number (sorted by name, cam10
    // would come before cam2); the tables in the file's order [cam_1], [cam_2], [cam_10], [cam_11]
    let fx_project = fixtures().join("fx_project");
    let dir = scratch("p2s-order").join("proj");
    let calib = fs::read_to_string(fx_project.join("calibration/Calib_board.toml")).unwrap();
    let calib = calib
        .replace("[cam_03]", "[cam_10]")
        .replace("[cam_04]", "[cam_11]")
        .replace("[cam_01]", "[cam_1]")
        .replace("[cam_02]", "[cam_2]");
    fs::create_dir_all(dir.join("calibration")).unwrap();
    fs::write(dir.join("calibration/Calib_board.toml"), calib).unwrap();
    for (from, to) in [
        ("cam01_json", "cam1_json"),
        ("cam02_json", "cam2_json"),
        ("cam03_json", "cam10_json"),
        ("cam04_json", "cam11_json"),
    ] {
        copy_dir(&fx_project.join("pose").join(from), &dir.join("pose").join(to));
    }
    let (data, report) = load(&dir);
    assert_eq!(
        report.pairing,
        [
            "cam1_json -> [cam_1] 00_00",
            "cam2_json -> [cam_2] 00_01",
            "cam10_json -> [cam_10] 00_02",
            "cam11_json -> [cam_11] 00_03"
        ]
    );
    let (want, _) = load(&fx_project);
    assert_eq!(
        data.sequences[0].frames, want.sequences[0].frames,
        "the same views as the original project"
    );
}

#[test]
fn trials_the_config_excludes_from_the_batch_are_left_out_and_said() {
    let root = scratch("p2s-exclude").join("batch");
    copy_dir(&batch(), &root);
    let config = root.join("Config.toml");
    let text = fs::read_to_string(&config).unwrap().replace(
        "exclude_from_batch = []",
        "exclude_from_batch = ['S00_P00_SingleParticipant/S00_P00_T00_StaticTrial']",
    );
    fs::write(&config, text).unwrap();
    let (data, report) = load(&root);
    assert_eq!(names(&data), [BALANCING]);
    let text = report.to_string();
    assert!(
        text.contains("1 trials left out")
            && text.contains("exclude_from_batch")
            && text.contains(STATIC),
        "{text}"
    );
    // the participant's Config.toml may list it by its folder name (pose2sim's participant level)
    let participant = root.join(PARTICIPANT).join("Config.toml");
    fs::write(&config, fs::read_to_string(batch().join("Config.toml")).unwrap()).unwrap();
    fs::write(&participant, "[project]\nexclude_from_batch = ['S00_P00_T01_BalancingTrial']\n")
        .unwrap();
    let (data, _) = load(&root);
    assert_eq!(names(&data), [STATIC]);
}
