//! Evaluation metrics against hand-computed values.

use mvlift::eval::{paper_joint_order, Evaluator, COCO18_NAMES, PAPER_TABLE3_LABELS};
use nalgebra::{Matrix3, Rotation3, Vector3};

/// A non-degenerate 3D pose of `j` joints, root (index `root`) at the origin, whole mm so that
/// f32 sums of it with whole offsets are exact.  // (J, 3)
fn pose(j: usize, root: usize) -> Vec<[f64; 3]> {
    let mut p: Vec<[f64; 3]> = (0..j)
        .map(|k| {
            let k = k as f64;
            let q: [f64; 3] = [
                300.0 * (0.7 * k).sin() + 20.0 * k,
                -400.0 + 45.0 * k,
                150.0 * (1.3 * k).cos() - 10.0 * k,
            ];
            q.map(f64::round)
        })
        .collect();
    let r = p[root];
    for q in &mut p {
        for c in 0..3 {
            q[c] -= r[c];
        }
    }
    p
}

fn flat(p: &[[f64; 3]]) -> Vec<f32> {
    p.iter().flat_map(|q| q.iter().map(|&v| v as f32)).collect()
}

fn transform(p: &[[f64; 3]], r: Matrix3<f64>, s: f64, t: Vector3<f64>) -> Vec<[f64; 3]> {
    p.iter()
        .map(|q| {
            let v = r * Vector3::new(q[0], q[1], q[2]) * s + t;
            [v.x, v.y, v.z]
        })
        .collect()
}

fn evaluator() -> Evaluator {
    Evaluator::new(&COCO18_NAMES, 1).unwrap()
}

const J: usize = 18;

#[test]
fn identical_poses_have_zero_error_and_full_pck() {
    let truth = pose(J, 1);
    let mut ev = evaluator();
    ev.add("s", &flat(&truth), &flat(&truth), &[1.0; J]).unwrap();
    let m = ev.summary().overall;
    assert!(
        m.mpjpe.unwrap() < 1e-9 && m.p_mpjpe.unwrap() < 1e-3 && m.n_mpjpe.unwrap() < 1e-9,
        "{m:?}"
    );
    assert_eq!((m.pck150, m.auc), (Some(1.0), Some(1.0)));
    assert_eq!(m.joint_weight, 17.0, "root excluded");
}

#[test]
fn rotated_scaled_translated_copy_has_zero_p_mpjpe() {
    let truth = pose(J, 1);
    let r = *Rotation3::from_euler_angles(0.4, -1.1, 2.3).matrix();
    let pred = transform(&truth, r, 1.7, Vector3::new(120.0, -40.0, 3000.0));
    let mut ev = evaluator();
    ev.add("s", &flat(&pred), &flat(&truth), &[1.0; J]).unwrap();
    let m = ev.summary().overall;
    // f32 inputs: coordinates up to ~3000 mm carry ~2e-4 mm rounding; 1e-2 mm is far below any
    // real error and far above that rounding.
    assert!(m.p_mpjpe.unwrap() < 1e-2, "P-MPJPE {:?}", m.p_mpjpe);
    assert!(m.mpjpe.unwrap() > 100.0, "MPJPE should see the rotation: {:?}", m.mpjpe);
}

#[test]
fn reflected_copy_is_not_aligned_away() {
    let truth = pose(J, 1);
    // A mirror (det = -1) then a rotation: the best *proper* rotation cannot undo it.
    let mirror = Matrix3::from_diagonal(&Vector3::new(-1.0, 1.0, 1.0));
    let r = *Rotation3::from_euler_angles(0.3, 0.2, -0.5).matrix();
    let pred = transform(&truth, r * mirror, 1.0, Vector3::zeros());
    let mut ev = evaluator();
    ev.add("s", &flat(&pred), &flat(&truth), &[1.0; J]).unwrap();
    let m = ev.summary().overall;
    assert!(m.p_mpjpe.unwrap() > 10.0, "a reflection was aligned away: P-MPJPE {:?}", m.p_mpjpe);
    assert!(m.p_mpjpe.unwrap() <= m.mpjpe.unwrap() + 1e-6, "alignment made things worse");
}

#[test]
fn scaled_copy_has_zero_n_mpjpe_and_known_mpjpe() {
    let truth = pose(J, 1);
    let pred = transform(&truth, Matrix3::identity(), 0.5, Vector3::zeros());
    let mut ev = evaluator();
    ev.add("s", &flat(&pred), &flat(&truth), &[1.0; J]).unwrap();
    let m = ev.summary().overall;
    assert!(m.n_mpjpe.unwrap() < 1e-3, "N-MPJPE {:?}", m.n_mpjpe);
    // Each joint's error is half its distance from the root.
    let want: f64 =
        truth.iter().map(|q| 0.5 * (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt()).sum::<f64>()
            / 17.0;
    assert!((m.mpjpe.unwrap() - want).abs() < 1e-3, "{:?} vs {want}", m.mpjpe);
}

/// Truth at the origin-relative pose, prediction = truth + a known offset per joint along x.
fn offsets_case(offsets: &[f64], weights: &[f32]) -> mvlift::eval::EvalSummary {
    let truth = pose(J, 1);
    let pred: Vec<[f64; 3]> =
        truth.iter().zip(offsets).map(|(q, d)| [q[0] + d, q[1], q[2]]).collect();
    let mut ev = evaluator();
    ev.add("s", &flat(&pred), &flat(&truth), weights).unwrap();
    ev.summary()
}

#[test]
fn pck_auc_and_mpjpe_of_known_distances() {
    // Root (1) exact; the 17 others: 4 joints at 0 mm, 4 at 100, 4 at 150, 5 at 200.
    let mut offsets = vec![0.0; J];
    let others: Vec<usize> = (0..J).filter(|&k| k != 1).collect();
    for (i, &k) in others.iter().enumerate() {
        offsets[k] = match i {
            0..=3 => 0.0,
            4..=7 => 100.0,
            8..=11 => 150.0,
            _ => 200.0,
        };
    }
    let s = offsets_case(&offsets, &[1.0; J]);
    let m = &s.overall;
    assert!((m.mpjpe.unwrap() - (4.0 * 100.0 + 4.0 * 150.0 + 5.0 * 200.0) / 17.0).abs() < 1e-3);
    assert!((m.pck150.unwrap() - 12.0 / 17.0).abs() < 1e-12, "{:?}", m.pck150);
    // PCK curve: thresholds 0..150 step 5: 4/17 below 100 mm, 8/17 from 100 to 145, 12/17 at 150.
    // AUC = (20 * 4 + 10 * 8 + 1 * 12) / (31 * 17).
    let want_auc = (20.0 * 4.0 + 10.0 * 8.0 + 12.0) / (31.0 * 17.0);
    assert!((m.auc.unwrap() - want_auc).abs() < 1e-12, "{:?} vs {want_auc}", m.auc);
    assert_eq!(s.pck_thresholds_mm.len(), 31);
    assert_eq!(s.pck_thresholds_mm[30], 150.0);
    assert_eq!(m.per_joint[1], None, "root has no error");
    assert!((m.per_joint[others[13]].unwrap() - 200.0).abs() < 1e-3);
}

#[test]
fn missing_truth_joints_are_excluded_and_weights_count() {
    let mut offsets = vec![0.0; J];
    offsets[4] = 300.0; // RWrist far off but missing
    offsets[7] = 60.0; // LWrist half weight
    let mut w = [1.0f32; J];
    w[4] = 0.0;
    w[7] = 0.5;
    let m = offsets_case(&offsets, &w).overall;
    assert_eq!(m.per_joint[4], None);
    // 17 non-root joints, one missing, one at half weight.
    assert!((m.joint_weight - 15.5).abs() < 1e-12, "{}", m.joint_weight);
    assert!((m.mpjpe.unwrap() - 0.5 * 60.0 / 15.5).abs() < 1e-9, "{:?}", m.mpjpe);
}

#[test]
fn per_sequence_and_overall_pool_frames() {
    let truth = pose(J, 1);
    let off = |d: f64| -> Vec<f32> {
        flat(&truth.iter().map(|q| [q[0], q[1] + d, q[2]]).collect::<Vec<_>>())
    };
    // Offsets move the root too: root-relative errors are 0 except for the joint moved alone.
    let mut far = truth.clone();
    far[0][2] += 80.0;
    let mut ev = evaluator();
    ev.add("a", &off(50.0), &flat(&truth), &[1.0; J]).unwrap(); // a whole-pose shift: 0 error
    let two: Vec<f32> = [flat(&far), flat(&far)].concat();
    let t2: Vec<f32> = [flat(&truth), flat(&truth)].concat();
    ev.add("b", &two, &t2, &[1.0; 2 * J]).unwrap();
    let s = ev.summary();
    assert!(s.sequences["a"].mpjpe.unwrap() < 1e-4);
    assert_eq!(s.sequences["b"].frames, 2);
    assert!((s.sequences["b"].mpjpe.unwrap() - 80.0 / 17.0).abs() < 1e-3);
    assert!((s.overall.mpjpe.unwrap() - 160.0 / 51.0).abs() < 1e-3);
    assert_eq!(s.overall.frames, 3);
    assert!((s.overall.per_joint[0].unwrap() - 160.0 / 3.0).abs() < 1e-3);
}

#[test]
fn frame_without_truth_root_is_skipped_and_counted() {
    let truth = pose(J, 1);
    let mut w = [1.0f32; J];
    w[1] = 0.0;
    let mut ev = evaluator();
    ev.add("s", &flat(&truth), &flat(&truth), &w).unwrap();
    let m = ev.summary().overall;
    assert_eq!((m.frames, m.frames_without_root, m.mpjpe), (1, 1, None));
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let truth = flat(&pose(J, 1));
    let mut ev = evaluator();
    let err = ev.add("s", &truth[..30], &truth, &[1.0; J]).unwrap_err().to_string();
    assert!(err.contains("prediction") && err.contains("`s`"), "{err}");
    assert!(ev.add("s", &truth, &truth, &[1.0; J - 1]).is_err());
    let mut nan = truth.clone();
    nan[3 * 5 + 1] = f32::NAN;
    let err = ev.add("s", &nan, &truth, &[1.0; J]).unwrap_err().to_string();
    assert!(err.contains("LShoulder") && err.contains("frame 0"), "{err}");
    let mut w = [1.0f32; J];
    w[2] = -1.0;
    assert!(ev.add("s", &truth, &truth, &w).is_err());
    assert!(Evaluator::new(&COCO18_NAMES, 18).is_err());
    // A collapsed prediction (every joint at one point) stays finite.
    ev.add("s", &vec![5.0; J * 3], &truth, &[1.0; J]).unwrap();
    let m = ev.summary().overall;
    assert!(
        m.mpjpe.unwrap().is_finite()
            && m.p_mpjpe.unwrap().is_finite()
            && m.n_mpjpe.unwrap().is_finite()
    );
}

#[test]
fn per_joint_table_follows_the_papers_order() {
    // COCO-18 is the paper's order.
    assert_eq!(paper_joint_order(&COCO18_NAMES), (0..18).collect::<Vec<_>>());
    // Panoptic coco19 order maps by name; BodyCenter (not in the paper) comes last.
    let coco19 = [
        "Neck",
        "Nose",
        "BodyCenter",
        "lShoulder",
        "lElbow",
        "lWrist",
        "lHip",
        "lKnee",
        "lAnkle",
        "rShoulder",
        "rElbow",
        "rWrist",
        "rHip",
        "rKnee",
        "rAnkle",
        "lEye",
        "lEar",
        "rEye",
        "rEar",
    ];
    let order = paper_joint_order(&coco19);
    assert_eq!(order, vec![1, 0, 9, 10, 11, 3, 4, 5, 12, 13, 14, 6, 7, 8, 17, 15, 18, 16, 2]);
    // The table of a summary shows the paper's labels, with no error for the root.
    let mut ev = Evaluator::new(&coco19, 0).unwrap();
    let truth = flat(&pose(19, 0));
    ev.add("s", &truth, &truth, &[1.0; 19]).unwrap();
    let table = ev.summary().per_joint_table();
    let labels: Vec<&str> = table.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(&labels[..18], &PAPER_TABLE3_LABELS[..]);
    assert_eq!(labels[18], "BodyCenter");
    assert_eq!(table[1].1, None, "Neck is the root");
    assert!(table[0].1.is_some());
}

#[test]
fn summary_serialises_to_json() {
    let truth = flat(&pose(J, 1));
    let mut ev = evaluator();
    ev.add("seq_1", &truth, &truth, &[1.0; J]).unwrap();
    let s = ev.summary();
    let json = serde_json::to_string(&s).unwrap();
    assert!(json.contains("\"seq_1\"") && json.contains("\"mpjpe\""));
    let back: mvlift::eval::EvalSummary = serde_json::from_str(&json).unwrap();
    // serde_json parses floats to within an ulp (no float_roundtrip feature): compare with that.
    assert_eq!(
        (&back.joint_names, back.root, &back.pck_thresholds_mm),
        (&s.joint_names, s.root, &s.pck_thresholds_mm)
    );
    assert_eq!(back.overall.per_joint.len(), 18);
    assert_eq!(back.overall.per_joint[1], None);
    let (a, b) = (back.sequences["seq_1"].p_mpjpe.unwrap(), s.sequences["seq_1"].p_mpjpe.unwrap());
    assert!((a - b).abs() <= 1e-15 * b.abs().max(1.0));
}

#[test]
fn missing_joints_take_no_part_in_the_alignment() {
    // A rotated, scaled copy whose missing joint's truth is garbage (NaN): still P-MPJPE 0.
    let truth = pose(J, 1);
    let r = *Rotation3::from_euler_angles(-0.9, 0.5, 0.1).matrix();
    let pred = transform(&truth, r, 0.8, Vector3::new(5.0, 6.0, 7.0));
    let mut t = flat(&truth);
    t[3 * 10] = f32::NAN;
    t[3 * 10 + 2] = 1e6;
    let mut w = [1.0f32; J];
    w[10] = 0.0;
    let mut ev = evaluator();
    ev.add("s", &flat(&pred), &t, &w).unwrap();
    let m = ev.summary().overall;
    assert!(m.p_mpjpe.unwrap() < 1e-2, "{:?}", m.p_mpjpe);
    assert_eq!(m.per_joint[10], None);
}

/// Frame `n` of a two-joint pose (root 0 at `(100 n, 0, 0)`, joint 1 at root + `(x, y, 0)`).
fn two(n: u32, x: f32, y: f32) -> Vec<f32> {
    let r = 100.0 * n as f32;
    vec![r, 0.0, 0.0, r + x, y, 0.0]
}

#[test]
fn velocity_and_acceleration_errors_match_a_hand_computation() {
    let mut ev = Evaluator::new(&["Neck", "Wrist"], 0).unwrap();
    // track a, camera c0: the wrist's truth moves 10 then 20 then stays, the lift 13, 14, 0
    // velocity errors |13 - 10| = 3, |14 - 20| = 6, then |0 - 0| = 0 at weight 0.5;
    // accelerations: (27 - 26 + 0) - (30 - 20 + 0) = -9, then (27 - 54 + 13) - (30 - 60 + 10) = 6
    // at weight min(0.5, 1, 1)
    let truth = [0.0, 10.0, 30.0, 30.0];
    let pred = [0.0, 13.0, 27.0, 27.0];
    let w = [[1.0, 1.0], [1.0, 1.0], [1.0, 1.0], [1.0, 0.5]];
    for n in 0..4 {
        let (p, t) = (two(n, pred[n as usize], 0.0), two(n, truth[n as usize], 0.0));
        ev.add_in_track("s", Some("c0"), "a", n, &p, &t, &w[n as usize]).unwrap();
        // track b on camera c1, a perfect lift between a's frames: its own chain, no error
        let q = two(n, 5.0 * n as f32, 1.0);
        ev.add_in_track("s", Some("c1"), "b", n, &q, &q, &[1.0, 1.0]).unwrap();
    }
    // frame 5 after a gap, and frame 6 whose truth root is missing: no pairs across them
    ev.add_in_track("s", Some("c0"), "a", 5, &two(5, 500.0, 0.0), &two(5, 0.0, 0.0), &[1.0, 1.0])
        .unwrap();
    ev.add_in_track("s", Some("c0"), "a", 6, &two(6, 0.0, 0.0), &two(6, 0.0, 0.0), &[0.0, 1.0])
        .unwrap();
    ev.add_in_track("s", Some("c0"), "a", 7, &two(7, 900.0, 0.0), &two(7, 0.0, 0.0), &[1.0, 1.0])
        .unwrap();
    let s = ev.summary();
    let c0 = &s.cameras["c0"];
    let close = |a: Option<f64>, b: f64| (a.unwrap() - b).abs() < 1e-9;
    assert!(close(c0.velocity_error, 9.0 / 2.5), "{:?}", c0.velocity_error);
    assert!(close(c0.acceleration_error, 12.0 / 1.5), "{:?}", c0.acceleration_error);
    let c1 = &s.cameras["c1"];
    assert_eq!((c1.velocity_error, c1.acceleration_error), (Some(0.0), Some(0.0)));
    // overall: both cameras' sums pooled (b: 3 pairs and 2 triples at weight 1, error 0)
    assert!(close(s.overall.velocity_error, 9.0 / 5.5));
    assert!(close(s.overall.acceleration_error, 12.0 / 3.5));
    // frames added without a track carry no motion
    let mut plain = Evaluator::new(&["Neck", "Wrist"], 0).unwrap();
    plain.add("s", &two(0, 1.0, 0.0), &two(0, 0.0, 0.0), &[1.0, 1.0]).unwrap();
    plain.add("s", &two(1, 1.0, 0.0), &two(1, 0.0, 0.0), &[1.0, 1.0]).unwrap();
    assert_eq!(plain.summary().overall.velocity_error, None);
}
