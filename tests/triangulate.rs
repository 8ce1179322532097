//! Triangulation: noise-free multi-view data made in the test from known 3D poses and cameras
//! (with lens distortion, removed as the loader does) triangulates to within 0.1 mm; with noise
//! the error is printed (`cargo test --release --test triangulate -- --nocapture`); and the
//! `mvlift triangulate` command writes a drop-in Panoptic ground truth.

use glam::{Mat3, Vec2, Vec3};
use mvlift::camera::Camera;
use mvlift::commands::triangulate::{execute, Args};
use mvlift::data::formats::panoptic::calibration::CameraSelection;
use mvlift::data::formats::panoptic::truth3d::read_bodies;
use mvlift::data::frame::{Dataset, MultiViewFrame, Pose3d, Sequence, View};
use mvlift::skeleton::SkeletonKind;
use mvlift::triangulate::{
    error_vs_truth, triangulate_dataset, triangulate_frame, TriangulateOptions,
};
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};
use std::path::PathBuf;

const J: usize = 18;

/// A Panoptic-like dome: `n` cameras on a 3.2 m sphere, 1-3 m up, aimed 1 m above the floor,
/// with barrel distortion (world -y up, mm).
fn dome(n: usize) -> Vec<Camera> {
    (0..n)
        .map(|i| {
            let a = i as f32 * 2.399; // golden-angle spread
            let h = 1000.0 + 2000.0 * ((i * 7) % n) as f32 / n as f32;
            let rad = (3200.0f32 * 3200.0 - (h - 1000.0) * (h - 1000.0)).sqrt();
            let c = Vec3::new(rad * a.cos(), -h, rad * a.sin());
            let z = (Vec3::new(0.0, -1000.0, 0.0) - c).normalize();
            let x = Vec3::Y.cross(z).normalize();
            let y = z.cross(x);
            let r = Mat3::from_cols(x, y, z).transpose();
            let f = 1400.0 + 8.0 * i as f32;
            let k = [[f, 1.0, 960.0 + i as f32], [0.0, f - 3.0, 540.0 - i as f32], [0.0, 0.0, 1.0]];
            let rr = [r.row(0).to_array(), r.row(1).to_array(), r.row(2).to_array()];
            let dist = [
                -0.22 - 0.002 * i as f32,
                0.19,
                1e-4,
                -1e-4,
                if i % 2 == 0 { 0.06 } else { -0.06 },
            ];
            Camera::from_rows(
                format!("00_{i:02}"),
                k,
                rr,
                (-(r * c)).to_array(),
                dist,
                [1920, 1080],
            )
        })
        .collect()
}

/// A standing body near the centre, COCO-18 (world -y up, mm), with human bone lengths (the
/// triangulation drops joints of implausible bones), that moves and varies with `f`.
fn body(f: usize) -> Vec<Vec3> {
    const STANDING: [[f32; 3]; J] = [
        [0.0, -1600.0, 80.0], // nose
        [0.0, -1450.0, 0.0],  // neck
        [-180.0, -1430.0, 0.0],
        [-200.0, -1150.0, 20.0],
        [-210.0, -900.0, 60.0], // right arm
        [180.0, -1430.0, 0.0],
        [200.0, -1150.0, 20.0],
        [210.0, -900.0, 60.0], // left arm
        [-100.0, -950.0, 0.0],
        [-110.0, -500.0, 30.0],
        [-110.0, -80.0, 0.0], // right leg
        [100.0, -950.0, 0.0],
        [110.0, -500.0, 30.0],
        [110.0, -80.0, 0.0], // left leg
        [-35.0, -1640.0, 60.0],
        [35.0, -1640.0, 60.0],
        [-75.0, -1620.0, -10.0],
        [75.0, -1620.0, -10.0], // eyes, ears
    ];
    (0..J)
        .map(|j| {
            let s = (f * 13 + j * 7) as f32;
            let shift = Vec3::new(50.0 * (f as f32).sin(), 0.0, 5.0 * f as f32);
            Vec3::from(STANDING[j]) + shift + Vec3::new(10.0 * s.sin(), 0.0, 10.0 * s.cos())
        })
        .collect()
}

/// Views as the loader makes them: project with distortion (what a detector sees), then
/// undistort; `noise(rng)` perturbs the raw detection.
fn frame_from(
    cams: &[Camera],
    x: &[Vec3],
    mut noise: impl FnMut(usize, usize) -> Vec2,
) -> MultiViewFrame {
    let views = cams
        .iter()
        .enumerate()
        .map(|(c, cam)| {
            let joints: Vec<Vec2> = x
                .iter()
                .enumerate()
                .map(|(j, &p)| cam.undistort_pixel(cam.project(p).unwrap() + noise(c, j)).unwrap())
                .collect();
            View { camera: c, joints, vis: vec![0.7; J] }
        })
        .collect();
    MultiViewFrame {
        frame: 0,
        person: 0,
        track: 0,
        views,
        truth: Some(Pose3d { joints: x.to_vec(), weight: vec![1.0; J] }),
        truth_id: None,
        triangulated: None,
    }
}

fn dataset(cams: Vec<Camera>, frames: Vec<MultiViewFrame>) -> Dataset {
    Dataset {
        skeleton: SkeletonKind::Body,
        markers: false,
        sequences: vec![Sequence { name: "t".into(), cameras: cams, frames }],
    }
}

#[test]
fn noise_free_triangulates_within_a_tenth_of_a_millimetre() {
    for n in [2, 4, 31] {
        let cams = dome(n);
        let frames = (0..6).map(|f| frame_from(&cams, &body(f), |_, _| Vec2::ZERO)).collect();
        let mut d = dataset(cams, frames);
        triangulate_dataset(&mut d, &TriangulateOptions::default());
        let e = error_vs_truth(&d).unwrap();
        println!(
            "noise-free, {n:2} cameras: mean {:.4} mm, worst joint {:.4} mm",
            e.mean_mm,
            e.per_joint_mm.iter().flatten().fold(0.0f64, |a, &b| a.max(b))
        );
        assert_eq!(e.count, 6 * J, "{n} cameras: every joint triangulated");
        assert!(
            e.per_joint_mm.iter().flatten().all(|&m| m < 0.1),
            "{n} cameras: {:?}",
            e.per_joint_mm
        );
    }
}

#[test]
fn one_gross_error_per_joint_is_rejected() {
    // every joint has one view 150-400 px off (a left/right swap or another person's limb)
    let cams = dome(6);
    let mut d = dataset(cams.clone(), vec![]);
    for f in 0..4 {
        let fr = frame_from(&cams, &body(f), |c, j| {
            if c == (j + f) % 6 {
                Vec2::new(150.0 + 10.0 * j as f32, -250.0)
            } else {
                Vec2::ZERO
            }
        });
        d.sequences[0].frames.push(fr);
    }
    triangulate_dataset(&mut d, &TriangulateOptions::default());
    let e = error_vs_truth(&d).unwrap();
    assert!(e.mean_mm < 0.1, "mean {} mm", e.mean_mm);
}

#[test]
fn noisy_detections_error_is_reported() {
    // A real detector (docs/synthetic.md, "The detector model"): medians of 6-14 px, heavy tails. Model: Gaussian 8 px per
    // coordinate (median distance ~9.4 px) plus 5 % gross errors of up to 120 px.
    let cams = dome(16);
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    let gauss = Normal::new(0.0f32, 8.0).unwrap();
    let frames: Vec<MultiViewFrame> = (0..40)
        .map(|f| {
            frame_from(&cams, &body(f), |_, _| {
                let mut n = Vec2::new(gauss.sample(&mut rng), gauss.sample(&mut rng));
                if rng.gen::<f32>() < 0.05 {
                    n += Vec2::new(rng.gen_range(-120.0..120.0), rng.gen_range(-120.0..120.0));
                }
                n
            })
        })
        .collect();
    let mut d = dataset(cams, frames);
    triangulate_dataset(&mut d, &TriangulateOptions::default());
    let e = error_vs_truth(&d).unwrap();
    println!(
        "noisy (8 px Gaussian + 5% gross, 16 views): mean {:.2} mm, median {:.2} mm over {} joints",
        e.mean_mm, e.median_mm, e.count
    );
    // 8 px at f ~ 1450 px and ~3 m is ~18 mm per coordinate per view; 16 views average that to
    // under 10 mm in 3D (measured: 9.1 mm mean with seed 7). A mean above 15 mm would mean the
    // gross errors leak into the estimate.
    assert!(e.mean_mm < 15.0, "mean {} mm", e.mean_mm);
    assert_eq!(e.count, 40 * J);
}

#[test]
fn parallel_dataset_matches_frame_by_frame() {
    let cams = dome(5);
    let frames: Vec<_> = (0..12)
        .map(|f| {
            frame_from(&cams, &body(f), |c, j| Vec2::new((c * j) as f32 * 0.3, -(j as f32) * 0.2))
        })
        .collect();
    let mut d = dataset(cams.clone(), frames.clone());
    let opts = TriangulateOptions::default();
    triangulate_dataset(&mut d, &opts);
    for (f, got) in frames.iter().zip(&d.sequences[0].frames) {
        assert_eq!(got.triangulated.as_ref().unwrap(), &triangulate_frame(f, &cams, J, &opts));
    }
}

#[test]
fn command_writes_a_drop_in_panoptic_ground_truth() {
    let fixture = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/panoptic/fx_seq");
    let out = std::env::temp_dir().join(format!("mvlift-tri-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let args = Args {
        data: fixture.clone(),
        data_format: mvlift::data::formats::DataFormat::Auto,
        keypoints: None,
        format: mvlift::triangulate::output::OutputFormat::Body3d,
        fps: None,
        y_up: false,
        out: out.clone(),
        force: false,
        skeleton: SkeletonKind::BodyHands,
        cameras: CameraSelection::default(),
        min_views: 2,
        people: mvlift::associate::People::All,
        skip_bad_frames: false,
        outlier_px: 60.0,
        cache: None,
        threads: 0,
    };
    let s = execute(&args).unwrap();
    assert_eq!(s.frames_written, 3);
    let e = s.error.unwrap();
    assert!(e.mean_mm < 0.1, "{}", e.mean_mm);
    // the written frame 0 reads back as the fixture's truth (cm -> mm both ways)
    let ours =
        read_bodies(&out.join("fx_seq/hdPose3d_stage1_coco19/body3DScene_00000000.json")).unwrap();
    let theirs =
        read_bodies(&fixture.join("hdPose3d_stage1_coco19/body3DScene_00000000.json")).unwrap();
    let subject = theirs.iter().find(|b| b.id == Some(3)).unwrap();
    assert_eq!(ours.len(), 1);
    for j in 0..J {
        assert!(ours[0].pose.has(j));
        assert!((ours[0].pose.joints[j] - subject.pose.joints[j]).length() < 0.1, "joint {j}");
    }
    // BodyCenter is written as the hips' midpoint
    let raw: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(
            out.join("fx_seq/hdPose3d_stage1_coco19/body3DScene_00000000.json"),
        )
        .unwrap(),
    )
    .unwrap();
    let j19 = raw["bodies"][0]["joints19"].as_array().unwrap();
    assert!((j19[2 * 4 + 1].as_f64().unwrap() - (-98.0)).abs() < 0.01);
    assert!(out.join("fx_seq/hdHand3d/handRecon3D_hd00000002.json").is_file());
    // an existing non-empty output is refused, not overwritten
    let again = execute(&args).unwrap_err().to_string();
    assert!(
        again.contains("already holds an output of `mvlift triangulate`")
            && again.contains("--force"),
        "{again}"
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn command_line_parses() {
    use clap::Parser;
    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        args: Args,
    }
    let cli = Cli::try_parse_from([
        "mvlift",
        "--data",
        "d",
        "--out",
        "o",
        "--skeleton",
        "body-hands",
        "--cameras",
        "00_01,00_02",
    ])
    .unwrap();
    assert_eq!(cli.args.skeleton, SkeletonKind::BodyHands);
    assert_eq!(cli.args.cameras, CameraSelection::Names(vec!["00_01".into(), "00_02".into()]));
    assert_eq!(cli.args.min_views, 2);
    let defaults = Cli::try_parse_from(["mvlift", "--data", "d", "--out", "o"]).unwrap();
    assert_eq!(defaults.args.cameras, CameraSelection::default());
    assert!(Cli::try_parse_from(["mvlift", "--data", "d", "--out", "o", "--skeleton", "hands"])
        .is_err());
}
