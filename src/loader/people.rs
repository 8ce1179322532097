//! The loader's people: from one frame's detections to its multi-view samples, one per person
//! ([`frame_people`], by [`crate::associate::associate`]), each matched to a 3D truth body
//! ([`match_truth`]), and from a sequence's samples to people with ids stable over its frames
//! ([`track_people`]: [`crate::associate::track`]; with `people = "one"` only the subject is
//! kept, [`crate::associate::subject`]).

use glam::Vec3;

use crate::associate::hypothesis::SubjectOptions;
use crate::associate::{assign_min, associate, subject_track, People, TrackOptions, Tracker};
use crate::camera::Camera;
use crate::data::formats::openpose::PersonKeypoints;
use crate::data::formats::panoptic::truth3d::Body3d;
use crate::data::frame::{MultiViewFrame, View};
use crate::skeleton::BODY_JOINTS;

/// A 3D truth body farther than this (median joint distance, mm) from a person is someone
/// else, not that person's truth.
pub const TRUTH_MATCH_MM: f32 = 500.0;

/// One person of a frame before tracking: the sample (person id 0 for now) and the body the
/// association triangulated, which the tracker follows.
pub struct Found {
    pub frame: MultiViewFrame,
    /// Body joints, world mm (BODY_JOINTS).
    pub body: Vec<Option<Vec3>>,
    /// Per camera slot, the index of the person's detection in that camera's file (after the
    /// people without a body joint are left out), as [`crate::associate::Associated::chosen`].
    pub chosen: Vec<Option<usize>>,
    pub truth_file: TruthFile,
}

/// What the frame's 3D truth file held, for the load report.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TruthFile {
    /// The dataset has no 3D truth (or it was not asked for).
    NotRead,
    /// The sequence has truth, but not for this frame.
    Missing,
    /// The file's number of bodies.
    Bodies(usize),
}

/// The people of frame `n` seen by at least `min_views` cameras, and the detections that went
/// to no one and the joints merged from fragments.
pub fn frame_people(
    n: u32,
    cameras: &[&Camera],
    people: &[Vec<PersonKeypoints>],
    min_views: usize,
    opts: &SubjectOptions,
) -> (Vec<Found>, usize, usize) {
    let a = associate(cameras, people, opts);
    let found = a
        .people
        .into_iter()
        .zip(a.views)
        .filter(|(_, views)| views.len() >= min_views.max(2))
        .map(|(p, views)| {
            let views = views
                .into_iter()
                .map(|(c, d)| View { camera: c, joints: d.joints, vis: d.vis })
                .collect();
            let frame = MultiViewFrame {
                frame: n,
                person: 0,
                track: 0,
                views,
                truth: None,
                truth_id: None,
                triangulated: None,
            };
            Found { frame, body: p.body, chosen: p.chosen, truth_file: TruthFile::NotRead }
        })
        .collect();
    (found, a.unassigned, a.merged)
}

/// Median distance over the body joints both have, mm.
fn median_distance(body: &Body3d, person: &[Option<Vec3>]) -> Option<f32> {
    let mut d: Vec<f32> = (0..BODY_JOINTS)
        .filter(|&j| body.pose.has(j))
        .filter_map(|j| person[j].map(|s| (s - body.pose.joints[j]).length()))
        .collect();
    if d.is_empty() {
        return None;
    }
    d.sort_by(f32::total_cmp);
    Some(d[d.len() / 2])
}

/// Which truth body each person is: one to one, at the least total median joint distance, no
/// pair farther than [`TRUTH_MATCH_MM`] (Kuhn-Munkres). Returns per person the body's index.
pub fn match_truth(bodies: &[Body3d], people: &[&[Option<Vec3>]]) -> Vec<Option<usize>> {
    let cost: Vec<Vec<Option<f32>>> =
        people.iter().map(|p| bodies.iter().map(|b| median_distance(b, p)).collect()).collect();
    assign_min(&cost, bodies.len(), TRUTH_MATCH_MM)
}

/// The tracker's id of every person of every frame (frames in increasing number), and how many
/// ids it handed out.
pub fn track_ids(frames: &[Vec<Found>], opts: &TrackOptions) -> (Vec<Vec<u32>>, u32) {
    let mut tracker = Tracker::new(opts.clone());
    let ids = frames
        .iter()
        .map(|found| match found.first() {
            None => Vec::new(),
            Some(first) => tracker
                .step(first.frame.frame, &found.iter().map(|f| f.body.clone()).collect::<Vec<_>>()),
        })
        .collect();
    (ids, tracker.ids())
}

/// What [`track_people`] did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Tracked {
    /// Ids handed out (people over the sequence, a person who came back counted again).
    pub people: usize,
    /// With `people = "one"`: samples of everyone but the subject, dropped.
    pub others_dropped: usize,
}

/// Gives each sample its person id (frames in increasing number, each frame's people in any
/// order), then orders them by `(frame, person)`. With [`People::One`] only the subject is kept
/// (every track of theirs: [`crate::associate::subject`]), as person 0, each sample keeping its
/// track's id in `track`. Each sample comes back with what its frame's truth file held.
pub fn track_people(
    frames: Vec<Vec<Found>>,
    people: People,
    opts: &TrackOptions,
) -> (Vec<(MultiViewFrame, TruthFile)>, Tracked) {
    let (ids, handed_out) = track_ids(&frames, opts);
    let mut out = Vec::with_capacity(frames.len());
    for (found, ids) in frames.into_iter().zip(ids) {
        let mut samples: Vec<_> = found
            .into_iter()
            .zip(ids)
            .map(|(f, id)| (MultiViewFrame { person: id, track: id, ..f.frame }, f.truth_file))
            .collect();
        samples.sort_by_key(|(f, _)| f.person);
        out.extend(samples);
    }
    let mut tracked = Tracked { people: handed_out as usize, others_dropped: 0 };
    if people == People::One {
        let Some(subject) = subject_track(out.iter().map(|(f, _)| f)) else {
            return (out, tracked);
        };
        let before = out.len();
        out.retain(|(f, _)| subject.has(f.person));
        tracked.others_dropped = before - out.len();
        tracked.people = 1;
        out.iter_mut().for_each(|(f, _)| f.person = 0);
    }
    (out, tracked)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec2;

    /// One person in frame `n` with every body joint at `x` mm (a 300 mm gate: a jump of 2 m is a
    /// new track), seen by one camera.
    fn found(n: u32, x: f32) -> Found {
        let view =
            View { camera: 0, joints: vec![Vec2::ZERO; BODY_JOINTS], vis: vec![0.9; BODY_JOINTS] };
        let frame = MultiViewFrame {
            frame: n,
            person: 0,
            track: 0,
            views: vec![view],
            truth: None,
            truth_id: None,
            triangulated: None,
        };
        let body = (0..BODY_JOINTS).map(|j| Some(Vec3::new(x, 100.0 * j as f32, 0.0))).collect();
        Found { frame, body, chosen: vec![Some(0)], truth_file: TruthFile::NotRead }
    }

    #[test]
    fn the_subject_is_person_0_on_every_track_and_keeps_its_tracks_apart() {
        // frames 0-2 at one place, 3-5 two metres away: a cut, the subject's second track
        let frames = || -> Vec<Vec<Found>> {
            (0..6).map(|n| vec![found(n, if n < 3 { 0.0 } else { 2000.0 })]).collect()
        };
        let (all, _) = track_people(frames(), People::All, &TrackOptions::default());
        let ids: Vec<(u32, u32)> = all.iter().map(|(f, _)| (f.person, f.track)).collect();
        assert_eq!(ids, [(0, 0), (0, 0), (0, 0), (1, 1), (1, 1), (1, 1)]);
        let (one, tracked) = track_people(frames(), People::One, &TrackOptions::default());
        let ids: Vec<(u32, u32)> = one.iter().map(|(f, _)| (f.person, f.track)).collect();
        assert_eq!(ids, [(0, 0), (0, 0), (0, 0), (0, 1), (0, 1), (0, 1)]);
        assert_eq!(tracked.people, 1);
    }
}
