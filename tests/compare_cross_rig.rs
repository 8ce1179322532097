//! `mvlift compare` with `[data] cross_rig`: after training, held-out test sets of other rigs are
//! generated and both models evaluated on them; results.md gets the "Cross-rig" table.

mod common;

use mvlift::config::{BackendKind, RigKind};
use mvlift::eval::checkpoint::{evaluate_checkpoint, EvalRequest, SplitName};
use mvlift::prepare::{cross_rig_config, cross_rig_dir, synth_config};
use mvlift::train::compare::compare;

#[test]
fn compare_with_cross_rig_writes_the_table() {
    let dir = std::env::temp_dir().join(format!("mvlift_cross_rig_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut cfg = common::tiny_config(&dir.join("data"), 6, 6, 16);
    cfg.train.epochs = 1;
    cfg.train.backend = BackendKind::Cpu;
    cfg.data.cross_rig = vec![RigKind::Studio4, RigKind::Webcam];
    cfg.validate().unwrap();
    // held out: another seed (other people), the rig's own cameras, one sequence per subject
    let studio = cross_rig_config(&cfg, RigKind::Studio4);
    assert_ne!(studio.seed, synth_config(&cfg).seed);
    assert_eq!(
        (studio.rig, studio.cameras, studio.subjects, studio.frames_per_sequence),
        (RigKind::Studio4, 4, 10, 6)
    );
    let done = compare(&cfg, &dir.join("run"), false).unwrap();
    assert_eq!(done.cross_rig.len(), 3);
    let md = std::fs::read_to_string(dir.join("run/report/results.md")).unwrap();
    let section = &md[md.find("## Cross-rig").expect("a Cross-rig section")..];
    let rows: Vec<&str> = section
        .lines()
        .filter(|l| l.starts_with("| ") && !l.starts_with("| Rig") && !l.contains("---"))
        .collect();
    assert_eq!(rows.len(), 3, "{section}");
    assert!(
        rows[0].starts_with("| test split (dome) | ")
            && rows[1].starts_with("| studio4 | ")
            && rows[2].starts_with("| webcam | "),
        "{section}"
    );
    // the in-rig row is the test split's numbers, and its ratio is 1
    let strong_test = done.strong.test.summary.overall.mpjpe.unwrap();
    assert!(
        rows[0].contains(&format!("| {strong_test:.2} |")) && rows[0].contains("| 1.000 |"),
        "{}",
        rows[0]
    );
    for (row, want_frames) in rows[1..].iter().zip([10 * 6 * 4, 10 * 6 * 3]) {
        let cells: Vec<&str> = row.trim_matches('|').split('|').map(str::trim).collect();
        // all views of every frame (a frame with too few views may be skipped by the loader)
        let frames: usize = cells[1].parse().unwrap();
        assert!(frames > want_frames / 2 && frames <= want_frames, "{row}");
        // per run: MPJPE, P-MPJPE, N-MPJPE, PCK@150, x in-rig, worst / best camera
        for c in [2, 6, 7, 8, 12, 13] {
            let v: f64 = cells[c].parse().unwrap_or_else(|_| panic!("cell {c} of {row}"));
            assert!(v.is_finite() && v > 0.0, "{row}");
        }
        assert!(
            cells[7].parse::<f64>().unwrap() >= 1.0 && cells[13].parse::<f64>().unwrap() >= 1.0,
            "{row}"
        );
    }
    for m in &done.cross_rig[1].metrics {
        assert!(
            m.mpjpe.is_some() && m.p_mpjpe.is_some() && m.n_mpjpe.is_some() && m.pck150.is_some()
        );
    }
    let manifest =
        std::fs::read_to_string(cross_rig_dir(&cfg, RigKind::Studio4).join("synth_manifest.json"))
            .unwrap();
    assert!(manifest.contains("\"rig\": \"studio4\""));
    // `mvlift eval --data` on a studio4 folder, on the checkpoint's split of it
    let studio_dir = cross_rig_dir(&cfg, RigKind::Studio4);
    let req = EvalRequest {
        data: Some(studio_dir),
        ..EvalRequest::new(done.weak.run.join("checkpoints/best.safetensors"))
    };
    let o = evaluate_checkpoint(&req).unwrap();
    assert_eq!(o.split, SplitName::Test);
    assert!(o.frames > 0 && o.frames < 10 * 6 && o.evaluation.summary.overall.mpjpe.is_some());
    std::fs::remove_dir_all(&dir).ok();
}
