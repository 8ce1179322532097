//! The rigs other than the dome (`studio4`, `webcam`, `random`, `rolled4`): what they claim
//! (image sizes, focal lengths, distances, heights, tilt, roll, cameras all round), that the
//! subject stays in view, that the loader reads and triangulates their output exactly, and that
//! the dome's output did not change; and the rare poses' share of the motion.

use std::collections::BTreeSet;
use std::path::PathBuf;

mod common;

use glam::DVec3;
use mvlift::data::synth::generate::clips_for;
use mvlift::data::synth::motion::sequence::build_sequence;
use mvlift::data::synth::NoiseConfig;
use mvlift::data::synth::*;
use mvlift::loader::panoptic::load_dataset;
use mvlift::loader::LoadOptions;
use mvlift::skeleton::SkeletonKind;
use mvlift::triangulate::{error_vs_truth, triangulate_dataset, TriangulateOptions};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mvlift_synth_rigs_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Fraction of views in which at least 90 % of the subject's 19 body points project inside the
/// image, over every frame of `cfg`'s sequences, with every focal length times `zoom`.
fn views_seeing_the_subject(cfg: &SynthConfig, zoom: f64) -> f64 {
    let clips = clips_for(cfg).unwrap();
    let (mut good, mut all) = (0usize, 0usize);
    for s in 0..cfg.subjects {
        let (mut hd, _) = rig_for(cfg, s, 0);
        for c in &mut hd {
            c.k[0][0] *= zoom;
            c.k[1][1] *= zoom;
        }
        let truth = build_sequence(cfg, &clips, s, 0);
        for kp in &truth.subject_kp {
            for cam in &hd {
                let inside = kp
                    .body
                    .iter()
                    .filter(|p| cam.project(p.as_dvec3()).is_some_and(|(u, _)| cam.in_image(u)))
                    .count();
                good += (inside * 10 >= 9 * kp.body.len()) as usize;
                all += 1;
            }
        }
    }
    good as f64 / all as f64
}

#[test]
fn ring_rigs_are_what_they_claim_and_keep_the_subject_in_view() {
    for rig in [RigKind::Studio4, RigKind::Webcam, RigKind::Random] {
        let spec = rig.ring().unwrap();
        let cfg =
            SynthConfig { subjects: 6, frames_per_sequence: 40, ..SynthConfig::test_set(rig) };
        if rig == RigKind::Random {
            assert_eq!(cfg.cameras, 31, "random keeps the configured camera count");
        }
        let cfg = SynthConfig { cameras: cfg.cameras.min(8), ..cfg };
        let mut sizes = BTreeSet::new();
        let mut focals = Vec::new();
        let mut heights = Vec::new();
        let mut rolls = Vec::new();
        for s in 0..cfg.subjects {
            let (hd, vga) = rig_for(&cfg, s, 0);
            assert!(vga.is_empty());
            assert_eq!(hd.len(), spec.cameras.unwrap_or(cfg.cameras), "{rig:?}");
            let aim = DVec3::new(0.0, -0.5 * (spec.aim_height_mm.0 + spec.aim_height_mm.1), 0.0);
            // the aim height spans 0.8 m on the random rig: the distance to its middle is looser
            let slack = 0.5 * (spec.aim_height_mm.1 - spec.aim_height_mm.0) + 200.0;
            let mut azimuths = Vec::new();
            for c in &hd {
                sizes.insert((c.width, c.height));
                focals.push(c.k[0][0] / c.width.max(c.height) as f64);
                rolls.push(roll_deg(c));
                let d = (c.centre() - aim).length();
                assert!(
                    d > spec.distance_mm.0 - slack && d < spec.distance_mm.1 + slack,
                    "{rig:?} {} at {d} mm",
                    c.name
                );
                if let Some((lo, hi)) = spec.height_mm {
                    let h = -c.centre().y;
                    assert!(h >= lo - 60.0 && h <= hi + 60.0, "{rig:?} {} at height {h}", c.name);
                }
                let down = c.axis().y.asin().to_degrees();
                assert!(
                    down > spec.tilt_deg.0 - 3.0 && down < spec.tilt_deg.1 + 3.0,
                    "{rig:?} {} tilt {down}",
                    c.name
                );
                let [k1, k2, ..] = c.dist;
                assert!(
                    (spec.k1.0..=spec.k1.1).contains(&k1) && (spec.k2.0..=spec.k2.1).contains(&k2),
                    "{rig:?} {:?}",
                    c.dist
                );
                assert!(c.r_max > 0.5, "{rig:?} {} r_max {}", c.name, c.r_max);
                azimuths.push(c.centre().z.atan2(c.centre().x));
            }
            // cameras all round: no half-plane through the axis holds them all
            let one_side = azimuths.iter().any(|a| {
                azimuths
                    .iter()
                    .all(|b| (b - a).rem_euclid(std::f64::consts::TAU) < std::f64::consts::PI)
            });
            assert!(!one_side, "{rig:?}: every camera on one side {azimuths:?}");
            // each at its own height
            let (hmin, hmax) = hd
                .iter()
                .map(|c| -c.centre().y)
                .fold((f64::INFINITY, 0.0f64), |(a, b), h| (a.min(h), b.max(h)));
            assert!(hmax - hmin > 20.0, "{rig:?} heights {hmin}..{hmax}");
            heights.extend(hd.iter().map(|c| -c.centre().y));
        }
        let (hmin, hmax) =
            heights.iter().fold((f64::INFINITY, 0.0f64), |(a, b), &h| (a.min(h), b.max(h)));
        if rig == RigKind::Random {
            assert!(hmax - hmin > 1000.0, "random rigs' heights span only {hmin}..{hmax}");
        }
        // focal lengths over the image's longer side
        let (fmin, fmax) =
            focals.iter().fold((f64::INFINITY, 0.0f64), |(a, b), &f| (a.min(f), b.max(f)));
        let roll_max = rolls.iter().fold(0.0f64, |m, r| m.max(r.abs()));
        assert!(roll_max <= spec.roll_deg + 0.01, "{rig:?} rolled {roll_max} deg");
        match rig {
            RigKind::Studio4 => {
                assert_eq!(sizes, BTreeSet::from([(1088, 1920)]));
                assert!(
                    fmin >= 1600.0 / 1920.0 && fmax <= 1800.0 / 1920.0,
                    "studio4 focal {fmin}..{fmax}"
                );
            }
            RigKind::Webcam => {
                assert_eq!(sizes, BTreeSet::from([(640, 480)]));
                assert!(
                    fmin >= 500.0 / 640.0 && fmax <= 600.0 / 640.0,
                    "webcam focal {fmin}..{fmax}"
                );
            }
            _ => {
                assert!(sizes.len() >= 5, "random image sizes {sizes:?}");
                assert!(
                    sizes.iter().any(|(w, h)| w < h) && sizes.iter().any(|(w, h)| w > h),
                    "both orientations"
                );
                assert!(
                    (0.5..0.7).contains(&fmin) && fmax > 1.2 && fmax <= 1.9,
                    "random focal / side {fmin}..{fmax}"
                );
                assert!(roll_max > 20.0, "random rigs roll at most {roll_max} deg");
                let tilts: Vec<f64> = (0..cfg.subjects)
                    .flat_map(|s| rig_for(&cfg, s, 0).0)
                    .map(|c| c.axis().y.asin().to_degrees())
                    .collect();
                assert!(
                    tilts.iter().any(|&t| t < 8.0) && tilts.iter().any(|&t| t > 30.0),
                    "tilts {tilts:?}"
                );
            }
        }
        let (seen, zoomed) =
            (views_seeing_the_subject(&cfg, 1.0), views_seeing_the_subject(&cfg, 2.5));
        println!("{rig:?}: {:.1} % of views see at least 90 % of the body ({:.1} % at 2.5 times the focal length)", 100.0 * seen, 100.0 * zoomed);
        assert!(seen > 0.9, "{rig:?}: the subject is out of view too often ({seen})");
        assert!(
            zoomed < 0.7,
            "{rig:?}: the check would pass anything ({zoomed} at 2.5 times the focal length)"
        );
    }
}

/// A camera's roll about its optical axis against the world's up (-y), degrees: the angle the
/// image's up makes with the world's up projected into the image.
fn roll_deg(c: &RigCamera) -> f64 {
    let up = glam::DMat3::from_cols_array_2d(&c.r).transpose() * DVec3::new(0.0, -1.0, 0.0);
    up.x.atan2(-up.y).to_degrees()
}

#[test]
fn rolled4_is_hand_placed_strongly_rolled_and_sees_the_subject() {
    let cfg = SynthConfig {
        subjects: 6,
        frames_per_sequence: 40,
        ..SynthConfig::test_set(RigKind::Rolled4)
    };
    let (hd, vga) = rig_for(&cfg, 0, 0);
    assert_eq!((hd.len(), vga.len()), (4, 0));
    assert_eq!(rig_for(&cfg, 3, 0).0, hd, "one rig for the dataset");
    let rolls: Vec<f64> = hd.iter().map(roll_deg).collect();
    assert!(rolls.iter().all(|r| r.abs() > 12.0 && r.abs() < 31.0), "rolls {rolls:?}");
    assert!(
        rolls.iter().any(|r| r.abs() > 25.0)
            && rolls.iter().any(|&r| r > 0.0)
            && rolls.iter().any(|&r| r < 0.0),
        "rolls {rolls:?}"
    );
    let sizes: BTreeSet<(u32, u32)> = hd.iter().map(|c| (c.width, c.height)).collect();
    assert!(
        sizes.iter().any(|(w, h)| w < h) && sizes.iter().any(|(w, h)| w > h),
        "portrait and landscape {sizes:?}"
    );
    for c in &hd {
        c.to_camera().validate(std::path::Path::new("rolled4"), &c.name).unwrap();
    }
    let seen = views_seeing_the_subject(&cfg, 1.0);
    println!("Rolled4: {:.1} % of views see at least 90 % of the body", 100.0 * seen);
    assert!(seen > 0.9, "the subject is out of view too often ({seen})");
    assert!(views_seeing_the_subject(&cfg, 2.5) < 0.7);
}

#[test]
fn random_rigs_differ_per_sequence_and_fixed_rigs_do_not() {
    let random = SynthConfig { cameras: 4, ..SynthConfig::tiny() }.with_rig(RigKind::Random);
    assert_ne!(rig_for(&random, 0, 0).0, rig_for(&random, 1, 0).0);
    assert_ne!(rig_for(&random, 0, 0).0, rig_for(&random, 0, 1).0);
    let studio = SynthConfig::tiny().with_rig(RigKind::Studio4);
    assert_eq!(rig_for(&studio, 0, 0).0, rig_for(&studio, 1, 0).0);
    assert_ne!(
        rig_for(&studio, 0, 0).0,
        rig_for(&SynthConfig { seed: 1, ..studio.clone() }, 0, 0).0
    );
    // the dome is the dome of every sequence
    assert_eq!(rig_for(&SynthConfig::tiny(), 1, 0), dome_for(&SynthConfig::tiny()));
}

#[test]
fn loader_reads_and_triangulates_every_rig_noise_free() {
    let dir = scratch("loader");
    for rig in [RigKind::Studio4, RigKind::Webcam, RigKind::Random, RigKind::Rolled4] {
        let cfg = SynthConfig {
            noise: NoiseConfig::none(),
            subjects: 2,
            frames_per_sequence: 6,
            ..SynthConfig::tiny()
        }
        .with_rig(rig);
        let cfg = SynthConfig { cameras: cfg.cameras.min(6), ..cfg };
        let out = dir.join(rig.name());
        generate(&cfg, &out, false).unwrap();
        let manifest = std::fs::read_to_string(out.join(MANIFEST)).unwrap();
        assert!(
            manifest.contains(&format!("\"rig\": \"{}\"", rig.name())),
            "{rig:?}: the manifest records the rig"
        );
        let opts = LoadOptions { skeleton: SkeletonKind::Body, ..LoadOptions::default() };
        let (mut data, report) = load_dataset(&out, &opts).unwrap();
        assert_eq!(data.sequences.len(), 2);
        for (s, seq) in data.sequences.iter().enumerate() {
            let (hd, _) = rig_for(&cfg, s, 0);
            // the calibration's image sizes reach the loader, camera by camera
            let sizes: Vec<[u32; 2]> = seq.cameras.iter().map(|c| c.resolution).collect();
            assert_eq!(
                sizes,
                hd.iter().map(|c| [c.width, c.height]).collect::<Vec<_>>(),
                "{rig:?}"
            );
        }
        assert!(report.frames >= 10, "{rig:?}: {report}");
        triangulate_dataset(&mut data, &TriangulateOptions::default());
        let err = error_vs_truth(&data).unwrap();
        println!(
            "{rig:?} noise-free triangulation: mean {:.4} mm over {} joints",
            err.mean_mm, err.count
        );
        assert!(err.mean_mm < 0.5, "{rig:?}: noise-free triangulation error {} mm", err.mean_mm);
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// FNV-1a over every file of `root` (relative path and bytes, in path order as strings), with
/// the crate version in the contents replaced by `VERSION` so a version bump alone keeps it.
fn tree_hash(root: &std::path::Path) -> (u64, usize) {
    let contents = common::files_under(root);
    let mut files: Vec<(String, &Vec<u8>)> =
        contents.iter().map(|(p, b)| (p.to_string_lossy().replace('\\', "/"), b)).collect();
    files.sort();
    let mut bytes = Vec::new();
    for (f, b) in &files {
        let text =
            String::from_utf8(b.to_vec()).unwrap().replace(env!("CARGO_PKG_VERSION"), "VERSION");
        bytes.extend(f.as_bytes());
        bytes.push(0);
        bytes.extend(text.as_bytes());
        bytes.push(0);
    }
    (mvlift::data::batching::split::fnv1a(&bytes), files.len())
}

/// The dome's output is byte for byte what it was before there were other rigs: the hash was
/// taken of `mvlift synth --preset tiny` built from the commit before the rigs, and taken again
/// when the files came to be written by the formats' serde writers (issue 33: the same numbers,
/// read back identically, spelt as serde_json spells them). A deliberate change of the dome's
/// output updates it (and says so in its commit).
#[test]
fn dome_output_is_unchanged_by_the_rigs() {
    let dir = scratch("dome");
    generate(&SynthConfig::tiny(), &dir.join("d"), false).unwrap();
    assert_eq!(tree_hash(&dir.join("d")), (0x8426_085c_0cf8_4699, 67));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn rare_poses_take_their_fraction_of_the_shots() {
    use mvlift::data::synth::motion::procedural::RARE_PROGRAMS;
    use mvlift::data::synth::motion::sequence::Source;
    let clips = |cfg: &SynthConfig| clips_for(cfg).unwrap();
    let rare_frames = |cfg: &SynthConfig| -> (usize, usize) {
        let c = clips(cfg);
        (0..4).flat_map(|s| build_sequence(cfg, &c, s, 0).sources).fold((0, 0), |(r, n), src| {
            (r + matches!(src, Source::Procedural(p) if RARE_PROGRAMS.contains(&p)) as usize, n + 1)
        })
    };
    let mut cfg = SynthConfig { subjects: 4, frames_per_sequence: 600, ..SynthConfig::tiny() };
    assert_eq!(rare_frames(&cfg).0, 0, "none by default");
    cfg.motion.rare_poses = 1.0;
    let (r, n) = rare_frames(&cfg);
    assert_eq!(r, n, "all shots rare at 1");
    cfg.motion.rare_poses = 0.3;
    let (r, n) = rare_frames(&cfg);
    assert!(r > n / 10 && r < n / 2, "{r} of {n} frames rare at 0.3");
    assert!(serde_json::to_string(&cfg).unwrap().contains("rare_poses"));
    cfg.motion.rare_poses = 1.5;
    assert!(cfg.validate().unwrap_err().to_string().contains("motion.rare_poses"));
}

#[test]
fn rig_seed_films_other_people_with_the_same_cameras() {
    let a = SynthConfig { seed: 1, ..SynthConfig::test_set(RigKind::Studio4) };
    let b = SynthConfig { seed: 2, rig_seed: Some(1), ..a.clone() };
    let c = SynthConfig { seed: 2, ..a.clone() };
    let k_r_t = |cfg: &SynthConfig| {
        rig_for(cfg, 0, 0).0.iter().map(|cam| (cam.k, cam.r, cam.t)).collect::<Vec<_>>()
    };
    assert_eq!(k_r_t(&a), k_r_t(&b), "the same rig_seed must give the same cameras");
    assert_ne!(k_r_t(&a), k_r_t(&c), "without rig_seed another seed draws another rig");
    for (x, y) in
        [(&a, &b), (&a.clone().with_rig(RigKind::Dome), &b.clone().with_rig(RigKind::Dome))]
    {
        assert_eq!(k_r_t(x), k_r_t(y));
    }
    let clips = clips_for(&a).unwrap();
    let (pa, pb) = (build_sequence(&a, &clips, 0, 0), build_sequence(&b, &clips, 0, 0));
    assert_ne!(
        pa.subject_kp[0].body, pb.subject_kp[0].body,
        "another seed must film another person"
    );
    // absent, it is left out of the serialised config (the dataset hashes stay as they were)
    assert!(!serde_json::to_string(&a).unwrap().contains("rig_seed"));
}
