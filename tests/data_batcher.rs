//! Normalisation statistics and the batcher, on small in-memory datasets built from a known 3D
//! pose and cameras.

use glam::{Mat3, Vec2, Vec3};
use mvlift::camera::Camera;
use mvlift::data::batching::batcher::Batcher;
use mvlift::data::batching::normalize::{InputNorm, Normalizer};
use mvlift::data::frame::{Dataset, FrameRef, MultiViewFrame, Pose3d, Sequence, View};
use mvlift::skeleton::SkeletonKind;
use mvlift::triangulate::{triangulate_dataset, TriangulateOptions};

const J: usize = 18;

/// `n` cameras on a 3 m circle around the origin, 1.5 m up, looking at the centre.
fn ring(n: usize) -> Vec<Camera> {
    (0..n)
        .map(|i| {
            let a = i as f32 / n as f32 * std::f32::consts::TAU;
            let c = Vec3::new(3000.0 * a.cos(), -1500.0, 3000.0 * a.sin());
            let z = (Vec3::new(0.0, -1000.0, 0.0) - c).normalize();
            let x = Vec3::Y.cross(z).normalize();
            let y = z.cross(x);
            let r = Mat3::from_cols(x, y, z).transpose();
            let k = [[1500.0, 0.5, 960.0], [0.0, 1490.0, 540.0], [0.0, 0.0, 1.0]];
            let rr = [r.row(0).to_array(), r.row(1).to_array(), r.row(2).to_array()];
            Camera::from_rows(
                format!("00_{i:02}"),
                k,
                rr,
                (-(r * c)).to_array(),
                [0.0; 5],
                [1920, 1080],
            )
        })
        .collect()
}

/// A body (18 joints, world mm) that changes with `i`: Neck at index 1.
fn pose(i: usize) -> Vec<Vec3> {
    (0..J)
        .map(|j| {
            let s = (i * 31 + j * 17) as f32;
            Vec3::new(
                30.0 * (j as f32 - 9.0) + 10.0 * s.sin(),
                -1500.0 + 60.0 * j as f32,
                20.0 * s.cos() + i as f32,
            )
        })
        .collect()
}

/// Frames of `views[f]` views each (pinhole projections, vis 0.8), truth kept if `truth`.
fn dataset(views: &[usize], cams: usize, truth: bool) -> Dataset {
    let cameras = ring(cams);
    let frames = views
        .iter()
        .enumerate()
        .map(|(f, &nv)| {
            let x = pose(f);
            let views = (0..nv)
                .map(|c| View {
                    camera: c,
                    joints: x.iter().map(|&p| cameras[c].project_pinhole(p).unwrap()).collect(),
                    vis: vec![0.8; J],
                })
                .collect();
            let t = truth.then(|| Pose3d { joints: x.clone(), weight: vec![1.0; J] });
            MultiViewFrame {
                frame: f as u32,
                person: 0,
                track: 0,
                views,
                truth: t,
                truth_id: None,
                triangulated: None,
            }
        })
        .collect();
    let mut d = Dataset {
        skeleton: SkeletonKind::Body,
        markers: false,
        sequences: vec![Sequence { name: "s".into(), cameras, frames }],
    };
    triangulate_dataset(&mut d, &TriangulateOptions::default());
    d
}

#[test]
fn statistics_match_a_hand_computation() {
    // one frame, two views with identity and 90-degree rotations; joint 0 at root + offsets
    let rot90 = [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]];
    let k = [[1000.0, 0.0, 500.0], [0.0, 1000.0, 500.0], [0.0, 0.0, 1.0]];
    let id = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let cams = vec![
        Camera::from_rows("a", k, id, [0.0, 0.0, 3000.0], [0.0; 5], [1000, 1000]),
        Camera::from_rows("b", k, rot90, [0.0, 0.0, 3000.0], [0.0; 5], [1000, 1000]),
    ];
    let mut j0 = vec![Vec2::ZERO; J];
    let mut j1 = vec![Vec2::ZERO; J];
    j0[1] = Vec2::new(500.0, 400.0); // roots
    j1[1] = Vec2::new(600.0, 300.0);
    j0[0] = Vec2::new(510.0, 380.0); // Nose: d = (10, -20) and (30, -20)
    j1[0] = Vec2::new(630.0, 280.0);
    let mut vis = vec![0.0; J];
    vis[0] = 1.0;
    vis[1] = 0.5;
    let mut tri = Pose3d::missing(J);
    tri.joints[1] = Vec3::new(100.0, -1500.0, 0.0);
    tri.joints[0] = Vec3::new(100.0, -1700.0, 50.0); // rel (0, -200, 50)
    tri.weight[0] = 1.0;
    tri.weight[1] = 1.0;
    let frame = MultiViewFrame {
        frame: 0,
        person: 0,
        track: 0,
        views: vec![
            View { camera: 0, joints: j0, vis: vis.clone() },
            View { camera: 1, joints: j1, vis },
        ],
        truth: None,
        truth_id: None,
        triangulated: Some(tri),
    };
    let d = Dataset {
        skeleton: SkeletonKind::Body,
        markers: false,
        sequences: vec![Sequence { name: "h".into(), cameras: cams, frames: vec![frame] }],
    };
    let n = Normalizer::fit(&d, &d.all_frames(), InputNorm::Pixels).unwrap();
    assert_eq!((n.mu_2d[0], n.mu_2d[1]), (20.0, -20.0));
    assert_eq!((n.sigma_2d[0], n.sigma_2d[1]), (10.0, 1.0)); // y never varies: guarded to 1
                                                             // camera a sees (0, -200, 50), camera b (rot90) sees (50, -200, 0)
    assert_eq!(&n.mu_3d[0..3], &[25.0, -200.0, 25.0]);
    assert_eq!(&n.sigma_3d[0..3], &[25.0, 1.0, 25.0]);
    assert_eq!(&n.mu_3d[3..6], &[0.0; 3]);
    assert_eq!(&n.sigma_3d[3..6], &[0.0; 3]);
    // never seen: mean 0, scale 1
    assert_eq!((n.mu_3d[3 * 5], n.sigma_3d[3 * 5]), (0.0, 1.0));
}

#[test]
fn input_and_output_transforms() {
    let d = dataset(&[4, 4, 4], 4, false);
    let n = Normalizer::fit(&d, &d.all_frames(), InputNorm::Pixels).unwrap();
    let v = &d.sequences[0].frames[0].views[0];
    let k = d.sequences[0].cameras[v.camera].k;
    let mut vis = v.vis.clone();
    vis[5] = 0.0;
    let mut x = vec![9.0; n.in_dim(true)];
    n.to_input(&v.joints, &vis, &k, true, &mut x).unwrap();
    assert_eq!((x[10], x[11]), (0.0, 0.0), "a missing joint's input is 0");
    assert_eq!(x[2 * J + 5], 0.0);
    assert_eq!(x[2 * J + 4], 1.0);
    let d6 = v.joints[6] - v.joints[1];
    // pixels (the default convention): exactly the original input, bit for bit
    assert_eq!(n.input, InputNorm::Pixels);
    assert_eq!(x[12].to_bits(), ((d6.x - n.mu_2d[12]) / n.sigma_2d[12]).to_bits());
    vis[1] = 0.0;
    n.to_input(&v.joints, &vis, &k, false, &mut x[..2 * J]).unwrap();
    assert!(x[..2 * J].iter().all(|&e| e == 0.0), "no root, no input");
    assert!(
        n.to_input(&v.joints, &vis, &k, true, &mut x[..2 * J]).is_err(),
        "wrong width is an error"
    );

    // whatever the network says, the root comes out exactly 0; other joints round-trip
    let xn: Vec<f32> = (0..3 * J).map(|i| (i as f32 * 0.37).sin() * 3.0).collect();
    let mut out = vec![0.0; 3 * J];
    n.unnormalize_3d(&xn, &mut out);
    assert_eq!(&out[3..6], &[0.0, 0.0, 0.0]);
    let mut back = vec![0.0; 3 * J];
    n.normalize_3d(&out, &mut back);
    for i in (0..3 * J).filter(|i| i / 3 != 1) {
        assert!((back[i] - xn[i]).abs() < 1e-4, "entry {i}");
    }
}

#[test]
fn epochs_are_seeded_shuffles_with_a_partial_last_batch() {
    // 8 frames; frame 3 has a single view and is dropped
    let d = dataset(&[5, 5, 2, 1, 5, 3, 5, 4], 5, true);
    let n = Normalizer::fit(&d, &d.all_frames(), InputNorm::Pixels).unwrap();
    let frames = d.all_frames();
    let b = Batcher::new(&d, &frames, 3, 3, 42, &n, false).unwrap();
    assert_eq!((b.len(), b.dropped, b.batches_per_epoch()), (7, 1, 3));
    let e0: Vec<_> = b.epoch(0).collect();
    assert_eq!(e0.iter().map(|x| x.frames).collect::<Vec<_>>(), [3, 3, 1]);
    let mut ids: Vec<usize> = e0.iter().flat_map(|x| x.frame_ids.clone()).collect();
    ids.sort();
    assert_eq!(ids, [0, 1, 2, 4, 5, 6, 7]);
    // same epoch, same batches; another epoch, another order
    let again: Vec<_> = b.epoch(0).collect();
    assert_eq!(
        e0.iter().map(|x| (&x.frame_ids, &x.input)).collect::<Vec<_>>(),
        again.iter().map(|x| (&x.frame_ids, &x.input)).collect::<Vec<_>>()
    );
    let orders: Vec<Vec<usize>> =
        (1..6).map(|e| b.epoch(e).flat_map(|x| x.frame_ids).collect()).collect();
    let first: Vec<usize> = e0.iter().flat_map(|x| x.frame_ids.clone()).collect();
    assert!(orders.iter().any(|o| *o != first), "epochs must reshuffle");
}

#[test]
fn batch_fields_are_consistent() {
    let d = dataset(&[5, 2, 4], 5, true);
    let n = Normalizer::fit(&d, &d.all_frames(), InputNorm::Pixels).unwrap();
    let frames = d.all_frames();
    let b = Batcher::new(&d, &frames, 3, 4, 7, &n, true).unwrap();
    let batch = b.epoch(0).next().unwrap();
    let (f, v) = (batch.frames, batch.views);
    assert_eq!((f, v, batch.joints, batch.in_dim), (3, 3, J, 3 * J));
    assert_eq!(batch.input.len(), f * v * 3 * J);
    assert_eq!(batch.truth3d.len(), f * v * J * 3);
    for fi in 0..f {
        let id = batch.frame_ids[fi];
        let (frame, cams) = d.get(frames[id]);
        let real = batch.view_mask[fi * v..(fi + 1) * v].iter().filter(|&&m| m == 1.0).count();
        assert_eq!(real, frame.views.len().min(3), "frame {id}");
        let tri = frame.triangulated.as_ref().unwrap();
        assert_eq!(&batch.root[3 * fi..3 * fi + 3], &tri.joints[1].to_array());
        for s in 0..v {
            let n_ = fi * v + s;
            let w = &batch.vis[n_ * J..(n_ + 1) * J];
            if batch.view_mask[n_] == 0.0 {
                // padding: nothing weighs, finite identity camera, no input
                assert!(
                    w.iter().all(|&x| x == 0.0)
                        && batch.target_w[n_ * J..(n_ + 1) * J].iter().all(|&x| x == 0.0)
                );
                assert_eq!(
                    &batch.rot[9 * n_..9 * n_ + 9],
                    &[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
                );
                assert!(batch.input[n_ * 3 * J..(n_ + 1) * 3 * J].iter().all(|&x| x == 0.0));
                continue;
            }
            // which camera is it? match R
            let cam = cams
                .iter()
                .find(|c| c.r_rows().as_slice() == &batch.rot[9 * n_..9 * n_ + 9])
                .unwrap();
            assert_eq!(&batch.intr[9 * n_..9 * n_ + 9], &cam.k_rows());
            for k in 0..J {
                // the target weighs what the triangulation trusts it (its confidence, 0 when
                // missing: this test's nose is implausibly far from its eyes and is dropped)
                assert_eq!(batch.target_w[n_ * J + k], tri.weight[k], "target weight {k}");
                if !tri.has(k) {
                    continue;
                }
                // target = R (T_k - T_root): back to world it is the triangulated joint
                let t = Vec3::from_slice(&batch.target3d[3 * (n_ * J + k)..]);
                let world = cam.r.transpose() * t + tri.joints[1];
                assert!((world - tri.joints[k]).length() < 1e-2, "target joint {k}");
                // x2d is the view's detection: re-projecting the triangulated joint lands on it
                let p = Vec2::from_slice(&batch.x2d[2 * (n_ * J + k)..]);
                assert!((cam.project_pinhole(tri.joints[k]).unwrap() - p).length() < 1e-2);
                // truth (same as triangulated here, noise-free)
                let g = Vec3::from_slice(&batch.truth3d[3 * (n_ * J + k)..]);
                assert!((g - t).length() < 0.1);
            }
            assert_eq!(batch.input[n_ * 3 * J + 2 * J], 1.0, "visibility flag");
        }
    }
}

#[test]
fn eval_yields_every_view_once_and_no_truth_means_empty() {
    let d = dataset(&[5, 2, 4, 3, 1], 5, false);
    let n = Normalizer::fit(&d, &d.all_frames(), InputNorm::Pixels).unwrap();
    let frames: Vec<FrameRef> = d.all_frames();
    let b = Batcher::new(&d, &frames, 2, 2, 0, &n, false).unwrap();
    let ev = b.eval();
    assert_eq!(ev.views(), 5);
    let batches: Vec<_> = ev.collect();
    let views: f32 = batches.iter().flat_map(|x| x.view_mask.iter()).sum();
    assert_eq!(views as usize, 5 + 2 + 4 + 3);
    assert_eq!(batches.iter().flat_map(|x| x.frame_ids.clone()).collect::<Vec<_>>(), [0, 1, 2, 3]);
    assert!(batches.iter().all(|x| x.truth3d.is_empty() && x.truth_w.is_empty()));
    // deterministic
    let again: Vec<_> = b.eval().map(|x| x.input).collect();
    assert_eq!(again, batches.iter().map(|x| x.input.clone()).collect::<Vec<_>>());
    assert!(Batcher::new(&d, &frames, 0, 2, 0, &n, false).is_err());
}
