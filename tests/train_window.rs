//! A window model (`[model] window`) everywhere a model goes: trained on the CPU (the losses on
//! the centre frame), its test results with the motion errors and the fused views, the
//! checkpoint's network setting (`mvlift info`, `--init`), `predict` from tracks (a trial
//! shorter than the window, single images without tracks: the missing context said in one line)
//! and `eval`.

mod common;
mod predict_fixture;

use mvlift::checkpoint::trained;
use mvlift::eval::checkpoint::{evaluate_checkpoint, EvalRequest, SplitName};
use mvlift::predict::{predict, PredictOptions};
use mvlift::train::{train, TrainOptions};
use predict_fixture::{sequence_inputs, tiny_config};

/// Longer than the fixture's 12-frame sequences: every view lacks neighbours.
const W: usize = 15;

#[test]
fn a_window_model_trains_evaluates_predicts_and_describes_itself() {
    let dir = common::scratch("train-window");
    std::fs::create_dir_all(&dir).unwrap();
    let mut cfg = tiny_config(&dir.join("data"));
    cfg.model.window = W;
    let out = train(&cfg, &TrainOptions::quiet(dir.join("run"))).unwrap();

    // the test split's motion and fused errors, in results.json too
    let m = &out.test.summary.overall;
    let fused = out.test.summary.fused.as_ref().expect("fused views");
    for v in
        [m.mpjpe, m.velocity_error, m.acceleration_error, fused.mpjpe, fused.acceleration_error]
    {
        assert!(v.is_some_and(f64::is_finite), "{m:?} {fused:?}");
    }
    assert!(fused.frames > 0 && fused.frames < m.frames, "one per frame, not per view");
    let json = std::fs::read_to_string(out.run.join("results.json")).unwrap();
    assert!(json.contains("acceleration_error") && json.contains("\"fused\""));
    let md = std::fs::read_to_string(out.run.join("report/results.md")).unwrap();
    assert!(md.contains("## Motion and fusion") && md.contains("fused"), "{md}");
    // 12 frames per sequence: every view lacked neighbours, and the evaluation knows it
    assert_eq!(out.test.context.short, out.test.context.views);

    // the checkpoint's network reads windows of W frames
    let ckpt = out.run.join("checkpoints/best.safetensors");
    let saved = trained::load(&ckpt).unwrap();
    assert_eq!((saved.spec.window, saved.norm.window, saved.config.model.window), (W, W, W));
    assert_eq!(saved.spec.in_dim(), W * 3 * 18);
    let info = mvlift::commands::info::describe_checkpoint(&saved);
    assert!(info.iter().any(|l| l.starts_with("window: 15 frames")), "{info:?}");

    // --init takes the window from the checkpoint; a config that says otherwise names the key
    let from = mvlift::train::init::load(&ckpt).unwrap();
    let mut other = tiny_config(&dir.join("data"));
    mvlift::train::init::adopt_network(&mut other, None, &from).unwrap();
    assert_eq!(other.model.window, W);
    let given: toml::Table = toml::from_str("[model]\nwindow = 1\n").unwrap();
    let e = mvlift::train::init::adopt_network(&mut tiny_config(&dir), Some(&given), &from)
        .unwrap_err()
        .to_string();
    assert!(e.contains("model.window"), "{e}");

    // eval: the trial is shorter than the window, said in one line
    let mut req = EvalRequest::new(&ckpt);
    req.split = SplitName::Test;
    req.backend = mvlift::backend_select::BackendArgs::on(mvlift::config::BackendKind::Cpu);
    let e = evaluate_checkpoint(&req).unwrap();
    let line = e.notes.iter().find(|n| n.contains("lacked neighbours")).expect("the context line");
    assert!(line.starts_with("window of 15 frames: ") && line.contains(" views lacked"), "{line}");
    assert_eq!(e.evaluation.summary.overall.mpjpe, out.test.summary.overall.mpjpe);

    // predict with a calibration: the people tracked, each view lifted from its track
    let data = mvlift::prepare::synth_dir(&cfg);
    let seq = &mvlift::data::formats::panoptic::sequence_dirs(&data).unwrap()[0];
    let (openpose, calibration) = sequence_inputs(seq);
    let mut o = PredictOptions::new(&ckpt, &openpose, Some(calibration));
    o.backend = req.backend.clone();
    o.people = mvlift::associate::People::One;
    let tracked = predict(&o).unwrap();
    assert_eq!(tracked.counts.frames_written, 12);
    let short: Vec<&String> =
        tracked.notes.iter().filter(|n| n.contains("lacked neighbours")).collect();
    assert_eq!(short.len(), 1, "{:?}", tracked.notes);
    assert!(short[0].contains(&format!(
        "{} of {} views",
        tracked.counts.views_lifted, tracked.counts.views_lifted
    )));
    assert!(!tracked.notes.iter().any(|n| n.contains("had no track")), "{:?}", tracked.notes);
    // without a calibration nobody is tracked: every view alone, and said so
    let mut alone = PredictOptions::new(&ckpt, &openpose, None);
    alone.backend = req.backend.clone();
    let single = predict(&alone).unwrap();
    assert!(
        single.notes.iter().any(|n| n.contains("had no track") && n.contains("own frame alone")),
        "{:?}",
        single.notes
    );
    assert_eq!(
        single.counts.views_lifted,
        single.frames.iter().map(|f| f.views.len()).sum::<usize>()
    );
}
