//! Unit tests of one joint's triangulation, including the real-capture failure of issue 11 (a
//! confident edge-clamped detection outvoting correct low-confidence views), rebuilt without
//! any real file.

use super::*;

/// A camera at `centre` looking at `target`, 1500 px focal length, 1920 x 1080, no distortion.
fn looking_at(name: &str, centre: Vec3, target: Vec3) -> Camera {
    let z = (target - centre).normalize();
    let x = Vec3::Y.cross(z).normalize();
    let y = z.cross(x);
    let r = glam::Mat3::from_cols(x, y, z).transpose();
    let t = -(r * centre);
    Camera {
        name: name.into(),
        k: glam::Mat3::from_cols_array(&[1500.0, 0.0, 0.0, 0.5, 1480.0, 0.0, 960.0, 540.0, 1.0]),
        r,
        t,
        dist: [0.0; 5],
        resolution: [1920, 1080],
        lens: crate::camera::Lens::Standard,
    }
}

fn ring(n: usize) -> Vec<Camera> {
    // cameras on a 3 m circle looking at the origin, x_cam = R X + t
    (0..n)
        .map(|i| {
            let a = i as f32 / n as f32 * std::f32::consts::TAU;
            looking_at(
                &format!("00_{i:02}"),
                Vec3::new(3000.0 * a.cos(), -500.0, 3000.0 * a.sin()),
                Vec3::ZERO,
            )
        })
        .collect()
}

/// Four cameras of a capture room at different heights and bearings (world -y up, mm), aimed at
/// a standing person's head.
fn room() -> (Vec<Camera>, Vec3) {
    let nose = Vec3::new(100.0, -1600.0, -50.0);
    let at = |deg: f32, r: f32, h: f32| {
        Vec3::new(r * deg.to_radians().cos(), -h, r * deg.to_radians().sin())
    };
    let cams = vec![
        looking_at("00_00", at(0.0, 3200.0, 2400.0), nose),
        looking_at("00_01", at(75.0, 3000.0, 1200.0), nose),
        looking_at("00_02", at(160.0, 3300.0, 2000.0), nose),
        looking_at("00_03", at(250.0, 2900.0, 900.0), nose),
    ];
    (cams, nose)
}

#[test]
fn noise_free_joint_is_exact() {
    let cams = ring(5);
    let x = Vec3::new(123.0, -456.0, 78.0);
    let obs: Vec<Observation> =
        cams.iter().map(|c| (c, c.project_pinhole(x).unwrap(), 0.7)).collect();
    let (p, res) = triangulate_joint(&obs).unwrap();
    assert!((p - x).length() < 0.1, "{p} vs {x}");
    assert!(res < 0.01);
}

#[test]
fn one_bad_view_is_dropped() {
    let cams = ring(5);
    let x = Vec3::new(-50.0, 200.0, 300.0);
    let mut obs: Vec<Observation> =
        cams.iter().map(|c| (c, c.project_pinhole(x).unwrap(), 1.0)).collect();
    obs[2].1 += Vec2::new(250.0, -180.0);
    let t = triangulate_joint_with(&obs, &TriangulateOptions::default()).unwrap();
    assert_eq!(t.views, 4);
    assert!((t.point - x).length() < 0.1, "{} vs {x}", t.point);
}

#[test]
fn needs_two_views() {
    let cams = ring(3);
    let x = Vec3::ZERO;
    let obs = [(&cams[0], cams[0].project_pinhole(x).unwrap(), 1.0), (&cams[1], Vec2::ZERO, 0.0)];
    assert_eq!(
        triangulate_joint_why(&obs, &TriangulateOptions::default()),
        Err(Missing::TooFewViews)
    );
}

#[test]
fn confident_edge_clamped_view_is_outvoted_by_low_confidence_views() {
    // issue 11: camera A puts the nose at x = 0 with confidence 0.68; B sees it correctly at
    // 0.58; C and D correctly but at 0.07 and 0.18 (a face from the side). Correct views carry
    // a few px of detector error.
    let (cams, nose) = room();
    let px = |c: usize| cams[c].project_pinhole(nose).unwrap();
    let a = Vec2::new(0.0, px(0).y);
    assert!((a - px(0)).length() > 400.0, "the clamped detection is far from the truth");
    let obs = [
        (&cams[0], a, 0.68),
        (&cams[1], px(1) + Vec2::new(4.0, -3.0), 0.58),
        (&cams[2], px(2) + Vec2::new(-6.0, 5.0), 0.07),
        (&cams[3], px(3) + Vec2::new(3.0, 7.0), 0.18),
    ];
    let t =
        triangulate_joint_with(&obs, &TriangulateOptions::default()).expect("three views agree");
    assert_eq!(t.views, 3, "the clamped view is not believed");
    assert!(
        (t.point - nose).length() < 30.0,
        "{} is {} mm from {nose}",
        t.point,
        (t.point - nose).length()
    );
}

#[test]
fn wrong_view_alone_against_one_correct_view_is_missing() {
    let (cams, nose) = room();
    let px = |c: usize| cams[c].project_pinhole(nose).unwrap();
    for wrong in [Vec2::new(0.0, px(0).y), Vec2::new(px(0).x, 0.0)] {
        let obs = [(&cams[0], wrong, 0.68), (&cams[1], px(1) + Vec2::new(4.0, -3.0), 0.58)];
        let got = triangulate_joint_why(&obs, &TriangulateOptions::default());
        assert!(got.is_err(), "{wrong}: placed at {:?}", got.map(|t| t.point));
    }
    // the same two views, both correct, are enough
    let obs = [
        (&cams[0], px(0) + Vec2::new(-2.0, 3.0), 0.68),
        (&cams[1], px(1) + Vec2::new(4.0, -3.0), 0.58),
    ];
    let t =
        triangulate_joint_with(&obs, &TriangulateOptions::default()).expect("two correct views");
    assert!((t.point - nose).length() < 30.0);
}

#[test]
fn nearly_parallel_views_are_not_enough() {
    // two cameras 200 mm apart 3 m away: rays meet at under 4 degrees
    let x = Vec3::new(0.0, -1000.0, 0.0);
    let cams = [
        looking_at("a", Vec3::new(3000.0, -1000.0, 0.0), x),
        looking_at("b", Vec3::new(3000.0, -1000.0, 200.0), x),
    ];
    let obs: Vec<Observation> =
        cams.iter().map(|c| (c, c.project_pinhole(x).unwrap(), 0.9)).collect();
    assert_eq!(
        triangulate_joint_why(&obs, &TriangulateOptions::default()),
        Err(Missing::NoParallax)
    );
}

#[test]
fn confidence_grows_with_views_and_falls_with_residual() {
    let (cams, nose) = room();
    let obs: Vec<Observation> =
        cams.iter().map(|c| (c, c.project_pinhole(nose).unwrap(), 0.5)).collect();
    let opts = TriangulateOptions::default();
    let four = triangulate_joint_with(&obs, &opts).unwrap();
    let two = triangulate_joint_with(&obs[..2], &opts).unwrap();
    assert!(
        four.confidence > 0.8 && two.confidence <= 0.5 && two.confidence > 0.1,
        "{} vs {}",
        four.confidence,
        two.confidence
    );
    // the formula itself: a residual of huber_px halves it; rays at 30 degrees or more cost nothing
    assert!((confidence(4, 15.0, 40.0, 15.0) - 0.4375).abs() < 1e-6);
    assert!((confidence(2, 0.0, 90.0, 15.0) - 0.5).abs() < 1e-6);
    assert!(
        confidence(2, 15.0, 10.0, 15.0) <= 0.1,
        "two views, high residual, little parallax: missing"
    );
}
