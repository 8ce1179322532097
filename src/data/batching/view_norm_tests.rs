use super::*;
use crate::data::batching::input_norm::InputNorm;

const ROOT: usize = 1;
/// The world's up of Panoptic and the synthetic rig.
const UP: Vec3 = Vec3::new(0.0, -1.0, 0.0);

/// K with skew and non-square pixels, so that nothing below holds only for a simple K.
fn k() -> Mat3 {
    Mat3::from_cols_array(&[1500.0, 0.0, 0.0, 1.2, 1507.0, 0.0, 980.0, 530.0, 1.0])
}

/// A camera at `eye` looking at `target` (world -Y up), rolled by `roll` about its optical axis.
fn camera(eye: DVec3, target: DVec3, roll: f64) -> Camera {
    let z = (target - eye).normalize();
    let x = DVec3::Y.cross(z).normalize();
    let y = z.cross(x);
    let r = DMat3::from_cols(x, y, z).transpose();
    let r = DMat3::from_rotation_z(roll) * r;
    let t = -(r * eye);
    let rows = |m: DMat3| {
        let c = m.transpose().to_cols_array_2d();
        c.map(|row| row.map(|v| v as f32))
    };
    let kr = k().transpose().to_cols_array_2d();
    Camera::from_rows("c", kr, rows(r), t.as_vec3().to_array(), [0.0; 5], [1920, 1080])
}

/// A 6-joint pose (world mm, -Y up) around a person 1 m tall at `at`.
fn pose(at: Vec3) -> Vec<Vec3> {
    [
        (0.0, -1700.0, 0.0),
        (0.0, -1500.0, 0.0),
        (-200.0, -1450.0, 50.0),
        (250.0, -1100.0, -80.0),
        (-100.0, -900.0, 0.0),
        (120.0, -100.0, 60.0),
    ]
    .iter()
    .map(|&(x, y, z)| at + Vec3::new(x, y, z))
    .collect()
}

fn pixels(cam: &Camera, world: &[Vec3]) -> (Vec<Vec2>, Vec<f32>) {
    let mut vis = vec![1.0; world.len()];
    vis[4] = 0.0; // a missing joint
    let px = world
        .iter()
        .zip(&vis)
        .map(|(x, v)| if *v > 0.0 { cam.project_pinhole(*x).unwrap() } else { Vec2::ZERO })
        .collect();
    (px, vis)
}

fn max_px(a: &[Vec2], b: &[Vec2]) -> f32 {
    a.iter().zip(b).map(|(x, y)| (*x - *y).length()).fold(0.0, f32::max)
}

fn orthonormal_error(r: &DMat3) -> f64 {
    let e = (*r * r.transpose() - DMat3::IDENTITY)
        .to_cols_array()
        .iter()
        .fold(0.0f64, |m, v| m.max(v.abs()));
    e.max((r.determinant() - 1.0).abs())
}

/// Cameras of every kind: level, high and looking down, low and looking up, rolled both ways.
fn cameras() -> Vec<Camera> {
    let aim = DVec3::new(0.0, -1000.0, 0.0);
    vec![
        camera(DVec3::new(3000.0, -1000.0, 0.0), aim, 0.0),
        camera(DVec3::new(-2000.0, -2900.0, 1500.0), aim, 0.45),
        camera(DVec3::new(500.0, -400.0, -2500.0), aim, -0.5),
        camera(DVec3::new(1500.0, -3000.0, 1500.0), DVec3::new(300.0, -800.0, 0.0), 2.8),
    ]
}

#[test]
fn view_rotations_are_rotations() {
    let world = pose(Vec3::new(200.0, 0.0, -100.0));
    for cam in cameras() {
        let (px, _) = pixels(&cam, &world);
        for mode in [ViewNorm::None, ViewNorm::Upright, ViewNorm::LookAtRoot] {
            let r = view_rotation(mode, (cam.r * UP).as_dvec3(), &cam.k, Some(px[ROOT]));
            assert!(orthonormal_error(&r) < 1e-12, "{mode:?}: {r:?}");
        }
        // upright turns about the optical axis only
        let r = view_rotation(ViewNorm::Upright, (cam.r * UP).as_dvec3(), &cam.k, Some(px[ROOT]));
        assert!((r * DVec3::Z - DVec3::Z).length() < 1e-12);
    }
}

#[test]
fn turned_views_have_zero_roll() {
    let world = pose(Vec3::new(200.0, 0.0, -100.0));
    for cam in cameras() {
        let (px, vis) = pixels(&cam, &world);
        for mode in [ViewNorm::Upright, ViewNorm::LookAtRoot] {
            let v = turn_view(mode, Some(UP), &cam, &px, &vis, ROOT);
            // the virtual camera's x axis is horizontal and its y axis (image down) points down
            let (r_virtual, _) = v.extrinsics(&cam.r, cam.t);
            let rows = r_virtual.transpose();
            assert!(
                rows.x_axis.dot(UP).abs() < 1e-6,
                "{mode:?}: x axis . up = {}",
                rows.x_axis.dot(UP)
            );
            assert!(rows.y_axis.dot(UP) < 0.0);
            // and so, in the warped image, a point straight above another (in the world) is straight
            // above it at the principal point's column: the vanishing point of the world's up lies
            // on the vertical through the principal point
            let up_v = v.r_v * (cam.r * UP).as_dvec3();
            assert!(up_v.x.abs() < 1e-9 && up_v.y < 0.0, "{mode:?}: {up_v:?}");
        }
    }
}

#[test]
fn look_at_root_puts_the_root_on_the_principal_point() {
    let world = pose(Vec3::new(600.0, 0.0, 300.0));
    for cam in cameras() {
        let (px, vis) = pixels(&cam, &world);
        let v = turn_view(ViewNorm::LookAtRoot, Some(UP), &cam, &px, &vis, ROOT);
        let c = Vec2::new(cam.k.z_axis.x, cam.k.z_axis.y);
        assert!((v.joints[ROOT] - c).length() < 1e-3, "{:?} vs {c:?}", v.joints[ROOT]);
    }
}

#[test]
fn the_warp_is_the_virtual_cameras_projection_and_round_trips() {
    let world = pose(Vec3::new(-300.0, 0.0, 200.0));
    for cam in cameras() {
        let (px, vis) = pixels(&cam, &world);
        for mode in [ViewNorm::Upright, ViewNorm::LookAtRoot] {
            let v = turn_view(mode, Some(UP), &cam, &px, &vis, ROOT);
            // the virtual camera (R_v R, R_v t, K) projects the world onto the warped pixels
            let (r, t) = v.extrinsics(&cam.r, cam.t);
            let virtual_cam = Camera { r, t, ..cam.clone() };
            for (j, x) in world.iter().enumerate().filter(|(j, _)| vis[*j] > 0.0) {
                let p = virtual_cam.project_pinhole(*x).unwrap();
                assert!(
                    (p - v.joints[j]).length() < 2e-3,
                    "{mode:?} joint {j}: {p:?} vs {:?}",
                    v.joints[j]
                );
            }
            // a missing joint stays missing and at (0, 0)
            assert_eq!((v.joints[4], v.vis[4]), (Vec2::ZERO, 0.0));
            // warping back with R_v^T gives the real pixels
            let (back, back_vis) = warp_points(&v.r_v.transpose(), &cam.k, &v.joints, &v.vis);
            assert!(max_px(&back, &px) < 1e-3, "{mode:?}: {}", max_px(&back, &px));
            assert_eq!(back_vis, vis);
            // and a pose turned by R_v, then R_v^T, is the pose
            let pose_cam: Vec<f32> =
                world.iter().flat_map(|x| (cam.r * (*x - world[ROOT])).to_array()).collect();
            let mut turned = pose_cam.clone();
            rotate_poses(&v.rotation(), &mut turned);
            // (the first camera is level and unrolled: upright leaves it as it is)
            let turns = (v.r_v - DMat3::IDENTITY).to_cols_array().iter().any(|d| d.abs() > 1e-3);
            assert_eq!(
                turned.iter().zip(&pose_cam).any(|(a, b)| (a - b).abs() > 1.0),
                turns,
                "{mode:?}"
            );
            rotate_poses(&v.rotation().transpose(), &mut turned);
            let err = turned.iter().zip(&pose_cam).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
            assert!(err < 1e-3, "{mode:?}: round trip off by {err} mm");
        }
    }
}

#[test]
fn a_rolled_camera_gives_the_input_of_the_unrolled_one() {
    let world = pose(Vec3::new(150.0, 0.0, -250.0));
    let (eye, aim) = (DVec3::new(-2400.0, -2600.0, 1900.0), DVec3::new(0.0, -1000.0, 0.0));
    let level = camera(eye, aim, 0.0);
    let rolled = camera(eye, aim, 26f64.to_radians());
    let (px_level, vis) = pixels(&level, &world);
    let (px_rolled, _) = pixels(&rolled, &world);
    assert!(max_px(&px_level, &px_rolled) > 50.0, "the roll must move the pixels");
    for mode in [ViewNorm::Upright, ViewNorm::LookAtRoot] {
        let a = turn_view(mode, Some(UP), &level, &px_level, &vis, ROOT);
        let b = turn_view(mode, Some(UP), &rolled, &px_rolled, &vis, ROOT);
        assert!(max_px(&a.joints, &b.joints) < 2e-3, "{mode:?}: {}", max_px(&a.joints, &b.joints));
        for input in [InputNorm::Pixels, InputNorm::Camera, InputNorm::PoseScale] {
            let da = input.offsets(&a.joints, &a.vis, ROOT, &level.k).unwrap();
            let db = input.offsets(&b.joints, &b.vis, ROOT, &rolled.k).unwrap();
            let tol = if input == InputNorm::Camera { 2e-6 } else { 2e-3 };
            assert!(max_px(&da, &db) < tol, "{mode:?} {input:?}: {}", max_px(&da, &db));
        }
        // the two virtual cameras are one camera
        let (ra, ta) = a.extrinsics(&level.r, level.t);
        let (rb, tb) = b.extrinsics(&rolled.r, rolled.t);
        assert!(
            (ra - rb).to_cols_array().iter().all(|d| d.abs() < 1e-6) && (ta - tb).length() < 1e-3
        );
    }
    // without turning, the inputs differ
    let da = InputNorm::Camera.offsets(&px_level, &vis, ROOT, &level.k).unwrap();
    let db = InputNorm::Camera.offsets(&px_rolled, &vis, ROOT, &rolled.k).unwrap();
    assert!(max_px(&da, &db) > 1e-2);
}

#[test]
fn a_camera_looking_straight_down_is_left_as_it_is() {
    // optical axis = world down: no image up to turn to (camera() cannot aim straight down, its
    // x axis being Y x z, so the rows x, y, z are written out)
    let r = [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]];
    let down = Camera::from_rows(
        "down",
        k().transpose().to_cols_array_2d(),
        r,
        [0.0, 0.0, 4000.0],
        [0.0; 5],
        [1920, 1080],
    );
    assert!(
        (down.r * UP - Vec3::new(0.0, 0.0, -1.0)).length() < 1e-6,
        "the camera looks along -up"
    );
    let world = pose(Vec3::new(0.0, 0.0, 100.0));
    let (px, vis) = pixels(&down, &world);
    let v = turn_view(ViewNorm::Upright, Some(UP), &down, &px, &vis, ROOT);
    assert!(!v.is_turned());
    assert_eq!(v.joints, px);
    assert_eq!(axis_frame(DVec3::Z, DVec3::new(0.0, 0.0, -1.0)), None);
    assert_eq!(axis_frame(DVec3::Z, DVec3::new(0.5 * MIN_PERP, 0.0, -1.0)), None);
    // just past the threshold the frame exists and is a rotation
    let r = axis_frame(DVec3::Z, DVec3::new(2.0 * MIN_PERP, 0.0, -1.0)).unwrap();
    assert!(orthonormal_error(&r) < 1e-12);
    // nor is a view without a world (no calibration), nor `none`
    let level = &cameras()[1];
    let (px, vis) = pixels(level, &world);
    assert!(!turn_view(ViewNorm::Upright, None, level, &px, &vis, ROOT).is_turned());
    assert!(!turn_view(ViewNorm::None, Some(UP), level, &px, &vis, ROOT).is_turned());
    assert!(turn_view(ViewNorm::Upright, Some(UP), level, &px, &vis, ROOT).is_turned());
    // a degenerate up (zero) does not divide by zero
    assert_eq!(axis_frame(DVec3::Z, DVec3::ZERO), None);
}

#[test]
fn look_at_root_without_a_root_turns_like_upright() {
    let cam = &cameras()[2];
    let (px, mut vis) = pixels(cam, &pose(Vec3::ZERO));
    vis[ROOT] = 0.0;
    let a = turn_view(ViewNorm::LookAtRoot, Some(UP), cam, &px, &vis, ROOT);
    let b = turn_view(ViewNorm::Upright, Some(UP), cam, &px, &vis, ROOT);
    assert!(a.is_turned());
    assert_eq!(a, b);
}

#[test]
fn the_config_spelling_round_trips() {
    for mode in [ViewNorm::None, ViewNorm::Upright, ViewNorm::LookAtRoot] {
        let s = serde_json::to_string(&mode).unwrap();
        assert_eq!(s, format!("\"{}\"", mode.as_str()));
        assert_eq!(serde_json::from_str::<ViewNorm>(&s).unwrap(), mode);
    }
}
