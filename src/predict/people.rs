//! Which people of each frame `predict` lifts: the detections matched into people across the
//! calibrated views (or each file's most confident person where there is one camera or no
//! calibration), the frames skipped and why, and the people's ids over the frames.

use glam::Vec3;

use crate::associate::hypothesis::SubjectOptions;
use crate::associate::{associate, subject_of, view_joints, People, TrackOptions, Tracker};
use crate::camera::Camera;
use crate::data::batching::normalize::{InputNorm, Normalizer};
use crate::data::formats::openpose::PersonKeypoints;

use super::input::{most_confident, Identified};
use super::output::{Counts, SkippedFrame};

/// One person of a frame to lift: its views `(camera slot, detection)` and, when the views were
/// matched across cameras, the body the association triangulated (for the tracker).
pub(super) struct ToLift {
    views: Vec<(usize, PersonKeypoints)>,
    body: Option<Vec<Option<Vec3>>>,
}

/// The people of one frame to lift; or why the frame is skipped.
enum FrameViews {
    People(Vec<ToLift>),
    NoRoot,
    NoSubject,
}

fn choose_views(
    people: Vec<Vec<PersonKeypoints>>,
    cameras: &[Camera],
    fuse: bool,
    norm: &Normalizer,
    opts: &SubjectOptions,
) -> FrameViews {
    // a visible root, and for `pose_scale` input a measurable size
    let with_root = |d: &PersonKeypoints| norm.usable(&d.joints, &d.vis);
    if !people.iter().flatten().any(with_root) {
        return FrameViews::NoRoot;
    }
    let with_people = people.iter().filter(|p| !p.is_empty()).count();
    if fuse && with_people >= 2 {
        let cams: Vec<&Camera> = cameras.iter().collect();
        let a = associate(&cams, &people, opts);
        if a.people.is_empty() {
            return FrameViews::NoSubject;
        }
        let found: Vec<ToLift> = a
            .people
            .into_iter()
            .zip(a.views)
            .map(|(p, views)| ToLift {
                views: views.into_iter().filter(|(_, d)| with_root(d)).collect(),
                body: Some(p.body),
            })
            .filter(|t| !t.views.is_empty())
            .collect();
        return if found.is_empty() { FrameViews::NoRoot } else { FrameViews::People(found) };
    }
    // One camera, or no calibration: each file's most confident person stands alone.
    let views = people
        .into_iter()
        .enumerate()
        .filter_map(|(c, mut p)| most_confident(&p, with_root).map(|i| (c, p.swap_remove(i))))
        .collect();
    FrameViews::People(vec![ToLift { views, body: None }])
}

/// Gives the people of every frame their ids (frames in order): the tracker's where the views
/// were matched across cameras, else 0; with [`People::One`] only the subject is kept, as 0.
/// Beside each person, the tracker's id of its track (kept with `People::One`, which a window
/// model reads its neighbours along), `None` for a person no tracker followed.
pub(super) fn identify(
    frames: Vec<(u32, Vec<ToLift>)>,
    people: People,
    opts: &TrackOptions,
) -> (Vec<Identified>, Vec<Option<u32>>) {
    let mut tracker = Tracker::new(opts.clone());
    let mut out = Vec::new();
    let mut tracks = Vec::new();
    for (n, found) in frames {
        let bodies: Vec<Vec<Option<Vec3>>> = found.iter().filter_map(|t| t.body.clone()).collect();
        let tracked = bodies.len() == found.len();
        let mut ids = if tracked { tracker.step(n, &bodies) } else { vec![0; found.len()] };
        let mut people: Vec<(u32, Vec<(usize, PersonKeypoints)>)> =
            ids.drain(..).zip(found).map(|(id, t)| (id, t.views)).collect();
        people.sort_by_key(|p| p.0);
        tracks.extend(people.iter().map(|(id, _)| tracked.then_some(*id)));
        out.extend(people.into_iter().map(|(id, v)| (n, id, v)));
    }
    if people == People::One {
        let score = |v: &[(usize, PersonKeypoints)]| {
            v.iter().map(|(_, d)| view_joints(&d.vis)).sum::<usize>()
        };
        if let Some(subject) = subject_of(out.iter().map(|(n, id, v)| (*id, *n, score(v)))) {
            let keep: Vec<bool> = out.iter().map(|(_, id, _)| subject.has(*id)).collect();
            let mut k = keep.iter();
            out.retain(|_| *k.next().expect("one flag per person"));
            let mut k = keep.iter();
            tracks.retain(|_| *k.next().expect("one flag per person"));
            out.iter_mut().for_each(|p| p.1 = 0);
        }
    }
    (out, tracks)
}

/// The people to lift in every frame ([`choose_views`]), and the frames skipped with why (counted).
pub(super) fn choose_frames(
    numbers: &[u32],
    people: Vec<Vec<Vec<PersonKeypoints>>>,
    cameras: &[Camera],
    fuse: bool,
    norm: &Normalizer,
    opts: &SubjectOptions,
    counts: &mut Counts,
) -> (Vec<(u32, Vec<ToLift>)>, Vec<SkippedFrame>) {
    let no_root_reason = match norm.input {
        InputNorm::PoseScale => "no view has the subject's root (Neck) visible and a measurable pose size (two other joints)",
        _ => "no view has the subject's root (Neck) visible",
    };
    let mut skipped = Vec::new();
    let mut found: Vec<(u32, Vec<ToLift>)> = Vec::new();
    for (&n, frame_people) in numbers.iter().zip(people) {
        match choose_views(frame_people, cameras, fuse, norm, opts) {
            FrameViews::People(p) => found.push((n, p)),
            FrameViews::NoRoot => {
                counts.skipped_no_root += 1;
                skipped.push(SkippedFrame { frame: n, reason: no_root_reason.into() });
            }
            FrameViews::NoSubject => {
                counts.skipped_no_subject += 1;
                skipped.push(SkippedFrame {
                    frame: n,
                    reason: "no one agreed on by two calibrated views".into(),
                });
            }
        }
    }
    (found, skipped)
}
