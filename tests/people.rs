//! Everyone in the scene: one frame's detections matched across views and the subject chosen by
//! agreement between views (`mvlift::associate`, the tests at the end); then through the loader,
//! people tracked with stable ids, one subject chosen by the rule a confident intruder cannot win,
//! crowd scenes of the synthetic rig, the cache, the triangulate command's outputs, training
//! samples and per-person evaluation.

mod common;

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use common::ring::{person, pixels, ring, J};
use glam::{Vec2, Vec3};
use mvlift::associate::hypothesis::{assemble, choose_subject, SubjectOptions};
use mvlift::associate::People;
use mvlift::camera::Camera;
use mvlift::data::formats::openpose::PersonKeypoints;
use mvlift::data::formats::panoptic::truth3d::read_bodies;
use mvlift::data::synth::{generate, SynthConfig};
use mvlift::loader::cache::{load_cached, CacheStatus};
use mvlift::loader::panoptic::load_dataset;
use mvlift::loader::LoadOptions;
use mvlift::skeleton::coco19_to_coco18;
use mvlift::triangulate::{triangulate_dataset, TriangulateOptions};

/// `[x, y, c]` per joint of `body` in `cam`, with a deterministic pseudo-noise of `noise` px.
fn keypoints(cam: &Camera, body: &[Vec3], noise: f32, salt: usize, c: f32) -> Vec<[f32; 3]> {
    pixels(cam, body, noise, salt).into_iter().map(|u| [u.x, u.y, c]).collect()
}

/// Writes a Panoptic sequence folder `dir` (named as its leaf): the calibration of `cams`, and per
/// frame the OpenPose files `people[f][c]` and a 3D file with `truth[f]` as (id, COCO-18 mm).
fn write_sequence(
    dir: &Path,
    cams: &[Camera],
    people: &[Vec<Vec<Vec<[f32; 3]>>>],
    truth: &[Vec<(i64, Vec<Vec3>)>],
) {
    let name = dir.file_name().unwrap().to_str().unwrap();
    let cameras: Vec<serde_json::Value> = cams
        .iter()
        .map(|c| {
            let t = c.t / 10.0;
            serde_json::json!({"name": c.name, "type": "hd", "resolution": c.resolution, "panel": 0, "node": 0,
                "K": c.k_rows().chunks(3).map(|r| r.to_vec()).collect::<Vec<_>>(), "distCoef": [0.0, 0.0, 0.0, 0.0, 0.0],
                "R": c.r_rows().chunks(3).map(|r| r.to_vec()).collect::<Vec<_>>(), "t": [[t.x], [t.y], [t.z]]})
        })
        .collect();
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(
        dir.join(format!("calibration_{name}.json")),
        serde_json::json!({"cameras": cameras}).to_string(),
    )
    .unwrap();
    let map = coco19_to_coco18();
    for (f, (frame, bodies)) in people.iter().zip(truth).enumerate() {
        for (c, dets) in frame.iter().enumerate() {
            let folder = dir.join("openpose").join(format!("hd_{}", cams[c].name));
            std::fs::create_dir_all(&folder).unwrap();
            let people: Vec<serde_json::Value> = dets.iter().map(|d| serde_json::json!({"pose_keypoints_2d": d.iter().flatten().collect::<Vec<_>>()})).collect();
            std::fs::write(
                folder.join(format!("{name}_{f:012}_keypoints.json")),
                serde_json::json!({"people": people}).to_string(),
            )
            .unwrap();
        }
        let bodies: Vec<serde_json::Value> = bodies
            .iter()
            .map(|(id, b)| {
                let mut j19 = vec![0.0f32; 76];
                for (k, &q) in map.iter().enumerate() {
                    j19[4 * q..4 * q + 4].copy_from_slice(&[
                        b[k].x / 10.0,
                        b[k].y / 10.0,
                        b[k].z / 10.0,
                        1.0,
                    ]);
                }
                serde_json::json!({"id": id, "joints19": j19})
            })
            .collect();
        let d3 = dir.join("hdPose3d_stage1_coco19");
        std::fs::create_dir_all(&d3).unwrap();
        std::fs::write(
            d3.join(format!("body3DScene_{f:08}.json")),
            serde_json::json!({"bodies": bodies}).to_string(),
        )
        .unwrap();
    }
}

/// Per camera, each person's `[x, y, c]` per joint (one frame).
type Detections = Vec<Vec<Vec<[f32; 3]>>>;

/// The intruder scene of issue 24: four cameras; the subject (truth id 3) is seen whole by all
/// four with a real detector's noise and modest confidence; an intruder (id 7) is seen by all
/// four too, exactly and at confidence 0.95, but half of their joints lie outside camera 3's
/// image (written past its right edge; the loader reads them as missing). From frame `cut` on
/// (if any) the subject stands 1.2 m away, as after a cut in the footage: a new track.
fn intruder_scene(dir: &Path, frames: usize, cut: Option<usize>) -> (Vec<Camera>, Detections) {
    let cams = ring(4);
    let mut people = Vec::new();
    let mut truth = Vec::new();
    for f in 0..frames {
        let jump = if cut.is_some_and(|c| f >= c) { -1200.0 } else { 0.0 };
        let s = person(10.0 * f as f32 + jump, 0.0);
        let o = person(900.0, -700.0 + 15.0 * f as f32);
        let views: Vec<Vec<Vec<[f32; 3]>>> = cams
            .iter()
            .enumerate()
            .map(|(c, cam)| {
                let subject = keypoints(cam, &s, 8.0, c + 10 * f, 0.5);
                let mut intruder = keypoints(cam, &o, 0.0, 0, 0.95);
                if c == 3 {
                    for k in intruder.iter_mut().take(J / 2) {
                        k[0] = 1970.0 + k[0].abs() % 100.0;
                    }
                }
                // the intruder first, and first in the files' order
                vec![intruder, subject]
            })
            .collect();
        people.push(views);
        truth.push(vec![(7, o), (3, s)]);
    }
    write_sequence(dir, &cams, &people, &truth);
    (cams, people.remove(0))
}

#[test]
fn a_confident_intruder_partly_outside_one_image_is_not_the_subject() {
    let dir = common::scratch("people-intruder").join("intruder");
    let (cams, frame0) = intruder_scene(&dir, 8, None);
    // the scene discriminates: choosing per frame by agreement and the smaller error (mvlift's
    // rule before `people`) takes the intruder, seen by as many cameras and exactly
    let refs: Vec<&Camera> = cams.iter().collect();
    let as_loaded: Vec<Vec<PersonKeypoints>> = frame0
        .iter()
        .map(|dets| {
            dets.iter()
                .map(|d| {
                    let inside = |k: &[f32; 3]| k[0] < 1920.0;
                    PersonKeypoints {
                        joints: d
                            .iter()
                            .map(|k| if inside(k) { Vec2::new(k[0], k[1]) } else { Vec2::ZERO })
                            .collect(),
                        vis: d.iter().map(|k| if inside(k) { k[2] } else { 0.0 }).collect(),
                    }
                })
                .collect()
        })
        .collect();
    let old = choose_subject(&refs, &as_loaded, &SubjectOptions::default()).unwrap();
    assert_eq!(old.chosen, vec![Some(0); 4], "the per-frame choice takes the intruder");

    let one = LoadOptions { people: People::One, ..LoadOptions::default() };
    let (data, report) = load_dataset(&dir, &one).unwrap();
    let frames = &data.sequences[0].frames;
    assert_eq!(frames.len(), 8);
    assert!(
        frames.iter().all(|f| f.truth_id == Some(3) && f.person == 0),
        "{:?}",
        frames.iter().map(|f| f.truth_id).collect::<Vec<_>>()
    );
    assert_eq!((report.people, report.others_dropped), (1, 8));
    assert!(report.dropped_keypoints["00_03"].outside_image >= 8 * J / 2, "{report}");

    // everyone: two people a frame, each with one id over the sequence and their own truth
    let (data, report) = load_dataset(&dir, &LoadOptions::default()).unwrap();
    let frames = &data.sequences[0].frames;
    assert_eq!(frames.len(), 16);
    assert_eq!(report.people, 2);
    let ids: BTreeMap<i64, BTreeSet<u32>> = frames.iter().fold(BTreeMap::new(), |mut m, f| {
        m.entry(f.truth_id.unwrap()).or_default().insert(f.person);
        m
    });
    assert_eq!(ids.len(), 2);
    assert!(ids.values().all(|p| p.len() == 1), "{ids:?}");
    // ordered by (frame, person)
    assert!(frames.windows(2).all(|w| (w[0].frame, w[0].person) < (w[1].frame, w[1].person)));
    std::fs::remove_dir_all(dir.parent().unwrap()).ok();
}

#[test]
fn a_subject_cut_in_two_tracks_is_kept_whole_and_the_intruder_left_out() {
    let dir = common::scratch("people-cut").join("cut");
    intruder_scene(&dir, 12, Some(5));
    let (_, report) = load_dataset(&dir, &LoadOptions::default()).unwrap();
    assert_eq!(report.people, 3, "the cut gives the subject a second track: {report}");
    // one subject: both of their tracks (the intruder's one track outscores either alone)
    let one = LoadOptions { people: People::One, ..LoadOptions::default() };
    let (data, report) = load_dataset(&dir, &one).unwrap();
    let frames = &data.sequences[0].frames;
    assert_eq!(frames.len(), 12, "{report}");
    assert!(frames.iter().all(|f| f.truth_id == Some(3) && f.person == 0));
    assert_eq!((report.people, report.others_dropped), (1, 12));
    std::fs::remove_dir_all(dir.parent().unwrap()).ok();
}

/// A tiny crowd: `people` per scene, 8 cameras, procedural motion.
fn crowd(people: usize, alone: bool) -> SynthConfig {
    let mut cfg = SynthConfig {
        subjects: 2,
        frames_per_sequence: 30,
        cameras: 8,
        people,
        hands: false,
        ..SynthConfig::tiny()
    };
    cfg.motion.mocap = 0.0;
    cfg.motion.procedural = 1.0;
    cfg.crowd.alone = alone;
    cfg
}

fn generated(tag: &str, cfg: &SynthConfig) -> PathBuf {
    let dir = common::scratch(tag).join("d");
    generate(cfg, &dir, false).unwrap();
    dir
}

#[test]
fn crowd_scenes_load_as_everyone_with_stable_ids_and_their_own_truth() {
    let cfg = crowd(3, false);
    let dir = generated("people-crowd", &cfg);
    let (mut data, report) = load_dataset(&dir, &LoadOptions::default()).unwrap();
    assert_eq!(data.sequences.len(), 2);
    for seq in &data.sequences {
        // every person of every frame is a sample, matched to their own truth body
        let matched: Vec<_> = seq.frames.iter().filter(|f| f.truth_id.is_some()).collect();
        assert!(matched.len() >= 3 * 30 - 3, "{}: {} of 90 person-frames", seq.name, matched.len());
        let mut ids: BTreeMap<i64, BTreeSet<u32>> = BTreeMap::new();
        for f in &matched {
            ids.entry(f.truth_id.unwrap()).or_default().insert(f.person);
        }
        assert_eq!(ids.keys().copied().collect::<Vec<_>>(), [0, 1, 2], "{}", seq.name);
        assert!(ids.values().all(|p| p.len() == 1), "{}: a person's id changed: {ids:?}", seq.name);
    }
    assert_eq!(report.truth_bodies_unmatched.values().sum::<usize>(), 0, "{report}");
    let tri = triangulate_dataset(&mut data, &TriangulateOptions::default());
    assert!(tri.triangulated as f64 > 0.97 * tri.joints as f64, "{tri}");
    let err = mvlift::triangulate::error_vs_truth(&data).unwrap();
    assert!(err.mean_mm < 35.0, "triangulated {} mm from the truth", err.mean_mm);

    // the cache keeps who is who
    let cache = dir.parent().unwrap().join("cache");
    let (built, _, s1) = load_cached(&dir, &LoadOptions::default(), None, &cache).unwrap();
    let (hit, _, s2) = load_cached(&dir, &LoadOptions::default(), None, &cache).unwrap();
    assert!(matches!((s1, s2), (CacheStatus::Built(_), CacheStatus::Hit(_))));
    assert_eq!(built, hit);
    assert!(hit.sequences[0].frames.iter().any(|f| f.person == 2 && f.truth_id.is_some()));
    std::fs::remove_dir_all(dir.parent().unwrap()).ok();
}

/// The `.trc` files in `dir`.
fn trc_files(dir: &Path) -> BTreeSet<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".trc"))
        .collect()
}

#[test]
fn triangulate_writes_a_body_per_person_and_a_trc_per_person() {
    use mvlift::commands::triangulate::{execute, Args};
    use mvlift::triangulate::output::OutputFormat;
    let cfg = crowd(2, false);
    let dir = generated("people-tri", &cfg);
    let out = dir.parent().unwrap().join("out");
    let mut args = Args {
        data: dir.clone(),
        data_format: mvlift::data::formats::DataFormat::Auto,
        keypoints: None,
        format: OutputFormat::Body3d,
        fps: None,
        y_up: false,
        out: out.clone(),
        force: false,
        skeleton: mvlift::skeleton::SkeletonKind::Body,
        cameras: mvlift::data::formats::panoptic::calibration::CameraSelection::default(),
        min_views: 2,
        people: People::All,
        skip_bad_frames: false,
        outlier_px: 60.0,
        cache: None,
        threads: 0,
    };
    let s = execute(&args).unwrap();
    assert!(s.frames_written >= 2 * 2 * 30 - 2, "{} samples", s.frames_written);
    let bodies =
        read_bodies(&out.join("synth_s00_m0/hdPose3d_stage1_coco19/body3DScene_00000010.json"))
            .unwrap();
    let truth =
        read_bodies(&dir.join("synth_s00_m0/hdPose3d_stage1_coco19/body3DScene_00000010.json"))
            .unwrap();
    assert_eq!(bodies.len(), 2);
    assert_ne!(bodies[0].id, bodies[1].id);
    // each written body is one of the people, within a few cm
    for b in &bodies {
        let near = truth
            .iter()
            .map(|t| (b.pose.joints[1] - t.pose.joints[1]).length())
            .fold(f32::INFINITY, f32::min);
        assert!(near < 60.0, "body {:?}: {near} mm from the nearest truth neck", b.id);
    }
    args.format = OutputFormat::Trc;
    args.fps = Some(30.0);
    args.out = dir.parent().unwrap().join("trc");
    execute(&args).unwrap();
    let files: BTreeSet<String> = trc_files(&args.out);
    assert!(
        files.contains("synth_s00_m0_P0.trc") && files.contains("synth_s00_m0_P1.trc"),
        "{files:?}"
    );
    // each person's file is the one TRC writer's: pose2sim's markers of the set, rows from
    // Frame# 1, and that person's body, not the other's
    let markers = mvlift::data::formats::pose2sim::markers::trc_markers(
        mvlift::keypoint_sets::KeypointSet::Coco18,
        mvlift::skeleton::SkeletonKind::Body,
    )
    .unwrap();
    let necks: Vec<Vec3> = [0, 1]
        .map(|p| {
            let text =
                std::fs::read_to_string(args.out.join(format!("synth_s00_m0_P{p}.trc"))).unwrap();
            let lines: Vec<&str> = text.lines().collect();
            let names: Vec<&str> = lines[3].split('\t').skip(2).filter(|n| !n.is_empty()).collect();
            assert_eq!(names, markers.names, "P{p}: pose2sim's markers");
            assert!(lines[5].starts_with("1\t"), "P{p}: rows start at Frame# 1: {}", lines[5]);
            let neck = 2 + 3 * names.iter().position(|&n| n == "Neck").unwrap();
            let row: Vec<f32> = lines[5]
                .split('\t')
                .skip(neck)
                .take(3)
                .map(|v| v.parse::<f32>().unwrap() * 1000.0)
                .collect();
            Vec3::new(row[0], row[1], row[2])
        })
        .into();
    assert!((necks[0] - necks[1]).length() > 300.0, "two people, two bodies: {necks:?}");
    args.people = People::One;
    args.out = dir.parent().unwrap().join("trc1");
    execute(&args).unwrap();
    let files: BTreeSet<String> = trc_files(&args.out);
    assert_eq!(files, ["synth_s00_m0.trc", "synth_s01_m0.trc"].map(String::from).into());
    std::fs::remove_dir_all(dir.parent().unwrap()).ok();
}

#[test]
fn every_person_is_a_training_sample_and_eval_reports_per_person() {
    use mvlift::backend::Backend;
    use mvlift::eval::reference::Reference;
    let dir = common::scratch("people-train");
    let mut cfg = common::tiny_config(&dir.join("data"), 12, 6, 16);
    cfg.data.synth.people = 3;
    cfg.data.synth.mocap_fraction = 0.0;
    let prep = mvlift::prepare::prepare(&cfg, false).unwrap();
    let samples = prep.data.num_frames();
    assert!(samples >= 3 * 10 * 12 - 10, "{samples} samples of 360 person-frames");
    // a frame number of one sequence holds several samples, one per person
    let s0 = &prep.data.sequences[0];
    assert!(s0.frames.iter().filter(|f| f.frame == 5).count() >= 2);
    let spec = mvlift::train::settings::mlp_spec(&cfg, prep.data.joints());
    let mut backend = mvlift::cpu::CpuBackend::new(&spec, 64, cfg.seed).unwrap();
    let skeleton = cfg.data.skeleton.skeleton();
    let ev = mvlift::eval::evaluate::evaluate(
        &mut backend as &mut dyn Backend,
        &prep.data,
        &prep.test,
        prep.ups.as_deref(),
        &prep.norm,
        &skeleton,
        cfg.model.visibility_input,
        4,
        0,
        Reference::Truth,
    )
    .unwrap();
    let people = &ev.summary.people;
    let seq = &prep.data.sequences[prep.test[0].seq].name;
    for id in 0..3 {
        let m = people
            .get(&format!("{seq} #{id}"))
            .unwrap_or_else(|| panic!("no results for person {id} of {seq}: {:?}", people.keys()));
        assert!(m.frames > 0 && m.mpjpe.is_some());
    }
    // the people's views add up to the sequences' (every scored view belongs to a truth person)
    let by_people: usize = people.values().map(|m| m.frames).sum();
    let by_seq: usize = ev.summary.sequences.values().map(|m| m.frames).sum();
    assert_eq!(by_people + ev.summary.unmatched_views, by_seq);
    std::fs::remove_dir_all(&dir).ok();
}

// One frame's people, matched across views and the subject chosen (`mvlift::associate`),
// before any loading.

/// The detection of `body` in `cam`, with a deterministic pseudo-noise of about `noise` px.
fn detect(cam: &Camera, body: &[Vec3], noise: f32, salt: usize) -> PersonKeypoints {
    PersonKeypoints { joints: pixels(cam, body, noise, salt), vis: vec![0.8; J] }
}

#[test]
fn single_person_everywhere_is_taken_as_is() {
    let cams = ring(5);
    let s = person(100.0, -50.0);
    let people: Vec<Vec<PersonKeypoints>> =
        cams.iter().enumerate().map(|(i, c)| vec![detect(c, &s, 5.0, i)]).collect();
    let refs: Vec<&Camera> = cams.iter().collect();
    let ch = choose_subject(&refs, &people, &SubjectOptions::default()).unwrap();
    assert_eq!(ch.chosen, vec![Some(0); 5]);
    assert_eq!(ch.rejected, 0);
    // the hypothesis is near the subject
    assert!((ch.body[1].unwrap() - s[1]).length() < 50.0);
}

#[test]
fn a_lone_other_person_is_rejected_not_mixed() {
    // camera 3 sees only the other person (the subject is out of its view). The other person
    // stands off camera 3's line of sight to the subject: one right behind the subject would
    // project onto it, and no geometry could tell them apart from that view.
    let cams = ring(5);
    let (s, o) = (person(0.0, 0.0), person(900.0, -600.0));
    let people: Vec<Vec<PersonKeypoints>> = cams
        .iter()
        .enumerate()
        .map(
            |(i, c)| if i == 3 { vec![detect(c, &o, 5.0, i)] } else { vec![detect(c, &s, 5.0, i)] },
        )
        .collect();
    let refs: Vec<&Camera> = cams.iter().collect();
    let ch = choose_subject(&refs, &people, &SubjectOptions::default()).unwrap();
    assert_eq!(ch.chosen, vec![Some(0), Some(0), Some(0), None, Some(0)]);
    assert_eq!(ch.rejected, 1);
}

#[test]
fn two_people_in_every_view_give_one_consistent_choice() {
    // both people in every camera, in varying order: whichever wins, every view must hold the
    // same person
    let cams = ring(6);
    let (a, b) = (person(-400.0, 0.0), person(500.0, 300.0));
    let people: Vec<Vec<PersonKeypoints>> = cams
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let (da, db) = (detect(c, &a, 6.0, i), detect(c, &b, 6.0, i + 50));
            if i % 2 == 0 {
                vec![da, db]
            } else {
                vec![db, da]
            }
        })
        .collect();
    let refs: Vec<&Camera> = cams.iter().collect();
    let ch = choose_subject(&refs, &people, &SubjectOptions::default()).unwrap();
    assert_eq!(ch.rejected, 0);
    let chose_a: Vec<bool> =
        ch.chosen.iter().enumerate().map(|(i, q)| (q.unwrap() == 0) == (i % 2 == 0)).collect();
    assert!(
        chose_a.iter().all(|&x| x) || chose_a.iter().all(|&x| !x),
        "mixed two people: {:?}",
        ch.chosen
    );
}

#[test]
fn no_agreement_means_no_subject() {
    // one camera with a detection: nothing to agree with
    let cams = ring(3);
    let s = person(0.0, 0.0);
    let people = vec![vec![detect(&cams[0], &s, 0.0, 0)], vec![], vec![]];
    let refs: Vec<&Camera> = cams.iter().collect();
    assert!(choose_subject(&refs, &people, &SubjectOptions::default()).is_none());
}

#[test]
fn noisy_views_from_a_short_baseline_anchor_are_all_kept() {
    // 16 cameras, detection noise of up to 35 px per coordinate (heavy, like a real detector's
    // tail): the first hypothesis comes from two neighbouring cameras, whose depth is uncertain,
    // and misses far cameras; the refinement from all supporting views must bring every camera
    // back (this test fails without it)
    let cams = ring(16);
    let (s, o) = (person(0.0, 0.0), person(-800.0, 700.0));
    let people: Vec<Vec<PersonKeypoints>> = cams
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let mut v = vec![detect(c, &s, 35.0, i)];
            if i % 5 == 0 {
                v.insert(0, detect(c, &o, 15.0, i + 9));
            }
            v
        })
        .collect();
    let refs: Vec<&Camera> = cams.iter().collect();
    let ch = choose_subject(&refs, &people, &SubjectOptions::default()).unwrap();
    assert_eq!(ch.rejected, 0);
    for (i, q) in ch.chosen.iter().enumerate() {
        assert_eq!(*q, Some(if i % 5 == 0 { 1 } else { 0 }), "camera {i}");
    }
}

#[test]
fn a_split_detection_is_merged_back_and_a_bystander_is_not() {
    // camera 2 splits the subject into upper body (joints 0..9) and lower body (9..18), listed
    // lower first; camera 4 also holds a bystander, whose joints must not be merged
    let cams = ring(5);
    let (s, o) = (person(0.0, 0.0), person(900.0, -600.0));
    let mut people: Vec<Vec<PersonKeypoints>> =
        cams.iter().enumerate().map(|(i, c)| vec![detect(c, &s, 3.0, i)]).collect();
    let whole = people[2].pop().unwrap();
    let part = |lo: usize, hi: usize| {
        let mut d = whole.clone();
        for j in (0..J).filter(|j| !(lo..hi).contains(j)) {
            d.vis[j] = 0.0;
            d.joints[j] = Vec2::ZERO;
        }
        d
    };
    people[2] = vec![part(9, 18), part(0, 9)];
    let mut partial = detect(&cams[4], &s, 3.0, 4);
    partial.vis[12] = 0.0;
    people[4] = vec![partial, detect(&cams[4], &o, 3.0, 40)];
    let refs: Vec<&Camera> = cams.iter().collect();
    let opts = SubjectOptions::default();
    let ch = choose_subject(&refs, &people, &opts).unwrap();
    let (views, merged) = assemble(&refs, &people, &ch, &opts);
    assert_eq!(views.len(), 5);
    assert_eq!(merged, 9, "the other half of camera 2's subject");
    let (_, d2) = views.iter().find(|(c, _)| *c == 2).unwrap();
    assert_eq!(d2, &whole, "camera 2 reassembled");
    let (_, d4) = views.iter().find(|(c, _)| *c == 4).unwrap();
    assert_eq!(d4.vis[12], 0.0, "nothing taken from the bystander");
}

#[test]
fn associate_finds_everyone_in_any_order() {
    use mvlift::associate::associate;
    // three people in 8 cameras, each camera's detections in its own order; person 2 is not
    // detected by cameras 1 and 5
    let cams = ring(8);
    let bodies = [person(-500.0, 0.0), person(400.0, 350.0), person(300.0, -600.0)];
    let mut labels = Vec::new();
    let people: Vec<Vec<PersonKeypoints>> = cams
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let mut order: Vec<usize> =
                (0..3).filter(|&k| !(k == 2 && (i == 1 || i == 5))).collect();
            let n = order.len();
            order.rotate_left(i % n);
            labels.push(order.clone());
            order.iter().map(|&k| detect(c, &bodies[k], 6.0, i * 3 + k)).collect()
        })
        .collect();
    let refs: Vec<&Camera> = cams.iter().collect();
    let a = associate(&refs, &people, &SubjectOptions::default());
    assert_eq!(a.people.len(), 3);
    assert_eq!(a.unassigned, 0);
    let mut seen = Vec::new();
    for p in &a.people {
        let who: Vec<usize> =
            p.chosen.iter().enumerate().filter_map(|(c, q)| q.map(|q| labels[c][q])).collect();
        assert!(who.iter().all(|&k| k == who[0]), "one association mixes people {who:?}");
        assert_eq!(who.len(), if who[0] == 2 { 6 } else { 8 });
        assert!((p.body[1].unwrap() - bodies[who[0]][1]).length() < 60.0);
        seen.push(who[0]);
    }
    seen.sort();
    assert_eq!(seen, [0, 1, 2]);
}

#[test]
fn a_view_labelled_left_for_right_is_taken_flipped() {
    use mvlift::associate::{associate, flip::flipped};
    // camera 3 labels the whole person left for right (OpenPose's front/back confusion): the
    // per-frame choice takes it as it is, with a body bent towards it; the association takes it
    // flipped back
    let cams = ring(6);
    let s = person(0.0, 0.0);
    let mut people: Vec<Vec<PersonKeypoints>> =
        cams.iter().enumerate().map(|(i, c)| vec![detect(c, &s, 4.0, i)]).collect();
    let right = people[3][0].clone();
    people[3][0] = flipped(&right);
    let refs: Vec<&Camera> = cams.iter().collect();
    let opts = SubjectOptions::default();
    assert_eq!(choose_subject(&refs, &people, &opts).unwrap().chosen[3], Some(0));
    let a = associate(&refs, &people, &opts);
    assert_eq!((a.people.len(), a.flipped), (1, 1));
    let (_, v3) = a.views[0].iter().find(|(c, _)| *c == 3).unwrap();
    assert_eq!(v3, &right);
}
