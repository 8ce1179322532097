//! Reports: results.md has the tables with the given numbers; the plots are valid PNGs of the
//! expected size; metrics.jsonl round-trips.

use std::path::{Path, PathBuf};

use mvlift::config::Supervision;
use mvlift::eval::reference::Reference;
use mvlift::eval::{EvalSummary, Evaluator, COCO18_NAMES};
use mvlift::report::{
    self, per_joint_size, read_metrics_jsonl, skeleton_figure_size, MetricRecord, Plotter,
    ReportInput, RunResult, SkeletonFrame, Split, LOSS_CURVES_SIZE,
};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mvlift-report-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A standing person, one arm raised, in camera coordinates (x right, y down, z away), root Neck
/// (1) at the origin, whole mm (f32-exact).  // (18, 3)
fn truth_pose() -> Vec<f32> {
    vec![
        0.0, -180.0, -60.0, /* Nose */ 0.0, 0.0, 0.0, /* Neck */ -180.0, 20.0, 0.0,
        -230.0, 290.0, 30.0, -250.0, 540.0, -20.0, /* right arm */ 180.0, 20.0, 0.0, 300.0,
        250.0, -80.0, 420.0, 60.0, -200.0, /* left arm */ -100.0, 520.0, 20.0, -120.0, 950.0,
        -10.0, -130.0, 1380.0, 40.0, /* right leg */
        100.0, 520.0, 20.0, 140.0, 930.0, -120.0, 150.0, 1350.0, 20.0, /* left leg */ -35.0,
        -220.0, -40.0, 35.0, -220.0, -40.0, -75.0, -200.0, 40.0, 75.0, -200.0,
        40.0, /* eyes, ears */
    ]
}

/// A summary whose joint k has error `base + k` mm (x offset), in two sequences.
fn summary(base: f32) -> EvalSummary {
    let truth = truth_pose();
    let mut pred = truth.clone();
    for k in 0..18 {
        if k != 1 {
            pred[k * 3] += base + k as f32;
        }
    }
    let mut ev = Evaluator::new(&COCO18_NAMES, 1).unwrap();
    ev.add("seq_a", &pred, &truth, &[1.0; 18]).unwrap();
    ev.add("seq_b", &pred, &truth, &[1.0; 18]).unwrap();
    ev.summary()
}

fn runs() -> Vec<RunResult> {
    vec![
        RunResult {
            label: "Strongly-supervised".into(),
            supervision: Supervision::Strong,
            summary: summary(20.0),
            best_epoch: Some(2),
            selected_on: Reference::Truth,
        },
        RunResult {
            label: "Weakly-supervised".into(),
            supervision: Supervision::Weak,
            summary: summary(21.0),
            best_epoch: Some(1),
            selected_on: Reference::Triangulated,
        },
    ]
}

fn records(weak: bool) -> Vec<MetricRecord> {
    let mut out = Vec::new();
    let mut step = 0;
    for epoch in 0..4 {
        for i in 0..5 {
            step += 10;
            let t = (epoch * 5 + i) as f64;
            let mut r = MetricRecord {
                epoch,
                step,
                split: Split::Train,
                lr: Some(5e-4 * 0.96f64.powi(epoch as i32)),
                samples_per_s: Some(9000.0),
                ..Default::default()
            };
            if weak {
                r.l_m = Some(40.0 * (-0.15 * t).exp() + 2.0);
                r.l_r = Some(300.0 * (-0.2 * t).exp() + 8.0);
                r.l = Some(0.8 * r.l_m.unwrap() + 0.2 * r.l_r.unwrap());
            } else {
                r.l_s = Some(60.0 * (-0.12 * t).exp() + 5.0);
            }
            out.push(r);
        }
        out.push(MetricRecord {
            epoch,
            step,
            split: Split::Val,
            val_mpjpe: Some(150.0 / (epoch as f64 + 1.0) + if weak { 30.0 } else { 25.0 }),
            ..Default::default()
        });
    }
    out
}

/// A bent-arm pose and a prediction off by a known amount, for the skeleton plot.
fn frames(n: usize) -> Vec<SkeletonFrame> {
    (0..n)
        .map(|i| {
            let truth = truth_pose();
            // Depth off by 60 mm on the legs, x by 20 mm per frame index on everything.
            let pred: Vec<f32> = truth
                .iter()
                .enumerate()
                .map(|(k, v)| {
                    v + if k % 3 == 2 && k > 24 {
                        60.0
                    } else if k % 3 == 0 {
                        20.0 * i as f32
                    } else {
                        0.0
                    }
                })
                .collect();
            let mut w = vec![1.0; 18];
            w[17] = 0.0;
            SkeletonFrame { title: format!("seq_a frame {i}"), pred, truth, truth_w: w }
        })
        .collect()
}

const BONES: [(usize, usize); 17] = [
    (1, 0),
    (1, 2),
    (2, 3),
    (3, 4),
    (1, 5),
    (5, 6),
    (6, 7),
    (1, 8),
    (8, 9),
    (9, 10),
    (1, 11),
    (11, 12),
    (12, 13),
    (0, 14),
    (14, 16),
    (0, 15),
    (15, 17),
];

/// Decodes a PNG fully (every row), returning its size.
fn png_size(path: &Path) -> (u32, u32) {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut reader = png::Decoder::new(std::io::BufReader::new(file)).read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    // Not a blank canvas: some pixels are far from white.
    let dark = buf.chunks(3).filter(|p| p.iter().all(|&c| c < 128)).count();
    assert!(dark > 100, "{} is (nearly) blank", path.display());
    (info.width, info.height)
}

#[test]
fn results_md_has_the_tables_with_the_given_numbers() {
    let text = report::results_markdown(
        "Body, synthetic",
        &body_rows(),
        &runs(),
        &[("loss", "loss_curves.png")],
    )
    .unwrap();
    // Overall MPJPE: mean over 17 joints of base + k (k != 1) = base + 152/17.
    let strong = 20.0 + 152.0 / 17.0;
    let weak = 21.0 + 152.0 / 17.0;
    for needle in [
        "## Overall".to_string(),
        "| Run | Supervision | MPJPE | P-MPJPE | N-MPJPE | PCK@150 | AUC | Frames | Best epoch (validated on) |".to_string(),
        " | 2 (truth) |".to_string(),
        " | 1 (triangulated) |".to_string(),
        format!("| Strongly-supervised | strong | {strong:.2} |"),
        "## Mean error (paper, Table 2)".to_string(),
        "|  | Strongly-supervised | Weakly-supervised |".to_string(),
        format!("| Body | **{strong:.2}** | {weak:.2} |"),
        "## Per joint (paper, Table 3)".to_string(),
        "| Nose | **20.00** | 21.00 |".to_string(),
        "| Neck | - | - |".to_string(),
        "| R. Shoulder | **22.00** | 23.00 |".to_string(),
        "| L. Ear | **37.00** | 38.00 |".to_string(),
        "## Per sequence".to_string(),
        format!("| seq_a | 1 | **{strong:.2}** | {weak:.2} |"),
        "![loss](loss_curves.png)".to_string(),
    ] {
        assert!(text.contains(&needle), "results.md lacks `{needle}`:\n{text}");
    }
    // Table 3 rows come in the paper's order.
    let nose = text.find("| Nose |").unwrap();
    let ear = text.find("| L. Ear |").unwrap();
    let hip = text.find("| R. Hip |").unwrap();
    assert!(nose < hip && hip < ear);
    // PCK@150 = 100 % (every error below 150 mm).
    assert!(text.contains("| 100.0 |"), "{text}");
}

/// Table 2 of a body-only run: one row over every joint.
fn body_rows() -> Vec<(String, Vec<usize>)> {
    mvlift::skeleton::SkeletonKind::Body
        .table2_groups()
        .into_iter()
        .map(|(l, j)| (l.to_string(), j))
        .collect()
}

#[test]
fn table2_pools_each_group_of_joints_by_its_weights() {
    // Joint 0 is the root; joints 1, 2 err by 10 and 30 mm, joints 3, 4 by 100 mm; joint 2 is seen
    // in one frame of two (weight 0 in the other), so group A pools (10 + 10 + 30) / 3.
    let names = ["root", "a1", "a2", "b1", "b2"];
    let mut ev = Evaluator::new(&names, 0).unwrap();
    let pose = |e: [f32; 5]| e.iter().flat_map(|&x| [x, 0.0, 0.0]).collect::<Vec<f32>>();
    let truth = pose([0.0; 5]);
    let pred = pose([0.0, 10.0, 30.0, 100.0, 100.0]);
    ev.add(
        "s",
        &[pred.clone(), pred].concat(),
        &[truth.clone(), truth].concat(),
        &[1., 1., 1., 1., 1., 1., 1., 0., 1., 1.],
    )
    .unwrap();
    let s = ev.summary();
    let mut run = runs().remove(0);
    run.summary = s.clone();
    let rows = vec![
        ("A".to_string(), vec![1, 2]),
        ("B".to_string(), vec![3, 4]),
        ("All".to_string(), vec![0, 1, 2, 3, 4]),
    ];
    let text = report::results_markdown("groups", &rows, &[run], &[]).unwrap();
    assert!(text.contains(&format!("| A | {:.2} |", 50.0 / 3.0)), "{text}");
    assert!(text.contains("| B | 100.00 |"), "{text}");
    // All joints pooled is the overall MPJPE.
    let all = s.overall.mpjpe.unwrap();
    assert!((all - (50.0 + 400.0) / 7.0).abs() < 1e-9, "{all}");
    assert!(text.contains(&format!("| All | {all:.2} |")), "{text}");
    assert_eq!(s.overall.group_mpjpe(&[0]), None, "the root alone is never measured");
}

#[test]
fn runs_with_different_skeletons_are_refused() {
    let mut r = runs();
    let mut ev = Evaluator::new(&["a", "b", "c"], 0).unwrap();
    ev.add("s", &[0.0; 9], &[0.0; 9], &[1.0; 3]).unwrap();
    r[1].summary = ev.summary();
    let err = report::results_markdown("x", &body_rows(), &r, &[]).unwrap_err().to_string();
    assert!(err.contains("Weakly-supervised") && err.contains("skeleton"), "{err}");
}

#[test]
fn write_report_writes_results_and_png_plots_of_the_expected_size() {
    let dir = scratch("full");
    let input = ReportInput {
        title: "Body, synthetic".into(),
        table2_rows: body_rows(),
        runs: runs(),
        curves: vec![("strong".into(), records(false)), ("weak".into(), records(true))],
        frames: frames(3),
        bones: BONES.to_vec(),
        cross_rig: Vec::new(),
        viewer: None,
    };
    let files = report::write_report(&dir, &input, &Plotter::new()).unwrap();
    let md = std::fs::read_to_string(files.results_md.as_ref().unwrap()).unwrap();
    for png in ["loss_curves.png", "per_joint.png", "skeletons.png"] {
        assert!(md.contains(&format!("]({png})")), "results.md does not link {png}");
    }
    assert_eq!(files.plots.len(), 3);
    assert_eq!(png_size(&dir.join("loss_curves.png")), LOSS_CURVES_SIZE);
    // 17 joints with a value (the root has none), 2 runs.
    assert_eq!(png_size(&dir.join("per_joint.png")), per_joint_size(17, 2));
    assert_eq!(png_size(&dir.join("skeletons.png")), skeleton_figure_size(3));
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(
        names,
        ["loss_curves.png", "per_joint.png", "results.md", "skeletons.png"],
        "stray files"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_plot_input_is_an_error() {
    let dir = scratch("bad");
    let p = Plotter::without_text();
    let err = p.loss_curves(dir.join("l.png"), &[("weak", &[])]).unwrap_err().to_string();
    assert!(err.contains("l.png"), "{err}");
    let mut f = frames(1);
    f[0].pred.pop();
    assert!(p.skeletons(dir.join("s.png"), &f, &BONES).is_err());
    assert!(p.skeletons(dir.join("s.png"), &frames(1), &[(0, 18)]).is_err());
    let names = vec!["a".to_string(), "b".to_string()];
    assert!(p.per_joint_errors(dir.join("j.png"), &names, &[("weak", &[Some(1.0)])]).is_err());
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0, "a failed plot left a file");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn metrics_jsonl_round_trips_and_names_bad_lines() {
    let dir = scratch("jsonl");
    let path = dir.join("metrics.jsonl");
    let recs = records(true);
    for r in &recs {
        r.append_to(&path).unwrap();
    }
    let first = std::fs::read_to_string(&path).unwrap().lines().next().unwrap().to_string();
    assert!(
        first.contains("\"split\":\"train\"")
            && first.contains("\"l_m\"")
            && !first.contains("l_s"),
        "{first}"
    );
    assert_eq!(read_metrics_jsonl(&path).unwrap(), recs);
    let curve = report::train_curve(&recs, |r| r.l_m);
    assert_eq!(curve.len(), 20);
    assert!((curve[0].0 - 0.2).abs() < 1e-12 && (curve[4].0 - 1.0).abs() < 1e-12);
    assert_eq!(report::val_curve(&recs)[0], (1.0, 180.0));
    std::fs::write(&path, format!("{first}\n\n{{\"epoch\": \"x\"}}\n")).unwrap();
    let err = read_metrics_jsonl(&path).unwrap_err().to_string();
    assert!(err.contains("metrics.jsonl") && err.contains("line 3"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_per_camera_table_names_the_worst_camera() {
    let truth = truth_pose();
    let with_error = |e: f32| {
        let mut p = truth.clone();
        for k in (0..18).filter(|&k| k != 1) {
            p[k * 3 + 1] += e;
        }
        p
    };
    let mut ev = Evaluator::new(&COCO18_NAMES, 1).unwrap();
    ev.add_view("seq_a", "00_00", &with_error(40.0), &truth, &[1.0; 18]).unwrap();
    ev.add_view("seq_a", "00_01", &with_error(50.0), &truth, &[1.0; 18]).unwrap();
    ev.add_view("seq_b", "00_00", &with_error(40.0), &truth, &[1.0; 18]).unwrap();
    let s = ev.summary();
    assert_eq!((s.cameras["00_00"].frames, s.cameras["00_01"].frames, s.overall.frames), (2, 1, 3));
    let spread = s.camera_spread().unwrap();
    assert_eq!((spread.worst.as_str(), spread.best.as_str()), ("00_01", "00_00"));
    assert!((spread.ratio() - 1.25).abs() < 1e-9, "{}", spread.ratio());
    let run = RunResult {
        label: "Weak".into(),
        supervision: Supervision::Weak,
        summary: s,
        best_epoch: Some(0),
        selected_on: Reference::Truth,
    };
    let text = report::results_markdown("t", &body_rows(), &[run], &[]).unwrap();
    for needle in [
        "## Per camera",
        "| Camera | Views | Weak MPJPE |",
        "| 00_00 | 2 | 40.00 |",
        "| 00_01 | 1 | 50.00 |",
        "| worst / best |  | 1.250 (00_01 / 00_00) |",
    ] {
        assert!(text.contains(needle), "results.md lacks `{needle}`:\n{text}");
    }
    // a summary without cameras (an eval.json of an older run) has no such section
    let old = report::results_markdown("t", &body_rows(), &runs(), &[]).unwrap();
    assert!(!old.contains("## Per camera"));
}
