//! `[data.split] by = "time"`: every sequence cut on its frame numbers (several samples of one
//! frame number stay together), gaps left out between the parts; a one-trial pose2sim project
//! that the split by sequence refuses trains, and `--keypoints` reaches `train`, `eval` and
//! `compare`.

mod common;

use std::path::{Path, PathBuf};

use clap::Parser;
use glam::Vec2;
use mvlift::camera::Camera;
use mvlift::config::{BackendKind, Config, SplitBy};
use mvlift::data::batching::split_time::split_in_time;
use mvlift::data::formats::pose2sim::write::write_batch;
use mvlift::data::frame::{Dataset, FrameRef, MultiViewFrame, Sequence, View};
use mvlift::keypoint_sets::KeypointSet;
use mvlift::prepare::{prepare, synth_dir};
use mvlift::skeleton::{SkeletonKind, BODY_JOINTS};
use mvlift::train::{train, TrainOptions};

/// One sequence whose frame numbers 0..100 each have one sample, except 40..60, which have three
/// (three people in those frames): 140 samples.
fn crowded() -> Dataset {
    let cam = Camera::from_rows(
        "00_00",
        [[1000.0, 0.0, 500.0], [0.0, 1000.0, 500.0], [0.0, 0.0, 1.0]],
        [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        [0.0, 0.0, 3000.0],
        [0.0; 5],
        [1000, 1000],
    );
    let view = View {
        camera: 0,
        joints: vec![Vec2::new(500.0, 500.0); BODY_JOINTS],
        vis: vec![1.0; BODY_JOINTS],
    };
    let sample = |n: u32| MultiViewFrame {
        frame: n,
        person: 0,
        track: 0,
        views: vec![view.clone()],
        truth: None,
        truth_id: None,
        triangulated: None,
    };
    let frames = (0..100u32)
        .flat_map(|n| std::iter::repeat_n(n, if (40..60).contains(&n) { 3 } else { 1 }))
        .map(sample)
        .collect();
    Dataset {
        skeleton: SkeletonKind::Body,
        markers: false,
        sequences: vec![Sequence { name: "trial".into(), cameras: vec![cam], frames }],
    }
}

fn numbers(data: &Dataset, part: &[FrameRef]) -> Vec<u32> {
    part.iter().map(|&r| data.get(r).0.frame).collect()
}

#[test]
fn samples_sharing_a_frame_number_fall_in_the_same_part() {
    let data = crowded();
    // 100 frame numbers, two gaps of 10: 80 usable, 50 / 15 / 15: train 0..50, gap 50..60,
    // val 60..75, gap 75..85, test 85..100; the train part and the first gap cover crowded frames
    let t = split_in_time(&data, [0.625, 0.1875, 0.1875], 10).unwrap();
    let (train, val, test) =
        (numbers(&data, &t.train), numbers(&data, &t.val), numbers(&data, &t.test));
    let want_train: Vec<u32> = (0..40).chain((40..50).flat_map(|n| [n, n, n])).collect();
    assert_eq!(train, want_train, "every sample of frame numbers 40..50 (three people) trains");
    assert_eq!(val, (60..75).collect::<Vec<_>>());
    assert_eq!(test, (85..100).collect::<Vec<_>>());
    // the gaps: frame numbers 50..60 (30 samples) and 75..85 (10)
    assert_eq!(t.in_gaps, 40);
    assert_eq!(t.train.len() + t.val.len() + t.test.len() + t.in_gaps, data.num_frames());
    // a cut exactly at a crowded frame number: 45 has three samples, all on one side
    let t = split_in_time(&data, [0.45, 0.55, 0.0], 0).unwrap();
    let (train, val) = (numbers(&data, &t.train), numbers(&data, &t.val));
    assert_eq!((train.last(), val.first()), (Some(&44), Some(&45)));
    assert_eq!(val.iter().filter(|&&n| n == 45).count(), 3);
}

/// A one-trial synthetic project (one subject, 80 frames, 4 cameras) written as a pose2sim
/// project with BODY_25B keypoint files, and a config file for it (time split, tiny network,
/// one epoch, CPU).
fn one_trial(dir: &Path) -> (PathBuf, PathBuf) {
    let mut c = common::tiny_config(&dir.join("synth"), 80, 4, 16);
    c.data.synth.subjects = 1;
    c.train.epochs = 1;
    c.train.backend = BackendKind::Cpu;
    c.data.split.by = SplitBy::Time;
    c.data.split.gap_frames = 5;
    c.data.views_per_frame = 4;
    mvlift::prepare::load_all(&c, false).unwrap(); // generates it
    let batch = dir.join("batch");
    write_batch(&synth_dir(&c), &batch, KeypointSet::Body25b).unwrap();
    // a folder name of its own: the parsed project is cached under .mvlift-cache/panoptic-<name>
    let project = dir.join(format!("trial-{}", std::process::id()));
    std::fs::rename(batch.join("synth_s00_m0"), &project).unwrap();
    let cfg = dir.join("trial.toml");
    std::fs::write(&cfg, c.to_toml_string()).unwrap();
    (project, cfg)
}

#[derive(Parser)]
enum Cli {
    Train(mvlift::commands::train::Args),
    Eval(mvlift::commands::eval::Args),
    Compare(mvlift::commands::compare::Args),
}

fn cli(argv: &[&str]) -> anyhow::Result<()> {
    match Cli::try_parse_from(std::iter::once("mvlift").chain(argv.iter().copied()))? {
        Cli::Train(a) => mvlift::commands::train::run(a),
        Cli::Eval(a) => mvlift::commands::eval::run(a),
        Cli::Compare(a) => mvlift::commands::compare::run(a),
    }
}

#[test]
fn a_one_trial_project_trains_when_cut_in_time() {
    let dir = common::scratch("split-time-trial");
    let (project, cfg_path) = one_trial(&dir);
    let (p, c) = (project.to_str().unwrap(), cfg_path.to_str().unwrap());
    let run = dir.join("run");

    // the keypoint set of 25-keypoint pose2sim files must be said
    let failed = dir.join("failed-run");
    let e = format!(
        "{:#}",
        cli(&["train", "--config", c, "--data", p, "--out", failed.to_str().unwrap(), "--quiet"])
            .unwrap_err()
    );
    assert!(e.contains("body25b") || e.contains("BODY_25B"), "{e}");
    // by sequence, one trial has no validation or test part, and the error says what to do
    let mut by_seq = Config::load(&cfg_path).unwrap();
    by_seq.data.split.by = SplitBy::Sequence;
    by_seq.data.keypoints = Some(KeypointSet::Body25b);
    (by_seq.data.source, by_seq.data.path) = (mvlift::config::Source::Panoptic, project.clone());
    let e = prepare(&by_seq, false)
        .err()
        .expect("one sequence cannot be split by sequence")
        .to_string();
    assert!(e.contains("by = \"time\""), "{e}");

    cli(&[
        "train",
        "--config",
        c,
        "--data",
        p,
        "--keypoints",
        "body25b",
        "--out",
        run.to_str().unwrap(),
        "--quiet",
    ])
    .unwrap();
    let saved =
        mvlift::checkpoint::trained::load(&run.join("checkpoints/best.safetensors")).unwrap();
    assert_eq!(
        (saved.config.data.split.by, saved.config.data.keypoints),
        (SplitBy::Time, Some(KeypointSet::Body25b))
    );
    // 80 frame numbers, gaps of 5: 70 usable, 56 / 7 / 7
    let mut time_cfg = saved.config.clone();
    time_cfg.train.threads = 1;
    let prep = prepare(&time_cfg, false).unwrap();
    let (tr, va, te) = (
        numbers(&prep.data, &prep.train),
        numbers(&prep.data, &prep.val),
        numbers(&prep.data, &prep.test),
    );
    // in frame numbers: the trial's bystander, seen by the cameras facing them, is a sample too
    let distinct = |v: &[u32]| v.iter().collect::<std::collections::BTreeSet<_>>().len();
    assert_eq!((distinct(&tr), distinct(&va), distinct(&te)), (56, 7, 7));
    assert!(
        tr.last().unwrap() + 5 < va[0] && va.last().unwrap() + 5 < te[0],
        "{tr:?} {va:?} {te:?}"
    );

    // eval on a project whose keypoint set the checkpoint's config does not name: --keypoints
    let mut panoptic_cfg = Config::load(&cfg_path).unwrap();
    panoptic_cfg.data.split.by = SplitBy::Time;
    let other = dir.join("other-run");
    train(&panoptic_cfg, &TrainOptions::quiet(other.clone())).unwrap();
    let best = other.join("checkpoints/best.safetensors");
    let eval = |extra: &[&str]| {
        cli(&[
            &[
                "eval",
                "--checkpoint",
                best.to_str().unwrap(),
                "--data",
                p,
                "--split",
                "test",
                "--backend",
                "cpu",
                "--quiet",
            ],
            extra,
        ]
        .concat())
    };
    assert!(eval(&[]).is_err(), "25 keypoints without --keypoints must fail");
    eval(&["--keypoints", "body25b"]).unwrap();

    // compare takes it too
    let mut cmp_cfg = saved.config.clone();
    cmp_cfg.data.keypoints = None;
    let cmp_path = dir.join("compare.toml");
    std::fs::write(&cmp_path, cmp_cfg.to_toml_string()).unwrap();
    let cmp = dir.join("compare");
    cli(&[
        "compare",
        "--config",
        cmp_path.to_str().unwrap(),
        "--keypoints",
        "body25b",
        "--out",
        cmp.to_str().unwrap(),
        "--quiet",
    ])
    .unwrap();
    assert!(cmp.join("report/results.md").is_file());

    let _ = std::fs::remove_dir_all(
        Path::new(".mvlift-cache")
            .join(format!("panoptic-{}", project.file_name().unwrap().to_string_lossy())),
    );
    let _ = std::fs::remove_dir_all(dir);
}
