//! Choosing the subject among several detected people by agreement between views, and matching
//! everyone across views (`mvlift::associate`).

mod common;

use common::ring::{person, pixels, ring, J};
use glam::{Vec2, Vec3};
use mvlift::associate::hypothesis::{assemble, choose_subject, SubjectOptions};
use mvlift::camera::Camera;
use mvlift::data::formats::openpose::PersonKeypoints;

/// The detection of `body` in `cam`, with a deterministic pseudo-noise of about `noise` px.
fn detect(cam: &Camera, body: &[Vec3], noise: f32, salt: usize) -> PersonKeypoints {
    PersonKeypoints { joints: pixels(cam, body, noise, salt), vis: vec![0.8; J] }
}

#[test]
fn single_person_everywhere_is_taken_as_is() {
    let cams = ring(5);
    let s = person(100.0, -50.0);
    let people: Vec<Vec<PersonKeypoints>> =
        cams.iter().enumerate().map(|(i, c)| vec![detect(c, &s, 5.0, i)]).collect();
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
        .map(
            |(i, c)| if i == 3 { vec![detect(c, &o, 5.0, i)] } else { vec![detect(c, &s, 5.0, i)] },
        )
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
            if i % 2 == 0 {
                vec![da, db]
            } else {
                vec![db, da]
            }
        })
        .collect();
    let refs: Vec<&Camera> = cams.iter().collect();
    let ch = choose_subject(&refs, &people, &SubjectOptions::default()).unwrap();
    assert_eq!(ch.rejected, 0);
    let chose_a: Vec<bool> =
        ch.chosen.iter().enumerate().map(|(i, q)| (q.unwrap() == 0) == (i % 2 == 0)).collect();
    assert!(
        chose_a.iter().all(|&x| x) || chose_a.iter().all(|&x| !x),
        "mixed two people: {:?}",
        ch.chosen
    );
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
    let mut people: Vec<Vec<PersonKeypoints>> =
        cams.iter().enumerate().map(|(i, c)| vec![detect(c, &s, 3.0, i)]).collect();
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

#[test]
fn associate_finds_everyone_in_any_order() {
    use mvlift::associate::associate;
    // three people in 8 cameras, each camera's detections in its own order; person 2 is not
    // detected by cameras 1 and 5
    let cams = ring(8);
    let bodies = [person(-500.0, 0.0), person(400.0, 350.0), person(300.0, -600.0)];
    let mut labels = Vec::new();
    let people: Vec<Vec<PersonKeypoints>> = cams
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let mut order: Vec<usize> =
                (0..3).filter(|&k| !(k == 2 && (i == 1 || i == 5))).collect();
            let n = order.len();
            order.rotate_left(i % n);
            labels.push(order.clone());
            order.iter().map(|&k| detect(c, &bodies[k], 6.0, i * 3 + k)).collect()
        })
        .collect();
    let refs: Vec<&Camera> = cams.iter().collect();
    let a = associate(&refs, &people, &SubjectOptions::default());
    assert_eq!(a.people.len(), 3);
    assert_eq!(a.unassigned, 0);
    let mut seen = Vec::new();
    for p in &a.people {
        let who: Vec<usize> =
            p.chosen.iter().enumerate().filter_map(|(c, q)| q.map(|q| labels[c][q])).collect();
        assert!(who.iter().all(|&k| k == who[0]), "one association mixes people {who:?}");
        assert_eq!(who.len(), if who[0] == 2 { 6 } else { 8 });
        assert!((p.body[1].unwrap() - bodies[who[0]][1]).length() < 60.0);
        seen.push(who[0]);
    }
    seen.sort();
    assert_eq!(seen, [0, 1, 2]);
}

#[test]
fn a_view_labelled_left_for_right_is_taken_flipped() {
    use mvlift::associate::{associate, flip::flipped};
    // camera 3 labels the whole person left for right (OpenPose's front/back confusion): the
    // per-frame choice takes it as it is, with a body bent towards it; the association takes it
    // flipped back
    let cams = ring(6);
    let s = person(0.0, 0.0);
    let mut people: Vec<Vec<PersonKeypoints>> =
        cams.iter().enumerate().map(|(i, c)| vec![detect(c, &s, 4.0, i)]).collect();
    let right = people[3][0].clone();
    people[3][0] = flipped(&right);
    let refs: Vec<&Camera> = cams.iter().collect();
    let opts = SubjectOptions::default();
    assert_eq!(choose_subject(&refs, &people, &opts).unwrap().chosen[3], Some(0));
    let a = associate(&refs, &people, &opts);
    assert_eq!((a.people.len(), a.flipped), (1, 1));
    let (_, v3) = a.views[0].iter().find(|(c, _)| *c == 3).unwrap();
    assert_eq!(v3, &right);
}
