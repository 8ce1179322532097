//! Keypoint sets: each mapping onto COCO-18 checked index by index against lists written here
//! from the formats' published definitions (OpenPose's poseParameters, MMPose's dataset infos,
//! the HALPE and COCO-WholeBody READMEs), and the parser applying them to a file.

use glam::Vec2;
use mvlift::camera::Camera;
use mvlift::data::formats::openpose::{parse_keypoints, ParsedKeypoints, ReadOptions};
use mvlift::keypoint_sets::{BodySource, KeypointSet, SetRule};
use mvlift::skeleton::SkeletonKind;
use std::path::Path;

use BodySource::{Index as I, Midpoint as M};

/// The COCO-18 order, for reading the tables below: Nose, Neck, RShoulder, RElbow, RWrist,
/// LShoulder, LElbow, LWrist, RHip, RKnee, RAnkle, LHip, LKnee, LAnkle, REye, LEye, REar, LEar.
#[test]
fn every_set_maps_onto_coco18_as_its_definition_says() {
    // COCO-17: 0 nose, 1 l_eye, 2 r_eye, 3 l_ear, 4 r_ear, 5 l_shoulder, 6 r_shoulder, 7 l_elbow,
    // 8 r_elbow, 9 l_wrist, 10 r_wrist, 11 l_hip, 12 r_hip, 13 l_knee, 14 r_knee, 15 l_ankle,
    // 16 r_ankle; no neck
    let coco17 = [
        I(0),
        M(5, 6),
        I(6),
        I(8),
        I(10),
        I(5),
        I(7),
        I(9),
        I(12),
        I(14),
        I(16),
        I(11),
        I(13),
        I(15),
        I(2),
        I(1),
        I(4),
        I(3),
    ];
    assert_eq!(KeypointSet::Coco17.body_sources(), coco17);
    // COCO-WholeBody: the same 17 first (feet 17..23, face 23..91, hands 91..133)
    assert_eq!(KeypointSet::Wholebody133.body_sources(), coco17);
    // HALPE-26: COCO-17, 17 head, 18 neck, 19 hip, 20..26 feet
    let mut halpe = coco17;
    halpe[1] = I(18);
    assert_eq!(KeypointSet::Halpe26.body_sources(), halpe);
    // BODY_25B: COCO-17, 17 UpperNeck (pose2sim's Neck), 18 HeadTop, 19..25 feet
    let mut b25b = coco17;
    b25b[1] = I(17);
    assert_eq!(KeypointSet::Body25b.body_sources(), b25b);
    // BODY_25: COCO-18's first 8, then MidHip (8) skipped, then 9..19
    let b25 = [0, 1, 2, 3, 4, 5, 6, 7, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18].map(I);
    assert_eq!(KeypointSet::Body25.body_sources(), b25);
    assert_eq!(KeypointSet::Coco18.body_sources(), std::array::from_fn(I));
    assert_eq!(KeypointSet::Wholebody133.hands_in_body(), Some((91, 112)));
    assert_eq!(KeypointSet::Halpe26.hands_in_body(), None);
}

#[test]
fn the_length_decides_except_for_25() {
    for (n, set) in [
        (18, KeypointSet::Coco18),
        (17, KeypointSet::Coco17),
        (26, KeypointSet::Halpe26),
        (133, KeypointSet::Wholebody133),
    ] {
        assert_eq!(KeypointSet::from_len(n), Ok(set));
        assert_eq!(set.len(), n);
    }
    let e = KeypointSet::from_len(25).unwrap_err();
    assert!(e.contains("BODY_25 or BODY_25B") && e.contains("--keypoints"), "{e}");
    assert!(KeypointSet::from_len(19).unwrap_err().contains("no known set"));
    assert_eq!(SetRule::OPENPOSE.resolve(25), Ok(KeypointSet::Body25));
    assert_eq!(
        SetRule::new(Some(KeypointSet::Body25b), None).resolve(25),
        Ok(KeypointSet::Body25b)
    );
    assert!(SetRule::new(Some(KeypointSet::Coco17), None)
        .resolve(26)
        .unwrap_err()
        .contains("keypoints = COCO-17 has 17"));
    assert!(KeypointSet::Coco18.compatible(KeypointSet::Body25));
    assert!(!KeypointSet::Coco17.compatible(KeypointSet::Halpe26));
}

fn camera() -> Camera {
    let id = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    Camera::from_rows(
        "c",
        [[1000.0, 0.0, 960.0], [0.0, 1000.0, 540.0], [0.0, 0.0, 1.0]],
        id,
        [0.0; 3],
        [0.0; 5],
        [1920, 1080],
    )
}

/// A person of `n` keypoints, keypoint i at (100 + 10 i, 200 + 5 i) with confidence 0.3 + i / 200.
fn person(n: usize) -> String {
    let v: Vec<String> = (0..n)
        .map(|i| format!("{}, {}, {}", 100 + 10 * i, 200 + 5 * i, 0.3 + i as f64 / 200.0))
        .collect();
    format!("{{\"pose_keypoints_2d\": [{}]}}", v.join(", "))
}

fn at(i: usize) -> Vec2 {
    Vec2::new(100.0 + 10.0 * i as f32, 200.0 + 5.0 * i as f32)
}

#[test]
fn files_of_each_set_read_joint_by_joint() {
    let cam = camera();
    for set in KeypointSet::ALL {
        let text = format!("{{\"people\": [{}]}}", person(set.len()));
        let ParsedKeypoints { people, set: got, .. } = parse_keypoints(
            &text,
            Path::new("f.json"),
            &ReadOptions {
                rule: SetRule::new(Some(set), None),
                ..ReadOptions::new(SkeletonKind::BodyHands, &cam)
            },
        )
        .unwrap();
        assert_eq!(got, Some(set));
        let p = &people[0];
        for (k, src) in set.body_sources().into_iter().enumerate() {
            match src {
                I(i) => assert_eq!(
                    (p.joints[k], p.vis[k]),
                    (at(i), (0.3 + i as f64 / 200.0) as f32),
                    "{set:?} joint {k}"
                ),
                M(a, b) => {
                    assert!((p.joints[k] - (at(a) + at(b)) / 2.0).length() < 1e-4, "{set:?} neck");
                    assert_eq!(
                        p.vis[k],
                        (0.3 + a.min(b) as f64 / 200.0) as f32,
                        "the lower confidence"
                    );
                }
            }
        }
        // only COCO-WholeBody carries hands in the body array; its right wrist is keypoint 112
        let hands = p.vis[18..].iter().filter(|&&v| v > 0.0).count();
        match set {
            KeypointSet::Wholebody133 => {
                assert_eq!((hands, p.joints[18], p.joints[39]), (42, at(91), at(112)))
            }
            _ => assert_eq!(hands, 0, "{set:?}"),
        }
    }
}

#[test]
fn a_neck_from_a_missing_shoulder_is_missing_and_25_must_be_said() {
    let cam = camera();
    let mut v: Vec<f64> = (0..17).flat_map(|i| [100.0 + i as f64, 200.0, 0.9]).collect();
    v[3 * 6..3 * 6 + 3].copy_from_slice(&[0.0, 0.0, 0.0]); // right shoulder missing
    let text = format!("{{\"people\": [{{\"pose_keypoints_2d\": {v:?}}}]}}");
    let people = parse_keypoints(
        &text,
        Path::new("f.json"),
        &ReadOptions {
            rule: SetRule::new(None, None),
            ..ReadOptions::new(SkeletonKind::Body, &cam)
        },
    )
    .unwrap()
    .people;
    assert_eq!(people[0].vis[1], 0.0);

    let text = format!("{{\"people\": [{}]}}", person(25));
    let e = parse_keypoints(
        &text,
        Path::new("p.json"),
        &ReadOptions {
            rule: SetRule::new(None, None),
            ..ReadOptions::new(SkeletonKind::Body, &cam)
        },
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("p.json") && e.contains("people[0].pose_keypoints_2d") && e.contains("BODY_25B"),
        "{e}"
    );

    let text = format!("{{\"people\": [{}, {}]}}", person(17), person(26));
    let e = parse_keypoints(
        &text,
        Path::new("m.json"),
        &ReadOptions {
            rule: SetRule::new(None, None),
            ..ReadOptions::new(SkeletonKind::Body, &cam)
        },
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("people[1].pose_keypoints_2d") && e.contains("one keypoint set per file"),
        "{e}"
    );
}
