//! Choosing the subject among several detected people by agreement between views.

use glam::{Mat3, Vec2, Vec3};
use mvlift::camera::Camera;
use mvlift::data::openpose::PersonKeypoints;
use mvlift::data::subject::{assemble, choose_subject, SubjectOptions};

const J: usize = 18;

fn ring(n: usize) -> Vec<Camera> {
    (0..n)
        .map(|i| {
            let a = i as f32 / n as f32 * std::f32::consts::TAU;
            let c = Vec3::new(3200.0 * a.cos(), -1600.0, 3200.0 * a.sin());
            let z = (Vec3::new(0.0, -1000.0, 0.0) - c).normalize();
            let x = Vec3::Y.cross(z).normalize();
            let y = z.cross(x);
            let r = Mat3::from_cols(x, y, z).transpose();
            let rr = [r.row(0).to_array(), r.row(1).to_array(), r.row(2).to_array()];
            Camera::from_rows(format!("00_{i:02}"), [[1500.0, 0.0, 960.0], [0.0, 1500.0, 540.0], [0.0, 0.0, 1.0]], rr, (-(r * c)).to_array(), [0.0; 5], [1920, 1080])
        })
        .collect()
}

/// A standing person at `(x, z)` on the floor, 18 joints, world mm.
fn person(x: f32, z: f32) -> Vec<Vec3> {
    (0..J).map(|j| Vec3::new(x + 20.0 * (j as f32 - 9.0), -1700.0 + 95.0 * j as f32, z + 7.0 * (j % 3) as f32)).collect()
}

/// The detection of `body` in `cam`, with a deterministic pseudo-noise of about `noise` px.
fn detect(cam: &Camera, body: &[Vec3], noise: f32, salt: usize) -> PersonKeypoints {
    let joints = body
        .iter()
        .enumerate()
        .map(|(j, &p)| cam.project_pinhole(p).unwrap() + noise * Vec2::new(((j * 7 + salt) as f32).sin(), ((j * 3 + salt * 5) as f32).cos()))
        .collect();
    PersonKeypoints { joints, vis: vec![0.8; J] }
}

#[test]
fn single_person_everywhere_is_taken_as_is() {
    let cams = ring(5);
    let s = person(100.0, -50.0);
    let people: Vec<Vec<PersonKeypoints>> = cams.iter().enumerate().map(|(i, c)| vec![detect(c, &s, 5.0, i)]).collect();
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
        .map(|(i, c)| if i == 3 { vec![detect(c, &o, 5.0, i)] } else { vec![detect(c, &s, 5.0, i)] })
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
            if i % 2 == 0 { vec![da, db] } else { vec![db, da] }
        })
        .collect();
    let refs: Vec<&Camera> = cams.iter().collect();
    let ch = choose_subject(&refs, &people, &SubjectOptions::default()).unwrap();
    assert_eq!(ch.rejected, 0);
    let chose_a: Vec<bool> = ch.chosen.iter().enumerate().map(|(i, q)| (q.unwrap() == 0) == (i % 2 == 0)).collect();
    assert!(chose_a.iter().all(|&x| x) || chose_a.iter().all(|&x| !x), "mixed two people: {:?}", ch.chosen);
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
    let mut people: Vec<Vec<PersonKeypoints>> = cams.iter().enumerate().map(|(i, c)| vec![detect(c, &s, 3.0, i)]).collect();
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
