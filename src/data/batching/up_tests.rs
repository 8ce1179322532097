use super::*;
use crate::data::frame::{MultiViewFrame, Pose3d, Sequence};
use crate::skeleton::{SkeletonKind, BODY_JOINTS};
use glam::Mat3;

/// A dataset of triangulated bodies: `upright` frames standing along `up` (with some lean), and
/// `lying` frames with the body horizontal, in every heading.
fn bodies(up: Vec3, upright: usize, lying: usize) -> Dataset {
    let sk = SkeletonKind::Body.skeleton();
    let (neck, ra, la) = (
        sk.index_of("Neck").unwrap(),
        sk.index_of("RAnkle").unwrap(),
        sk.index_of("LAnkle").unwrap(),
    );
    // any two directions orthogonal to up
    let side = up.any_orthonormal_vector();
    let front = up.cross(side);
    let mut frames = Vec::new();
    for i in 0..upright + lying {
        let a = i as f32 * 2.399; // the golden angle: every heading
        let heading = side * a.cos() + front * a.sin();
        let body_axis = if i < upright {
            (up + 0.15 * (i as f32 * 0.7).sin() * heading).normalize()
        } else {
            heading
        };
        let mut p = Pose3d::missing(BODY_JOINTS);
        let foot = Vec3::new(100.0, 20.0, -300.0) + 40.0 * heading;
        p.joints[ra] = foot + 120.0 * heading.cross(body_axis);
        p.joints[la] = foot - 120.0 * heading.cross(body_axis);
        p.joints[neck] = foot + 1400.0 * body_axis;
        for j in [neck, ra, la] {
            p.weight[j] = 0.9;
        }
        frames.push(MultiViewFrame {
            frame: i as u32,
            person: 0,
            track: 0,
            views: Vec::new(),
            truth: None,
            truth_id: None,
            triangulated: Some(p),
        });
    }
    Dataset {
        skeleton: SkeletonKind::Body,
        markers: false,
        sequences: vec![Sequence { name: "s".into(), cameras: Vec::new(), frames }],
    }
}

fn degrees(a: Vec3, b: Vec3) -> f32 {
    a.normalize().dot(b.normalize()).clamp(-1.0, 1.0).acos().to_degrees()
}

#[test]
fn auto_finds_the_panoptic_up_despite_lying_frames() {
    let e = estimate_up(&bodies(Vec3::new(0.0, -1.0, 0.0), 300, 100)).unwrap();
    assert_eq!(e.up, Vec3::new(0.0, -1.0, 0.0));
    assert_eq!(e.snapped.map(|s| s.0), Some("-y"));
    assert_eq!((e.frames, e.kept), (400, 300), "the lying frames are gated out");
    assert!(e.median_deg > 1.0 && e.median_deg < 10.0, "{}", e.median_deg);
    assert!(e.describe().contains("-y") && e.describe().contains("300 of 400"), "{}", e.describe());
}

#[test]
fn auto_keeps_a_tilted_world_up_as_measured() {
    // a world whose up is 12 degrees off +z: not snapped
    let up = Mat3::from_rotation_x(12f32.to_radians()) * Vec3::Z;
    let e = estimate_up(&bodies(up, 200, 0)).unwrap();
    assert!(e.snapped.is_none());
    assert!(degrees(e.up, up) < 1.0, "{} deg off", degrees(e.up, up));
    // 3 degrees off: snapped onto +z
    let up3 = Mat3::from_rotation_x(3f32.to_radians()) * Vec3::Z;
    let e = estimate_up(&bodies(up3, 200, 0)).unwrap();
    assert_eq!(e.up, Vec3::Z);
    assert!((e.snapped.unwrap().1 - 3.0).abs() < 1.0);
}

#[test]
fn auto_refuses_without_enough_upright_frames() {
    assert!(estimate_up(&bodies(Vec3::Y, 5, 0)).is_none(), "too few frames");
    assert!(estimate_up(&bodies(Vec3::Y, 20, 200)).is_none(), "mostly lying: no consistent up");
    let err = UpSetting::Auto.resolve(&bodies(Vec3::Y, 5, 0), false).unwrap_err().to_string();
    assert!(err.contains("data.up") && err.contains("-y"), "{err}");
}

#[test]
fn settings_parse_and_round_trip() {
    assert_eq!(UpSetting::parse("auto").unwrap(), UpSetting::Auto);
    assert_eq!(UpSetting::parse("-y").unwrap(), UpSetting::Given([0.0, -1.0, 0.0]));
    assert_eq!(UpSetting::parse("z").unwrap(), UpSetting::Given([0.0, 0.0, 1.0]));
    assert_eq!(UpSetting::parse("0.1, 0, 2").unwrap(), UpSetting::Given([0.1, 0.0, 2.0]));
    for bad in ["up", "-w", "[0, 0, 0]", "1, 2"] {
        assert!(UpSetting::parse(bad).is_err(), "{bad}");
    }
    #[derive(Serialize, Deserialize, PartialEq, Debug)]
    struct T {
        up: UpSetting,
    }
    for (text, want) in [
        ("up = \"auto\"", UpSetting::Auto),
        ("up = \"+z\"", UpSetting::Given([0.0, 0.0, 1.0])),
        ("up = [0.0, 0.5, -1.0]", UpSetting::Given([0.0, 0.5, -1.0])),
        ("up = [0, 0, 1]", UpSetting::Given([0.0, 0.0, 1.0])),
    ] {
        let t: T = toml::from_str(text).unwrap_or_else(|e| panic!("{text}: {e}"));
        assert_eq!(t.up, want, "{text}");
        let back: T = toml::from_str(&toml::to_string(&t).unwrap()).unwrap();
        assert_eq!(back, t);
    }
    let err = toml::from_str::<T>("up = [0, 0, 0]").unwrap_err().to_string();
    assert!(err.contains("not a direction"), "{err}");
    let (u, line) =
        UpSetting::Given([0.0, 0.0, 2.0]).resolve(&bodies(Vec3::Y, 0, 0), false).unwrap();
    assert_eq!(u, Vec3::Z);
    assert!(line.contains("+z") && line.contains("not checked"), "{line}");
    // a list of two numbers named what is wrong ("did not match any variant of untagged enum")
    let err = toml::from_str::<T>("up = [0.0, 1.0]").unwrap_err().to_string();
    assert!(
        err.contains("[0.0, 1.0]") && err.contains("three") && err.contains("[x, y, z]"),
        "{err}"
    );
    let err = toml::from_str::<T>("up = 3").unwrap_err().to_string();
    assert!(err.contains("\"auto\", an axis"), "{err}");
}

#[test]
fn a_given_up_is_measured_against_the_skeletons_and_refused_far_from_them() {
    let data = bodies(Vec3::new(0.0, -1.0, 0.0), 50, 0);
    let (_, line) = UpSetting::Given([0.0, -1.0, 0.0]).resolve(&data, false).unwrap();
    assert!(line.contains("deg from it"), "{line}");
    // a tilted rig within the threshold: taken, with its angle
    let tilted = [0.0, -1.0, (20f64).to_radians().tan()];
    let (_, line) = UpSetting::Given(tilted).resolve(&data, false).unwrap();
    assert!(line.contains("20.") || line.contains("19."), "{line}");
    // a wrong axis: refused, naming the measured direction, the nearest axis and the way out
    for wrong in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]] {
        let e = UpSetting::Given(wrong).resolve(&data, false).unwrap_err().to_string();
        assert!(
            e.contains("data.up") && e.contains("\"-y\"") && e.contains("trust_up"),
            "{wrong:?}: {e}"
        );
    }
    let (_, line) = UpSetting::Given([1.0, 0.0, 0.0]).resolve(&data, true).unwrap();
    assert!(line.contains("90.") && line.contains("trusted"), "{line}");
}
