//! The Panoptic loader on the hand-written fixture `tests/fixtures/panoptic/fx_seq` (see
//! `tests/fixtures/make_fixtures.py` for what each frame exercises).

use glam::Vec3;
use mvlift::data::formats::panoptic::truth3d::read_bodies;
use mvlift::loader::panoptic::load_dataset;
use mvlift::loader::panoptic::load_sequence;
use mvlift::loader::LoadOptions;
use mvlift::skeleton::{SkeletonKind, LEFT_HAND_OFFSET, RIGHT_HAND_OFFSET};
use mvlift::triangulate::{error_vs_truth, triangulate_dataset, TriangulateOptions};
use std::path::PathBuf;

fn fixture() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/panoptic/fx_seq")
}

fn opts(skeleton: SkeletonKind) -> LoadOptions {
    LoadOptions { skeleton, ..LoadOptions::default() }
}

#[test]
fn loads_frames_matched_by_number() {
    let (seq, rep) = load_sequence(&fixture(), &opts(SkeletonKind::Body)).unwrap();
    assert_eq!(seq.name, "fx_seq");
    // the VGA camera 01_01 is filtered out by cameras = "hd"
    let names: Vec<&str> = seq.cameras.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, ["00_00", "00_01", "00_02", "00_03"]);
    // frame 3 has one view only and is dropped
    let numbers: Vec<u32> = seq.frames.iter().map(|f| f.frame).collect();
    assert_eq!(numbers, [0, 1, 2]);
    assert_eq!(rep.too_few_views, 1);
    // frame 2 is missing in camera 00_03
    assert_eq!(seq.frames[2].views.iter().map(|v| v.camera).collect::<Vec<_>>(), [0, 1, 2]);
    assert_eq!(seq.frames[0].views.len(), 4);
    // frame 1 has no 3D file
    assert!(
        seq.frames[0].truth.is_some()
            && seq.frames[1].truth.is_none()
            && seq.frames[2].truth.is_some()
    );
    assert_eq!(rep.truth_missing, 1);
    assert_eq!(rep.multi_person_frames, 1);
    // detections matched to no one: the other person of frame 0 in 00_02, and frame 3's lone view
    assert_eq!(rep.rejected_views, 2);
    assert_eq!(rep.frames, 3);
    assert_eq!(rep.views, 4 + 4 + 3);
}

#[test]
fn centimetres_become_millimetres() {
    let (seq, _) = load_sequence(&fixture(), &opts(SkeletonKind::Body)).unwrap();
    let truth = seq.frames[2].truth.as_ref().unwrap();
    // Neck of frame 2 is (0 + 0.5 * 2, -150, 0) cm in the fixture
    assert!(
        (truth.joints[1] - Vec3::new(10.0, -1500.0, 0.0)).length() < 1e-3,
        "{}",
        truth.joints[1]
    );
    // rEar (COCO-18 16) has confidence -1 in frame 2: missing
    assert_eq!(truth.weight[16], 0.0);
    assert_eq!(truth.weight.iter().filter(|&&w| w > 0.0).count(), 17);
    // camera centres are ~3 m from the origin, so t was scaled by 10
    for c in &seq.cameras {
        let r = (c.center() * Vec3::new(1.0, 0.0, 1.0)).length();
        assert!((r - 3000.0).abs() < 1.0, "{} at {r} mm", c.name);
    }
}

#[test]
fn detections_are_undistorted_and_the_subject_chosen() {
    let (seq, _) = load_sequence(&fixture(), &opts(SkeletonKind::Body)).unwrap();
    for f in [&seq.frames[0], &seq.frames[2]] {
        let truth = f.truth.as_ref().unwrap();
        for v in &f.views {
            let cam = &seq.cameras[v.camera];
            for j in 0..18 {
                if v.vis[j] == 0.0 || !truth.has(j) {
                    continue;
                }
                // pinhole projection of the truth = undistorted detection; the fixture rounds
                // distorted pixels to 1e-4 px, f32 undistortion adds ~1e-3 px
                let p = cam.project_pinhole(truth.joints[j]).unwrap();
                assert!(
                    (p - v.joints[j]).length() < 5e-3,
                    "frame {} cam {} joint {j}: {p} vs {}",
                    f.frame,
                    cam.name,
                    v.joints[j]
                );
            }
        }
    }
    // frame 0, camera 00_02 listed the other person first: the subject was chosen, and the
    // truth is body id 3, not the other body (id 7) 1.1 m away
    let truth0 = seq.frames[0].truth.as_ref().unwrap();
    assert!((truth0.joints[1] - Vec3::new(0.0, -1500.0, 0.0)).length() < 1e-3);
}

#[test]
fn body25_and_missing_joints_and_hands() {
    let (seq, _) = load_sequence(&fixture(), &opts(SkeletonKind::BodyHands)).unwrap();
    let f1 = &seq.frames[1];
    // 00_00 has its LWrist (7) at 0, 0, 0 in frame 1
    assert_eq!(f1.views[0].vis[7], 0.0);
    assert_eq!(f1.views[0].visible(), 17 + 42);
    // 00_01 writes BODY_25: all 18 body joints present, mapped (confidences differ by index)
    let v01 = &seq.frames[0].views[1];
    assert_eq!(seq.cameras[v01.camera].name, "00_01");
    assert_eq!(v01.vis[..18].iter().filter(|&&w| w > 0.0).count(), 18);
    // frame 2: 00_01 has no hands
    let v = &seq.frames[2].views[1];
    assert!(v.vis[LEFT_HAND_OFFSET..].iter().all(|&w| w == 0.0));
    // frame 2 hand truth lacks the left hand, has the right
    let t2 = seq.frames[2].truth.as_ref().unwrap();
    assert!(t2.weight[LEFT_HAND_OFFSET..RIGHT_HAND_OFFSET].iter().all(|&w| w == 0.0));
    assert!(t2.weight[RIGHT_HAND_OFFSET..].iter().all(|&w| w == 1.0));
    // hand truth in mm: the right-hand wrist is the body's right wrist
    assert!((t2.joints[RIGHT_HAND_OFFSET] - t2.joints[4]).length() < 1e-3);
}

#[test]
fn fixture_triangulates_to_the_truth() {
    let (mut data, _) =
        load_dataset(fixture().parent().unwrap(), &opts(SkeletonKind::BodyHands)).unwrap();
    assert_eq!(data.sequences.len(), 1);
    triangulate_dataset(&mut data, &TriangulateOptions::default());
    let err = error_vs_truth(&data).unwrap();
    // noise-free detections (rounded to 1e-4 px): well under the 0.1 mm the issue asks
    assert!(err.mean_mm < 0.1, "mean {} mm", err.mean_mm);
    assert!(err.per_joint_mm.iter().flatten().all(|&e| e < 0.1), "{:?}", err.per_joint_mm);
    assert_eq!(err.frames, 2);
    // frame 2 has 17 body joints and 21 right-hand joints with truth, frame 0 all 60
    assert_eq!(err.count, 60 + 17 + 21);
}

#[test]
fn reads_every_body_of_a_3d_file() {
    let b =
        read_bodies(&fixture().join("hdPose3d_stage1_coco19/body3DScene_00000000.json")).unwrap();
    assert_eq!(b.len(), 2);
    assert_eq!(b[0].id, Some(7));
    assert_eq!(b[1].id, Some(3));
    // BodyCenter is dropped; the other person is 1.1 m to the side
    assert!((b[0].pose.joints[1] - Vec3::new(1100.0, -1500.0, -400.0)).length() < 1e-3);
}
