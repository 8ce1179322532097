//! Windows of a track (`[model] window`): which frames a window reads (never across a gap, a cut
//! or another track; a view missing in the camera an empty slot), and the batch input they make
//! (the centre's slot the single-frame input, empty slots 0, neighbours seen by the centre's
//! virtual camera).

use glam::{Mat3, Vec3};
use mvlift::camera::Camera;
use mvlift::data::batching::batcher::Batcher;
use mvlift::data::batching::normalize::{InputNorm, Normalizer, ViewNorm};
use mvlift::data::batching::view_norm::turn_view;
use mvlift::data::batching::window::{validate, Tracks};
use mvlift::data::frame::{Dataset, FrameRef, MultiViewFrame, Sequence, View};
use mvlift::skeleton::SkeletonKind;
use mvlift::triangulate::{triangulate_dataset, TriangulateOptions};

const J: usize = 18;
const W: usize = 5;

/// Three cameras on a 3 m circle, 1.5 m up, looking at the centre.
fn ring() -> Vec<Camera> {
    (0..3)
        .map(|i| {
            let a = i as f32 / 3.0 * std::f32::consts::TAU;
            let c = Vec3::new(3000.0 * a.cos(), -1500.0, 3000.0 * a.sin());
            let z = (Vec3::new(0.0, -1000.0, 0.0) - c).normalize();
            let x = Vec3::Y.cross(z).normalize();
            let r = Mat3::from_cols(x, z.cross(x), z).transpose();
            let rows = [r.row(0).to_array(), r.row(1).to_array(), r.row(2).to_array()];
            let k = [[1500.0, 0.0, 960.0], [0.0, 1500.0, 540.0], [0.0, 0.0, 1.0]];
            Camera::from_rows(
                format!("c{i}"),
                k,
                rows,
                (-(r * c)).to_array(),
                [0.0; 5],
                [1920, 1080],
            )
        })
        .collect()
}

/// A moving body (world mm, Neck at index 1), one per `(frame, track)`.
fn body(n: u32, track: u32) -> Vec<Vec3> {
    (0..J)
        .map(|j| {
            let s = (n * 7 + track * 50 + j as u32 * 13) as f32;
            Vec3::new(
                30.0 * (j as f32 - 9.0) + 15.0 * s.sin() + 400.0 * track as f32,
                -1500.0 + 60.0 * j as f32,
                20.0 * s.cos() + 5.0 * n as f32,
            )
        })
        .collect()
}

/// Sequence `s`, frames ordered by (frame, person): person 0 on track 0 over frames 0-9 without
/// frame 5 (a gap) and without camera 1 in frame 3; a bystander (person 1, track 1) over 0-14;
/// person 0 again on track 2 over 10-14 (after a cut: `people = "one"` keeps both tracks as 0).
fn dataset() -> Dataset {
    let cameras = ring();
    let mut frames = Vec::new();
    for n in 0..15u32 {
        let mut here = Vec::new();
        if n < 10 && n != 5 {
            here.push((0, 0));
        }
        if n >= 10 {
            here.push((0, 2));
        }
        here.push((1, 1));
        for (person, track) in here {
            let x = body(n, track);
            let views = (0..3)
                .filter(|&c| !(n == 3 && track == 0 && c == 1))
                .map(|c| View {
                    camera: c,
                    joints: x.iter().map(|&p| cameras[c].project_pinhole(p).unwrap()).collect(),
                    vis: vec![0.9; J],
                })
                .collect();
            frames.push(MultiViewFrame {
                frame: n,
                person,
                track,
                views,
                truth: None,
                truth_id: None,
                triangulated: None,
            });
        }
    }
    let mut d = Dataset {
        skeleton: SkeletonKind::Body,
        markers: false,
        sequences: vec![Sequence { name: "s".into(), cameras, frames }],
    };
    triangulate_dataset(&mut d, &TriangulateOptions::default());
    d
}

/// The index of `(frame, track)` in the sequence.
fn at(d: &Dataset, n: u32, track: u32) -> FrameRef {
    let i = d.sequences[0].frames.iter().position(|f| f.frame == n && f.track == track).unwrap();
    FrameRef { seq: 0, frame: i }
}

/// `(frame number, camera)` of every slot of the window of `camera`'s view of `(n, track)`.
fn slots(d: &Dataset, t: &Tracks, n: u32, track: u32, camera: usize) -> Vec<Option<(u32, usize)>> {
    let centre = at(d, n, track);
    let vi = d.get(centre).0.views.iter().position(|v| v.camera == camera).unwrap();
    t.window(d, centre, vi, W)
        .into_iter()
        .map(|s| {
            s.map(|(r, v)| {
                let f = d.get(r).0;
                assert_eq!(f.track, track, "a slot of another track");
                (f.frame, f.views[v].camera)
            })
        })
        .collect()
}

#[test]
fn a_window_stops_at_gaps_cuts_and_the_split_and_skips_a_missing_view() {
    let d = dataset();
    let t = Tracks::new(&d, &d.all_frames());
    // the whole window: the bystander's frames at the same numbers are never read
    assert_eq!(
        slots(&d, &t, 2, 0, 1),
        [Some((0, 1)), Some((1, 1)), Some((2, 1)), None, Some((4, 1))],
        "frame 3 lacks camera 1: an empty slot, and the window goes on past it"
    );
    // frame 5 is a gap: frame 6 is not read although it is on the track
    assert_eq!(slots(&d, &t, 4, 0, 0), [Some((2, 0)), Some((3, 0)), Some((4, 0)), None, None]);
    // frame 10 is person 0 again, on another track (a cut): not read
    assert_eq!(slots(&d, &t, 9, 0, 2), [Some((7, 2)), Some((8, 2)), Some((9, 2)), None, None]);
    assert_eq!(slots(&d, &t, 10, 2, 2), [None, None, Some((10, 2)), Some((11, 2)), Some((12, 2))]);
    // the track's start; and the bystander's own track, whole
    assert_eq!(slots(&d, &t, 0, 0, 0), [None, None, Some((0, 0)), Some((1, 0)), Some((2, 0))]);
    assert!(slots(&d, &t, 5, 1, 0).iter().all(Option::is_some));
    // a split without frame 7 (a cut in time): the window of 8 stops there
    let split: Vec<FrameRef> = d.all_frames().into_iter().filter(|&r| r != at(&d, 7, 0)).collect();
    let cut = Tracks::new(&d, &split);
    assert_eq!(slots(&d, &cut, 8, 0, 0), [None, None, Some((8, 0)), Some((9, 0)), None]);
}

#[test]
fn the_window_is_odd_and_positive_or_an_error_naming_the_key() {
    for bad in [0, 2, 26] {
        let e = validate("model.window", bad).unwrap_err().to_string();
        assert!(e.contains("model.window") && e.contains(&bad.to_string()), "{e}");
    }
    for good in [1, 3, 27] {
        validate("model.window", good).unwrap();
    }
}

/// The batch inputs (samples, in_dim) of every usable view of `d`, in evaluation order, for a
/// normaliser of window `w`.
fn inputs(d: &Dataset, norm: &Normalizer, ups: Option<&[Vec3]>) -> (Vec<Vec<f32>>, Vec<usize>) {
    let frames = d.all_frames();
    let b = Batcher::turned(d, &frames, 1, 4, 0, norm, true, ups).unwrap();
    let (mut rows, mut ids) = (Vec::new(), Vec::new());
    for batch in b.eval() {
        for s in 0..batch.samples() {
            if batch.view_mask[s] > 0.0 {
                rows.push(batch.input[s * batch.in_dim..(s + 1) * batch.in_dim].to_vec());
                ids.push(batch.frame_ids[s / batch.views] * 10 + batch.cameras[s]);
            }
        }
    }
    (rows, ids)
}

#[test]
fn the_window_input_is_the_frames_inputs_side_by_side_in_the_centres_camera() {
    let d = dataset();
    let ups = vec![Vec3::new(0.0, -1.0, 0.0)];
    for view in [ViewNorm::None, ViewNorm::LookAtRoot] {
        let up = view.needs_up().then_some(ups.as_slice());
        let one = Normalizer::fit_turned(&d, &d.all_frames(), InputNorm::Camera, view, up).unwrap();
        let five = one.clone().with_window(W);
        assert_eq!(five.in_dim(true), W * 3 * J);
        let (single, ids) = inputs(&d, &one, up);
        let (windows, ids5) = inputs(&d, &five, up);
        assert_eq!(ids, ids5);
        let width = 3 * J;
        let frames = d.all_frames();
        let row_of = |id: usize| ids.iter().position(|&i| i == id).unwrap();
        for (k, x) in windows.iter().enumerate() {
            // the centre slot is the single-frame input, bit for bit
            assert_eq!(&x[2 * width..3 * width], single[k].as_slice(), "{view:?} view {k}");
        }
        // frame 4 of track 0 in camera 0: slots 3 and 4 hold frames 2 and 3, slots 5 gap and 6
        // beyond it are 0
        let centre = frames.iter().position(|&r| r == at(&d, 4, 0)).unwrap();
        let x = &windows[row_of(centre * 10)];
        assert!(x[3 * width..].iter().all(|&v| v == 0.0), "{view:?}: after the gap");
        for (slot, n) in [(0, 2), (1, 3)] {
            let neighbour = frames.iter().position(|&r| r == at(&d, n, 0)).unwrap();
            let own = &single[row_of(neighbour * 10)];
            let got = &x[slot * width..(slot + 1) * width];
            assert!(got[2 * J..].iter().all(|&f| f == 1.0), "every joint seen");
            if view == ViewNorm::None {
                // one camera, not turned: the neighbour's own input
                assert_eq!(got, own.as_slice(), "slot {slot}");
            } else {
                // seen by the centre's virtual camera, not by its own
                assert!(got != own.as_slice(), "slot {slot}: turned by its own camera");
                let cam = &d.sequences[0].cameras[0];
                let c = &d.get(at(&d, 4, 0)).0.views[0];
                let turned = turn_view(view, Some(ups[0]), cam, &c.joints, &c.vis, 1);
                let v = &d.get(at(&d, n, 0)).0.views[0];
                let (j, vis) = turned.see(&cam.k, &v.joints, &v.vis);
                let mut want = vec![0.0; width];
                five.to_input(&j, &vis, &cam.k, true, &mut want).unwrap();
                assert_eq!(got, want.as_slice(), "slot {slot}");
            }
        }
    }
}

#[test]
fn a_missing_neighbour_root_makes_its_slot_missing() {
    let mut d = dataset();
    let r = at(&d, 1, 0);
    d.sequences[0].frames[r.frame].views[0].vis[1] = 0.0; // frame 1's Neck in camera 0
    let norm = Normalizer::fit(&d, &d.all_frames(), InputNorm::Pixels).unwrap().with_window(W);
    let frames = d.all_frames();
    let centre = frames.iter().position(|&f| f == at(&d, 2, 0)).unwrap();
    let b = Batcher::new(&d, &frames, 1, 64, 0, &norm, false).unwrap();
    let batch = b.eval().find(|b| b.frame_ids.contains(&centre)).unwrap();
    let f = batch.frame_ids.iter().position(|&i| i == centre).unwrap();
    let s = (0..batch.views).map(|v| f * batch.views + v).find(|&s| batch.cameras[s] == 0).unwrap();
    let x = &batch.input[s * batch.in_dim..(s + 1) * batch.in_dim];
    let width = 2 * J;
    assert!(x[width..2 * width].iter().all(|&v| v == 0.0), "frame 1 without its root");
    assert!(x[..width].iter().any(|&v| v != 0.0), "frame 0 beyond it is read");
    let c = b.context();
    assert!(c.short > 0 && c.most >= 1, "{c:?}");
    assert!(c.line("views").unwrap().contains("lacked neighbours"));
}
