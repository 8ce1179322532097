//! The synthetic rig end to end: determinism, dome geometry, detector statistics against
//! the measured OpenPose figures (docs/synthetic.md, "The detector model"), retargeting, and round trips through the Panoptic
//! loader and the triangulation. Datasets here are tiny (a few frames, a few cameras).

use std::path::{Path, PathBuf};

mod common;

use glam::DVec3;
use mvlift::data::synth::body::tree::{N_JOINTS, PARENTS};
use mvlift::data::synth::detector::frame::{frame_detections, Filming};
use mvlift::data::synth::generate::clips_for;
use mvlift::data::synth::motion::sequence::{build_sequence, Source};
use mvlift::data::synth::*;
use mvlift::loader::panoptic::load_dataset;
use mvlift::loader::LoadOptions;
use mvlift::skeleton::SkeletonKind;
use mvlift::triangulate::{error_vs_truth, triangulate_dataset, TriangulateOptions};

/// A fresh, empty scratch folder for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mvlift_synth_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn synth_is_deterministic_from_the_seed() {
    let dir = scratch("determinism");
    let cfg = SynthConfig { seed: 7, ..SynthConfig::tiny() };
    let a = generate(&cfg, &dir.join("a"), false).unwrap();
    generate(&cfg, &dir.join("b"), false).unwrap();
    generate(&SynthConfig { seed: 8, ..cfg.clone() }, &dir.join("c"), false).unwrap();
    let (fa, fb, fc) = (
        common::files_under(&dir.join("a")),
        common::files_under(&dir.join("b")),
        common::files_under(&dir.join("c")),
    );
    // 2 sequences x (calibration + 4 x (body + hands + 6 cameras)) + manifest
    assert_eq!(fa.len(), 2 * (1 + 4 * (2 + 6)) + 1);
    assert_eq!(a.files, fa.len());
    assert_eq!(fa.keys().collect::<Vec<_>>(), fb.keys().collect::<Vec<_>>());
    for (k, v) in &fa {
        assert!(v == &fb[k], "{} differs between two runs with the same seed", k.display());
    }
    let differ = fa.iter().filter(|(k, v)| fc.get(*k).is_some_and(|w| w != *v)).count();
    assert!(differ > fa.len() / 2, "only {differ} of {} files changed with the seed", fa.len());
    // the temporary folder is gone and the manifest says what was made
    let leftovers: Vec<_> =
        std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(leftovers.len(), 3, "{leftovers:?}");
    let manifest: serde_json::Value = serde_json::from_slice(&fa[Path::new(MANIFEST)]).unwrap();
    assert_eq!(manifest["seed"], 7);
    assert_eq!(manifest["counts"]["frames"], 8);
    assert_eq!(manifest["mvlift_version"], env!("CARGO_PKG_VERSION"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn synth_dome_geometry_matches_panoptic() {
    let (hd, vga) = dome_for(&SynthConfig::quick());
    assert_eq!(hd.len(), 31);
    assert_eq!(vga.len(), 2);
    assert!(vga.iter().all(|c| c.kind == "vga" && c.width == 640));
    let centre = DVec3::new(0.0, -1000.0, 0.0); // 1 m above the floor, world -y up
    let (mut hmin, mut hmax) = (f64::INFINITY, 0.0f64);
    let mut octants = [0; 8];
    for (i, c) in hd.iter().enumerate() {
        assert_eq!(c.name, format!("00_{i:02}"));
        assert_eq!((c.width, c.height, c.kind), (1920, 1080, "hd"));
        let p = c.centre();
        let r = (p - centre).length();
        assert!((3100.0..=3300.0).contains(&r), "{} at {r} mm from the dome centre", c.name);
        let h = -p.y;
        assert!((1000.0..=3200.0).contains(&h), "{} at height {h}", c.name);
        hmin = hmin.min(h);
        hmax = hmax.max(h);
        // aimed near the centre: the optical axis passes within 20 cm of it
        let to = centre - p;
        let miss = (to - c.axis() * to.dot(c.axis())).length();
        assert!(miss < 200.0, "{} misses the centre by {miss} mm", c.name);
        let az = p.z.atan2(p.x);
        octants[(((az + std::f64::consts::PI) / (std::f64::consts::PI / 4.0)) as usize).min(7)] +=
            1;
        let k = c.k;
        assert!(
            (1400.0..=1650.0).contains(&k[0][0]) && (1400.0..=1655.0).contains(&k[1][1]),
            "{} focal {k:?}",
            c.name
        );
        assert!(
            (k[0][2] - 960.0).abs() < 20.0 && (k[1][2] - 540.0).abs() < 20.0,
            "{} principal point",
            c.name
        );
        assert!((0.5..=1.5).contains(&k[0][1].abs()), "{} skew {}", c.name, k[0][1]);
        let [k1, k2, p1, p2, k3] = c.dist;
        assert!(
            (-0.29..=-0.22).contains(&k1) && (0.16..=0.22).contains(&k2) && k3.abs() <= 0.06,
            "{} {:?}",
            c.name,
            c.dist
        );
        assert!(p1.abs() <= 2e-4 && p2.abs() <= 2e-4);
    }
    assert!(hmin < 1200.0 && hmax > 3000.0, "heights span {hmin}..{hmax}");
    assert!(octants.iter().all(|&n| n >= 2), "cameras all round: {octants:?}");
}

#[test]
fn synth_detector_noise_matches_design_figures() {
    let cfg = SynthConfig { subjects: 6, frames_per_sequence: 30, ..SynthConfig::quick() };
    let clips = clips_for(&cfg).unwrap();
    let (hd, _) = dome_for(&cfg);
    let mut stats = DetectorStats::default();
    for s in 0..cfg.subjects {
        let truth = build_sequence(&cfg, &clips, s, 0);
        for f in 0..truth.subject_kp.len() {
            frame_detections(
                &Filming { cfg: &cfg, hd: &hd, truth: &truth, s, m: 0 },
                f,
                &mut stats,
            );
        }
    }
    // A real OpenPose capture (docs/synthetic.md, "The detector model"): medians nose 6, shoulders 9-11, elbows 10-14, wrists 10-13, hips 10, knees
    // 10-12, ankles 11-13 px; 90th percentiles 20-60 px; confidence medians 0.5-0.66. Each range
    // is widened by about 1 px for the sampling spread of 7 000 views.
    let want = [
        (Family::Nose, 5.0, 7.5),
        (Family::Shoulders, 8.5, 11.5),
        (Family::Elbows, 10.0, 14.0),
        (Family::Wrists, 10.0, 13.0),
        (Family::Hips, 9.0, 11.0),
        (Family::Knees, 10.0, 12.5),
        (Family::Ankles, 11.0, 13.5),
        (Family::Eyes, 5.0, 8.0),
        (Family::Ears, 8.0, 12.0),
        (Family::Fingers, 10.0, 16.0),
    ];
    for (fam, lo, hi) in want {
        let med = stats.error_quantile(fam, 0.5).unwrap();
        let p90 = stats.error_quantile(fam, 0.9).unwrap();
        println!(
            "{:10} median {med:5.2} px  p90 {p90:5.1} px  conf {:.2}  reported {:.2}",
            fam.name(),
            stats.confidence_median(fam).unwrap(),
            stats.reported_fraction(fam)
        );
        assert!((lo..=hi).contains(&med), "{} median {med} px not in [{lo}, {hi}]", fam.name());
        assert!(
            (18.0..=60.0).contains(&p90),
            "{} p90 {p90} px: tails should be heavy, not wild",
            fam.name()
        );
        assert!(p90 > 2.5 * med, "{} p90 {p90} vs median {med}: not heavy-tailed", fam.name());
    }
    for fam in [
        Family::Shoulders,
        Family::Elbows,
        Family::Wrists,
        Family::Hips,
        Family::Knees,
        Family::Ankles,
    ] {
        let c = stats.confidence_median(fam).unwrap();
        assert!((0.48..=0.68).contains(&c), "{} confidence median {c}", fam.name());
        // confidence correlates with the error: low-confidence keypoints are much worse
        let by = stats.error_by_confidence(fam);
        let low = by[1].unwrap();
        let high = by[7].unwrap();
        assert!(
            low > 2.0 * high,
            "{}: error {low} px at confidence 0.1-0.2 vs {high} px at 0.7-0.8",
            fam.name()
        );
        let rep = stats.reported_fraction(fam);
        assert!((0.75..0.99).contains(&rep), "{} reported fraction {rep}", fam.name());
    }
    assert!(stats.gross > 0 && stats.swaps > 0);
    // a second person in some views, not all: the bystander stands outside the camera ring
    assert!(
        stats.bystander_views > 0 && stats.bystander_views < stats.views / 2,
        "{} bystander views",
        stats.bystander_views
    );
}

fn bone_errors(cfg: &SynthConfig, subjects: usize) -> (f32, usize) {
    let clips = clips_for(cfg).unwrap();
    let mut worst = 0.0f32;
    let mut frames = 0;
    for s in 0..subjects {
        let truth = build_sequence(cfg, &clips, s, 0);
        for (pose, src) in truth.poses.iter().zip(&truth.sources) {
            if cfg.motion.procedural == 0.0 {
                assert!(matches!(src, Source::Mocap { .. }));
            }
            assert!(pose.is_finite());
            for i in 1..N_JOINTS {
                let len = (pose.joints[i] - pose.joints[PARENTS[i] as usize]).length();
                worst = worst.max((len - truth.subject.bones[i]).abs());
            }
            // moving within about a metre of the centre
            let p = pose.joints[0];
            assert!((p.x * p.x + p.z * p.z).sqrt() < 1400.0, "pelvis at {p}");
            frames += 1;
        }
        assert!(truth.subject_kp.iter().all(|k| k.is_finite()));
    }
    (worst, frames)
}

#[test]
fn retargeted_mocap_has_the_subjects_bone_lengths() {
    let mut cfg = SynthConfig { frames_per_sequence: 200, ..SynthConfig::quick() };
    cfg.motion.mocap = 1.0;
    cfg.motion.procedural = 0.0;
    let (worst, frames) = bone_errors(&cfg, 8);
    assert_eq!(frames, 8 * 200);
    // f32 arithmetic on coordinates of ~1000 mm: 1e-4 mm resolution
    assert!(worst < 0.01, "a retargeted bone is off by {worst} mm");
    cfg.motion.mocap = 0.0;
    cfg.motion.procedural = 1.0;
    let (worst, _) = bone_errors(&cfg, 4);
    assert!(worst < 0.01, "a procedural bone is off by {worst} mm");
}

#[test]
fn loader_reads_synth_output_with_hands_and_camera_filter() {
    let dir = scratch("loader");
    let out = dir.join("data");
    let cfg = SynthConfig::tiny();
    let summary = generate(&cfg, &out, false).unwrap();
    let opts = LoadOptions { skeleton: SkeletonKind::BodyHands, ..LoadOptions::default() };
    let (data, report) = load_dataset(&out, &opts).unwrap();
    assert_eq!(data.sequences.len(), 2);
    assert_eq!(data.sequences[0].name, "synth_s00_m0");
    for s in &data.sequences {
        // the VGA entries are in the calibration but filtered out by cameras = "hd"
        assert_eq!(s.cameras.len(), cfg.cameras);
        assert!(s.cameras.iter().all(|c| c.name.starts_with("00_")));
    }
    assert_eq!(report.frames + report.too_few_views, summary.frames);
    assert!(report.frames >= summary.frames - 1, "{report}");
    for f in data.sequences.iter().flat_map(|s| &s.frames) {
        let truth = f.truth.as_ref().expect("synthetic frames have 3D truth");
        assert_eq!(truth.weight.iter().filter(|&&w| w > 0.0).count(), 60, "body and both hands");
        assert!(truth.joints.iter().all(|p| p.is_finite()));
        for v in &f.views {
            assert!(
                v.joints.iter().all(|p| p.is_finite())
                    && v.vis.iter().all(|w| (0.0..=1.0).contains(w))
            );
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn noise_free_synth_triangulates_within_0_1_mm() {
    let dir = scratch("noisefree");
    let out = dir.join("data");
    let cfg =
        SynthConfig { noise: NoiseConfig::none(), frames_per_sequence: 6, ..SynthConfig::tiny() };
    generate(&cfg, &out, false).unwrap();
    let opts = LoadOptions { skeleton: SkeletonKind::BodyHands, ..LoadOptions::default() };
    let (mut data, _) = load_dataset(&out, &opts).unwrap();
    assert_eq!(data.num_frames(), 12);
    triangulate_dataset(&mut data, &TriangulateOptions::default());
    let err = error_vs_truth(&data).unwrap();
    let worst = err.per_joint_mm.iter().flatten().fold(0.0f64, |a, &b| a.max(b));
    println!(
        "noise-free: mean {:.5} mm, median {:.5} mm, worst joint mean {worst:.5} mm over {} joints",
        err.mean_mm, err.median_mm, err.count
    );
    assert!(err.count > 12 * 50, "only {} joints triangulated", err.count);
    assert!(
        err.mean_mm < 0.1 && worst < 0.1,
        "noise-free triangulation error {} mm (worst joint {worst})",
        err.mean_mm
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn default_noise_triangulation_error_is_reported() {
    let dir = scratch("noisy");
    let out = dir.join("data");
    let cfg = SynthConfig {
        subjects: 3,
        frames_per_sequence: 8,
        cameras: 31,
        hands: false,
        ..SynthConfig::tiny()
    };
    generate(&cfg, &out, false).unwrap();
    let (mut data, report) = load_dataset(&out, &LoadOptions::default()).unwrap();
    triangulate_dataset(&mut data, &TriangulateOptions::default());
    let err = error_vs_truth(&data).unwrap();
    println!("default noise, 31 cameras: {report}");
    println!("triangulation vs truth: mean {:.1} mm, median {:.1} mm", err.mean_mm, err.median_mm);
    for (k, e) in err.per_joint_mm.iter().enumerate() {
        println!(
            "  {:10} {}",
            mvlift::skeleton::COCO18_NAMES[k],
            e.map_or("-".into(), |e| format!("{e:.1} mm"))
        );
    }
    // noisy detections give a real error, but 31 robustly combined views keep it small
    assert!(err.mean_mm > 1.0 && err.mean_mm < 40.0, "mean {} mm", err.mean_mm);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn edge_clamps_are_read_as_missing_and_confident_errors_do_not_reach_the_3d() {
    // issue 11's artefacts at inflated rates, on a small rig (6 cameras) where few views see a
    // joint: 2 % of keypoints clamped to an edge with confidence 0.6-0.7, and half of the gross
    // errors reported with a normal confidence
    let dir = scratch("artefacts");
    let out = dir.join("data");
    let noise =
        NoiseConfig { edge_clamp_rate: 0.02, confident_gross: 0.5, ..NoiseConfig::default() };
    let cfg = SynthConfig {
        subjects: 3,
        frames_per_sequence: 20,
        cameras: 6,
        hands: false,
        noise,
        ..SynthConfig::tiny()
    };
    let summary = generate(&cfg, &out, false).unwrap();
    assert!(summary.stats.edge_clamped > 0);
    let (mut data, report) = load_dataset(&out, &LoadOptions::default()).unwrap();
    println!("{report}");
    // ~2 % of 18 joints x 60 frames per camera, for the subject alone
    assert_eq!(
        report.dropped_keypoints.len(),
        6,
        "every camera has edge-clamped keypoints: {:?}",
        report.dropped_keypoints
    );
    assert!(
        report.dropped_keypoints.values().all(|d| d.edge_clamped >= 5),
        "{:?}",
        report.dropped_keypoints
    );
    // what the loader keeps has no coordinate at an edge
    for s in &data.sequences {
        for v in s.frames.iter().flat_map(|f| &f.views) {
            for (p, &w) in v.joints.iter().zip(&v.vis) {
                let raw = s.cameras[v.camera].distort_pixel(*p);
                assert!(
                    w == 0.0 || (raw.x > 0.5 && raw.y > 0.5),
                    "a kept keypoint at {raw} (raw px)"
                );
            }
        }
    }
    let tri = triangulate_dataset(&mut data, &TriangulateOptions::default());
    let err = error_vs_truth(&data).unwrap();
    println!("{tri}\nvs truth: mean {:.1} mm, p99 {:.1} mm, max {:.1} mm, {} joints > 300 mm ({} seen by >= 3 correct views)", err.mean_mm, err.p99_mm, err.max_mm, err.far, err.far_seen_by_3_correct);
    assert_eq!(
        err.far_seen_by_3_correct, 0,
        "a joint that three correct views saw was placed far off"
    );
    // weights are the triangulation's confidences: above Panoptic's 0.1 where present
    let weights: Vec<f32> = data
        .sequences
        .iter()
        .flat_map(|s| &s.frames)
        .flat_map(|f| f.triangulated.as_ref().unwrap().weight.clone())
        .collect();
    assert!(weights.iter().all(|&w| w == 0.0 || (w > 0.1 && w <= 1.0)));
    assert!(
        weights.iter().any(|&w| w > 0.0 && w < 0.9),
        "confidences vary with the views and residuals"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_requests_fail_clearly_and_leave_nothing() {
    let dir = scratch("bad");
    let out = dir.join("data");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("keep.txt"), "user data").unwrap();
    let err = generate(&SynthConfig::tiny(), &out, false).unwrap_err().to_string();
    assert!(err.contains("already exists"), "{err}");
    assert_eq!(std::fs::read_to_string(out.join("keep.txt")).unwrap(), "user data");

    let cfg = SynthConfig { mocap_dir: dir.join("no_such_clips"), ..SynthConfig::tiny() };
    let err = generate(&cfg, &dir.join("other"), false).unwrap_err().to_string();
    assert!(err.contains("mocap_dir") && err.contains("no_such_clips"), "{err}");
    assert!(!dir.join("other").exists());

    let cfg = SynthConfig { frames_per_sequence: 0, ..SynthConfig::tiny() };
    let err = generate(&cfg, &dir.join("other"), false).unwrap_err().to_string();
    assert!(err.contains("frames_per_sequence"), "{err}");
    // nothing half-written was left beside the outputs
    let names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    assert_eq!(names, ["data"]);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn occlusion_is_depth_ordered_the_head_hides_the_nose_from_behind() {
    use mvlift::data::synth::keypoints::c19;
    let mut cfg = SynthConfig { subjects: 4, frames_per_sequence: 20, ..SynthConfig::quick() };
    cfg.noise.second_person = 0.0;
    cfg.noise.split_rate = 0.0;
    cfg.noise.drop_rate = 0.0;
    let clips = clips_for(&cfg).unwrap();
    let (hd, _) = dome_for(&cfg);
    let mut stats = DetectorStats::default();
    // (reported, seen) of the nose, from in front and from behind
    let (mut front, mut back) = ((0, 0), (0, 0));
    for s in 0..cfg.subjects {
        let truth = build_sequence(&cfg, &clips, s, 0);
        for f in 0..truth.subject_kp.len() {
            let at = Filming { cfg: &cfg, hd: &hd, truth: &truth, s, m: 0 };
            let dets = frame_detections(&at, f, &mut stats);
            let b = &truth.subject_kp[f].body;
            let up = (b[c19::NECK] - b[c19::BODY_CENTER]).normalize();
            let right = (b[c19::R_SHOULDER] - b[c19::L_SHOULDER]).normalize();
            let fwd = up.cross(right);
            for (cam, people) in hd.iter().zip(&dets) {
                let Some(p) = people.first() else { continue };
                if up.dot(glam::Vec3::NEG_Y) < 0.8 {
                    continue; // upright poses only, so that "behind" means behind
                }
                let facing = fwd.dot((cam.centre().as_vec3() - b[c19::NECK]).normalize());
                let got = (p.body[0][2] > 0.0) as usize; // COCO-18 0 = Nose
                if facing > 0.7 {
                    front = (front.0 + got, front.1 + 1);
                } else if facing < -0.7 {
                    back = (back.0 + got, back.1 + 1);
                }
            }
        }
    }
    let (fr, br) = (front.0 as f64 / front.1 as f64, back.0 as f64 / back.1 as f64);
    println!(
        "nose reported from the front {fr:.2} ({} views), from behind {br:.2} ({} views)",
        front.1, back.1
    );
    assert!(front.1 > 50 && back.1 > 50);
    // from behind it is hidden (missing with p = 0.35, else reported as a guess)
    assert!(fr > 0.9 && br < 0.8 && fr - br > 0.2, "front {fr}, behind {br}");
}

/// A crowd of `people` on the tiny preset's size, procedural motion only.
fn crowd_config(people: usize) -> SynthConfig {
    let mut cfg = SynthConfig {
        subjects: 2,
        frames_per_sequence: 20,
        cameras: 8,
        people,
        ..SynthConfig::tiny()
    };
    cfg.motion.mocap = 0.0;
    cfg.motion.procedural = 1.0;
    cfg
}

#[test]
fn crowds_hold_every_person_with_an_id_in_no_order_and_alone_copies() {
    use mvlift::data::formats::panoptic::truth3d::read_bodies;
    use mvlift::data::synth::detector::frame::frame_detections_labelled;
    use mvlift::data::synth::motion::crowd::build_crowd;
    let dir = scratch("crowd");
    let mut cfg = crowd_config(3);
    cfg.crowd.alone = true;
    cfg.crowd.poster = 1.0;
    let s = generate(&cfg, &dir.join("d"), false).unwrap();
    // 2 scenes and 3 lone copies of each
    let names: Vec<&str> = s.sequences.iter().map(|q| q.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "synth_s00_m0",
            "synth_s00_m0_p0",
            "synth_s00_m0_p1",
            "synth_s00_m0_p2",
            "synth_s01_m0",
            "synth_s01_m0_p0",
            "synth_s01_m0_p1",
            "synth_s01_m0_p2"
        ]
    );
    let crowd =
        read_bodies(&dir.join("d/synth_s00_m0/hdPose3d_stage1_coco19/body3DScene_00000007.json"))
            .unwrap();
    assert_eq!(crowd.iter().map(|b| b.id).collect::<Vec<_>>(), [Some(0), Some(1), Some(2)]);
    let alone = read_bodies(
        &dir.join("d/synth_s00_m0_p2/hdPose3d_stage1_coco19/body3DScene_00000007.json"),
    )
    .unwrap();
    assert_eq!(alone.len(), 1);
    assert_eq!(alone[0], crowd[2], "the person alone is the crowd's person 2");
    // people walk around each other: pelvises (hips' midpoint) stay apart
    let mid = |b: &mvlift::data::formats::panoptic::truth3d::Body3d| {
        (b.pose.joints[8] + b.pose.joints[11]) * 0.5
    };
    for (a, b) in [(0, 1), (0, 2), (1, 2)] {
        assert!((mid(&crowd[a]) - mid(&crowd[b])).length() > 400.0);
    }
    // labels: everyone in most views, in varying order, and every camera's poster
    let clips = clips_for(&cfg).unwrap();
    let truth = build_crowd(&cfg, &clips, 0, 0);
    let (hd, _) = rig_for(&cfg, 0, 0);
    let mut stats = DetectorStats::default();
    let (mut first, mut posters, mut views) = (std::collections::BTreeSet::new(), 0, 0);
    for f in 0..cfg.frames_per_sequence {
        let at = Filming { cfg: &cfg, hd: &hd, truth: &truth, s: 0, m: 0 };
        for dets in frame_detections_labelled(&at, f, &mut stats) {
            views += dets.iter().filter(|(_, l)| matches!(l, Label::Person(_))).count();
            posters += dets.iter().filter(|(_, l)| *l == Label::Spurious).count();
            if let Some((_, l)) = dets.first() {
                first.insert(format!("{l:?}"));
            }
        }
    }
    assert!(views > 3 * 8 * 20 * 8 / 10, "{views} person-views");
    assert!(first.len() >= 3, "every person comes first somewhere: {first:?}");
    assert!(posters >= 20 * 6, "{posters} posters in 8 cameras x 20 frames");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn joints_behind_another_person_are_taken_from_them_at_the_rate_asked() {
    use mvlift::data::synth::detector::frame::crowd_detections;
    use mvlift::data::synth::motion::crowd::build_crowd;
    // how many of person k's reported keypoints sit within 3 px of another person's exact
    // projection of the same joint (where "taken" puts them, with its noise)
    let count = |taken: f32| {
        let mut cfg = crowd_config(3);
        cfg.noise = NoiseConfig::none();
        cfg.crowd.taken = taken;
        cfg.crowd.poster = 0.0;
        cfg.crowd.reflection = 0.0;
        let truth = build_crowd(&cfg, &[], 0, 0);
        let (hd, _) = rig_for(&cfg, 0, 0);
        let map = mvlift::skeleton::coco19_to_coco18();
        let mut stats = DetectorStats::default();
        let mut near_other = 0;
        for f in 0..cfg.frames_per_sequence {
            let kp =
                |k: usize| if k == 0 { &truth.subject_kp[f] } else { &truth.crowd[k - 1].1[f] };
            let at = Filming { cfg: &cfg, hd: &hd, truth: &truth, s: 0, m: 0 };
            for (cam, dets) in hd.iter().zip(crowd_detections(&at, f, &mut stats)) {
                for (d, l) in dets {
                    let Label::Person(k) = l else { continue };
                    for (j, &c) in map.iter().enumerate() {
                        let [x, y, conf] = d.body[j];
                        if conf <= 0.0 {
                            continue;
                        }
                        let at = glam::DVec2::new(x as f64, y as f64);
                        let own = cam
                            .project(kp(k as usize).body[c].as_dvec3())
                            .map(|u| (u.0 - at).length());
                        let other = (0..3)
                            .filter(|&o| o != k as usize)
                            .filter_map(|o| cam.project(kp(o).body[c].as_dvec3()))
                            .map(|u| (u.0 - at).length())
                            .fold(f64::INFINITY, f64::min);
                        near_other += (other < 3.0 && own.is_none_or(|e| e > 20.0)) as usize;
                    }
                }
            }
        }
        near_other
    };
    let (never, always) = (count(0.0), count(1.0));
    assert_eq!(never, 0);
    assert!(always > 20, "{always} keypoints taken from the person in front");
}

#[test]
fn crowd_settings_are_checked() {
    let mut cfg = crowd_config(5);
    assert!(cfg.validate().unwrap_err().to_string().contains("people"));
    cfg.people = 2;
    cfg.crowd.taken = 1.5;
    assert!(cfg.validate().unwrap_err().to_string().contains("crowd.taken"));
    // a lone subject's config says nothing of crowds (its datasets keep their bytes)
    let text = serde_json::to_string(&SynthConfig::tiny()).unwrap();
    assert!(!text.contains("people") && !text.contains("crowd"), "{text}");
    assert!(serde_json::to_string(&crowd_config(2)).unwrap().contains("\"people\":2"));
}
