//! The end-to-end proof that the pose2sim readers are right: the same synthetic data written in
//! the Panoptic layout and as a pose2sim batch (TOML calibration with Rodrigues rotations in
//! metres, HALPE-26 keypoint files) loads to the same frames, triangulates to the same 3D,
//! trains to the same losses step by step, and predicts the same fused world poses.

mod common;

use mvlift::config::{BackendKind, Config, DataFormat, Source};
use mvlift::data::formats::pose2sim::write::write_batch;
use mvlift::eval::checkpoint::{evaluate_checkpoint, EvalRequest};
use mvlift::eval::evaluate::Reference;
use mvlift::keypoint_sets::KeypointSet;
use mvlift::loader::load_dataset;
use mvlift::loader::LoadOptions;
use mvlift::predict::{predict, PredictOptions};
use mvlift::report::{read_metrics_jsonl, Split};
use mvlift::train::{train, TrainOptions};
use mvlift::triangulate::{triangulate_dataset, TriangulateOptions};

fn config(data: &std::path::Path) -> Config {
    let mut c = common::tiny_config(data, 12, 6, 16);
    c.train.epochs = 1;
    c.train.backend = BackendKind::Cpu;
    c
}

/// Train-split losses of a run, by step, and the run folder.
fn train_losses(cfg: &Config, name: &str) -> (Vec<(u64, f64)>, std::path::PathBuf) {
    let out = common::scratch(name);
    train(cfg, &TrainOptions::quiet(out.clone())).unwrap();
    let records = read_metrics_jsonl(out.join("metrics.jsonl")).unwrap();
    (
        records
            .into_iter()
            .filter(|r| r.split == Split::Train)
            .map(|r| (r.step, r.l.unwrap()))
            .collect(),
        out,
    )
}

#[test]
fn pose2sim_layout_gives_the_same_numbers_as_the_panoptic_layout() {
    let scratch = common::scratch("p2s-e2e-panoptic");
    let cfg_a = config(&scratch);
    let (losses_a, run_a) = train_losses(&cfg_a, "p2s-e2e-run-a"); // generates the data too
    let panoptic = mvlift::prepare::synth_dir(&cfg_a);
    let project = common::scratch("p2s-e2e-pose2sim");
    assert!(write_batch(&panoptic, &project, KeypointSet::Halpe26).unwrap() > 0);

    // same frames: HALPE-26 keeps every COCO-18 joint (its own Neck), and K and the distortion
    // survive the TOML exactly, so the undistorted 2D is the same to f32 rounding
    let (mut a, _) =
        load_dataset(&panoptic, &LoadOptions { truth: false, ..LoadOptions::default() }).unwrap();
    let (mut b, report) = load_dataset(&project, &LoadOptions::default()).unwrap();
    assert!(report.layout.contains("pose2sim batch"), "{}", report.layout);
    assert_eq!(a.sequences.len(), b.sequences.len());
    assert_eq!(a.num_frames(), b.num_frames());
    assert!(a.num_frames() > 50);
    let tri = TriangulateOptions::default();
    triangulate_dataset(&mut a, &tri);
    triangulate_dataset(&mut b, &tri);
    for (sa, sb) in a.sequences.iter().zip(&b.sequences) {
        assert_eq!(sa.name, sb.name);
        for (fa, fb) in sa.frames.iter().zip(&sb.frames) {
            assert_eq!((fa.frame, fa.views.len()), (fb.frame, fb.views.len()), "{}", sa.name);
            for (va, vb) in fa.views.iter().zip(&fb.views) {
                assert_eq!(va.vis, vb.vis);
                for (p, q) in va.joints.iter().zip(&vb.joints) {
                    assert!(
                        (*p - *q).length() < 1e-3,
                        "{} frame {}: {p} vs {q}",
                        sa.name,
                        fa.frame
                    );
                }
            }
            // R through a rotation vector and t through metres move the 3D by f32 rounding only:
            // 0.05 mm is ~1e-5 of the 3-4 m camera distance
            let (ta, tb) = (fa.triangulated.as_ref().unwrap(), fb.triangulated.as_ref().unwrap());
            for (p, q) in ta.joints.iter().zip(&tb.joints) {
                assert!((*p - *q).length() < 0.05, "{} frame {}: {p} vs {q}", sa.name, fa.frame);
            }
        }
    }

    // training on it: the same losses step by step (same frames, split by the same sequence
    // names, same seed); f32 differences of the 3D normalisation stay far below 1e-3 relative
    let mut cfg_b = config(&project);
    cfg_b.data.source = Source::Panoptic;
    cfg_b.data.format = DataFormat::Pose2sim;
    let (losses_b, run_b) = train_losses(&cfg_b, "p2s-e2e-run-b");
    assert_eq!(losses_a.len(), losses_b.len());
    assert!(losses_a.len() >= 3, "{}", losses_a.len());
    for ((s, la), (_, lb)) in losses_a.iter().zip(&losses_b) {
        assert!(
            (la - lb).abs() <= 1e-3 * la.abs() + 1e-5,
            "step {s}: loss {la} (Panoptic layout) vs {lb} (pose2sim)"
        );
    }

    // predict: every view of a sequence lifted and fused, from the Panoptic folder with its JSON
    // calibration and from the pose2sim trial with its TOML: the same world poses
    let checkpoint = run_a.join("checkpoints/best.safetensors");
    let seq = &a.sequences[0].name;
    let seq_dir = panoptic.join(seq);
    let pa = predict(&PredictOptions::new(
        &checkpoint,
        seq_dir.join("openpose"),
        Some(seq_dir.join(format!("calibration_{seq}.json"))),
    ))
    .unwrap();
    let mut opts = PredictOptions::new(&checkpoint, "", None);
    opts.project = Some(project.join(seq));
    let pb = predict(&opts).unwrap();
    assert!(
        pb.calibration.as_deref().is_some_and(|c| c.ends_with(".toml")),
        "{:?}",
        pb.calibration
    );
    assert_eq!(pa.frames.len(), pb.frames.len());
    assert!(pa.counts.frames_fused > 0 && pa.counts.frames_fused == pb.counts.frames_fused);
    for (fa, fb) in pa.frames.iter().zip(&pb.frames) {
        assert_eq!(fa.views.len(), fb.views.len(), "frame {}", fa.frame);
        if let (Some(wa), Some(wb)) = (&fa.fused_world, &fb.fused_world) {
            for (p, q) in wa.iter().zip(wb) {
                let d = (0..3).map(|k| (p[k] - q[k]).abs()).fold(0.0f32, f32::max);
                // the root triangulated through slightly different R, t (f32 rounding): < 0.05 mm
                assert!(d < 0.05, "frame {}: {p:?} vs {q:?}", fa.frame);
            }
        }
    }
    // eval --data: the pose2sim batch (no 3D truth: the triangulated reference) and the same
    // Panoptic folders with their truth removed score the checkpoint the same
    let untruthed = common::scratch("p2s-e2e-panoptic-no-truth");
    // without the truth folders (`hdPose3d_*`, `hdHand3d`) and the parsed-dataset cache
    common::copy_dir_except(&panoptic, &untruthed, &|n| {
        n.starts_with("hdPose3d") || n.starts_with("hdHand3d") || n.starts_with('.')
    });
    let eval_on = |data: &std::path::Path| {
        let mut req = EvalRequest::new(&checkpoint);
        req.data = Some(data.to_path_buf());
        evaluate_checkpoint(&req).unwrap()
    };
    let (ea, eb) = (eval_on(&untruthed), eval_on(&project));
    assert_eq!(ea.evaluation.reference, Reference::Triangulated);
    assert_eq!(eb.evaluation.reference, Reference::Triangulated);
    assert_eq!(ea.frames, eb.frames);
    let (ma, mb) = (
        ea.evaluation.summary.overall.mpjpe.unwrap(),
        eb.evaluation.summary.overall.mpjpe.unwrap(),
    );
    // the same f32 rounding of R, t as above, through the network: far below 0.1 mm
    assert!(ma > 0.0 && (ma - mb).abs() < 0.1, "MPJPE {ma} (Panoptic layout) vs {mb} (pose2sim)");
    for dir in [&scratch, &project, &run_a, &run_b, &untruthed] {
        let _ = std::fs::remove_dir_all(dir);
    }
}

#[derive(clap::Parser)]
struct Cli {
    #[command(flatten)]
    args: mvlift::commands::synth::Args,
}

fn synth_args(argv: &[&str]) -> mvlift::commands::synth::Args {
    <Cli as clap::Parser>::try_parse_from(
        std::iter::once("mvlift-synth").chain(argv.iter().copied()),
    )
    .unwrap()
    .args
}

#[test]
fn synth_cli_writes_a_pose2sim_batch_in_the_chosen_keypoint_set() {
    let dir = common::scratch("p2s-synth-cli");
    let out = dir.join("batch");
    let o = out.to_str().unwrap();
    let args = synth_args(&[
        "--out",
        o,
        "--preset",
        "tiny",
        "--frames",
        "3",
        "--subjects",
        "1",
        "--quiet",
        "--layout",
        "pose2sim",
        "--keypoints",
        "coco17",
    ]);
    mvlift::commands::synth::run(args.clone()).unwrap();
    let (data, report) = load_dataset(&out, &LoadOptions::default()).unwrap();
    assert!(report.layout.contains("pose2sim batch"), "{}", report.layout);
    assert!(data.num_frames() > 0);
    // COCO-17 has no Neck: the reader puts it back from the shoulders
    let necks =
        data.sequences[0].frames.iter().flat_map(|f| &f.views).filter(|v| v.vis[1] > 0.0).count();
    assert!(necks > 0);
    // written again only with --force; and --keypoints means nothing for the Panoptic layout
    assert!(mvlift::commands::synth::run(args.clone()).is_err());
    mvlift::commands::synth::run(mvlift::commands::synth::Args { force: true, ..args.clone() })
        .unwrap();
    let panoptic = synth_args(&[
        "--out",
        dir.join("p").to_str().unwrap(),
        "--preset",
        "tiny",
        "--keypoints",
        "coco17",
    ]);
    let e = format!("{:#}", mvlift::commands::synth::run(panoptic).unwrap_err());
    assert!(e.contains("--layout pose2sim"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
