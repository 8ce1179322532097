//! Everyone in the scene: the people of one frame matched across calibrated views
//! ([`associate`]), followed over the frames of a sequence ([`track`]), and, when a single
//! subject is wanted, chosen by a rule a confident intruder cannot win ([`subject`]).
//!
//! # Association across views
//!
//! The detections of a frame come in any order per camera. Two detections of the same person
//! in two views agree geometrically (their joints' rays meet, the epipolar constraint that
//! MVPose, Dong et al. CVPR 2019, and pose2sim's multi-person association score as line-to-line
//! distances); detections of two people do not, except by accident along one epipolar plane,
//! which a third view breaks. mvlift scores agreement in the images rather than between rays:
//!
//! 1. **Peeling.** A *hypothesis* is a 3D body triangulated from one detection in one camera
//!    and one in another; a camera *supports* it when one of its free detections re-projects
//!    within `agree_px` of it (median over the body joints both have). The hypothesis with the
//!    most support (ties: the smaller total error) is one person
//!    ([`crate::associate::hypothesis::choose_among`]: re-triangulated from every supporting view and
//!    scored again); its detections are taken, and the search repeats on the detections left
//!    until no hypothesis is supported by two cameras. Real people come first: a hypothesis
//!    mixing two people (a *ghost*) is supported only where some detection happens to lie on
//!    it.
//! 2. **Assignment.** Peeling is greedy: the first person may have taken, in a view where two
//!    people overlap, the other's detection. So every camera's detections are then assigned to
//!    the people at once, one to one, by the least total re-projection error (Kuhn-Munkres,
//!    [`assign::assign_min`]; a detection's error is taken at the first tercile of its joints,
//!    `assign_quantile`, so that a view of someone half hidden behind another person, whose
//!    hidden joints the detector put on the person in front, still fits its own; a pair at or
//!    above `agree_px` is never matched, a person or a detection may stay unmatched), each
//!    person is re-triangulated from the views it got, and this is done twice. A detection that agrees only with its left and right exchanged
//!    (OpenPose's front/back confusion) is taken flipped ([`flip`]). A person left with fewer than two views is dropped, and so is one seen
//!    by fewer than `min_seen` (a third) of the cameras in whose image their body lies: two
//!    detections of two different figures in two views can always be read as one body somewhere,
//!    and the other cameras, which would see that body, say it is no one. The matching is
//!    cycle-consistent by construction: each person holds at most one detection per camera and
//!    every detection belongs to at most one person.
//! 3. **Fragments.** A detection no one got that agrees with exactly the person it re-projects
//!    best onto fills the joints that person's detection in that camera lacks (OpenPose splits a
//!    person in two now and then; [`crate::associate::hypothesis::merge_fragment`]). Only unassigned
//!    detections are merged, so a person never takes joints from someone else's detection.
//!
//! Each person is then triangulated as any single person is (`mvlift::triangulate`: per-joint
//! consensus, so joints of another person's limb in one view are outvoted).

pub mod assign;
pub mod flip;
pub mod hypothesis;
pub mod subject;
pub mod track;

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::associate::hypothesis::{
    choose_among, median_error, merge_fragment, refine_views, SubjectOptions,
};
use crate::camera::Camera;
use crate::data::formats::openpose::PersonKeypoints;

pub use assign::assign_min;
pub use subject::{subject_of, subject_track, view_joints, Subject, TrackScore};
pub use track::{TrackOptions, Tracker};

/// Which people a dataset keeps (`[data] people`, `--people`).
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize, clap::ValueEnum,
)]
#[serde(rename_all = "lowercase")]
pub enum People {
    /// Everyone seen by at least two cameras, each with an id stable over the sequence.
    #[default]
    All,
    /// One subject per sequence (one or more tracks of theirs), chosen by [`subject_track`]'s rule.
    One,
}

impl People {
    pub fn as_str(self) -> &'static str {
        match self {
            People::All => "all",
            People::One => "one",
        }
    }
}

/// Most people one frame may hold: a bound on the peeling, far above any real capture's.
pub const MAX_PEOPLE: usize = 64;

/// One person of a frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Associated {
    /// Per camera slot, the index of this person's detection (`None`: not seen there). (C,)
    pub chosen: Vec<Option<usize>>,
    /// Per camera slot, whether the detection is taken with left and right exchanged
    /// ([`flip`]). (C,)
    pub flipped: Vec<bool>,
    /// Body joints (COCO-18) triangulated linearly from the chosen views, world mm; `None` where
    /// not triangulated. (BODY_JOINTS,)
    pub body: Vec<Option<Vec3>>,
}

impl Associated {
    /// Cameras that see this person.
    pub fn views(&self) -> usize {
        self.chosen.iter().flatten().count()
    }

    /// This person's views as `(camera slot, detection)`, flipped where they are.
    pub fn detections(&self, people: &[Vec<PersonKeypoints>]) -> Vec<(usize, PersonKeypoints)> {
        self.chosen
            .iter()
            .zip(&self.flipped)
            .enumerate()
            .filter_map(|(c, (q, &f))| {
                q.map(|q| (c, if f { flip::flipped(&people[c][q]) } else { people[c][q].clone() }))
            })
            .collect()
    }
}

/// What [`associate`] found in one frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Association {
    pub people: Vec<Associated>,
    /// Per person (as `people`), its views as `(camera slot, detection)`, flipped where they are
    /// and with fragments merged.
    pub views: Vec<Vec<(usize, PersonKeypoints)>>,
    /// Detections that belong to no person (seen by one camera only, or agreeing with no one).
    pub unassigned: usize,
    /// Views taken with left and right exchanged.
    pub flipped: usize,
    /// Body joints taken from split-off fragments.
    pub merged: usize,
}

/// Matches the detections `people[c]` of every camera `cameras[c]` into people (module docs).
pub fn associate(
    cameras: &[&Camera],
    people: &[Vec<PersonKeypoints>],
    opts: &SubjectOptions,
) -> Association {
    let mut free: Vec<Vec<bool>> = people.iter().map(|p| vec![true; p.len()]).collect();
    let mut found: Vec<Associated> = Vec::new();
    while found.len() < MAX_PEOPLE {
        let Some(choice) = choose_among(cameras, people, &free, opts) else { break };
        for (c, q) in choice.chosen.iter().enumerate() {
            if let Some(q) = q {
                free[c][*q] = false;
            }
        }
        found.push(Associated {
            flipped: vec![false; people.len()],
            chosen: choice.chosen,
            body: choice.body,
        });
    }
    // twice, also for one person: peeling may settle on a body bent towards a view labelled
    // left for right, which the first re-triangulation (by consensus) straightens, and only then
    // does that view fit flipped rather than as it is
    for _ in 0..2 {
        found = reassign(cameras, people, &found, opts);
    }
    found.retain(|p| p.views() as f32 >= opts.min_seen * in_view(cameras, &p.body) as f32);
    let mut merged = 0;
    let mut views: Vec<Vec<(usize, PersonKeypoints)>> =
        found.iter().map(|p| p.detections(people)).collect();
    let mut unassigned = 0;
    for c in 0..people.len() {
        for (q, other) in people[c].iter().enumerate() {
            if found.iter().any(|p| p.chosen[c] == Some(q)) {
                continue;
            }
            unassigned += 1;
            // the one person this detection re-projects best onto, among those seen here
            let best = found
                .iter()
                .enumerate()
                .filter(|(_, p)| p.chosen[c].is_some())
                .filter_map(|(i, p)| {
                    median_error(cameras[c], &p.body, other, opts.min_joints).map(|e| (i, e))
                })
                .min_by(|a, b| a.1.total_cmp(&b.1));
            if let Some((i, _)) = best {
                if let Some((_, det)) = views[i].iter_mut().find(|(cc, _)| *cc == c) {
                    merged += merge_fragment(cameras[c], &found[i].body, det, other, opts);
                }
            }
        }
    }
    let flipped = found.iter().map(|p| p.flipped.iter().filter(|&&f| f).count()).sum();
    Association { people: found, views, unassigned, flipped, merged }
}

/// The cameras in whose image `body` lies: half of its joints or more in front of the camera and
/// inside the image (undistorted pixels against the image size).
fn in_view(cameras: &[&Camera], body: &[Option<Vec3>]) -> usize {
    let joints = body.iter().flatten().count();
    cameras
        .iter()
        .filter(|cam| {
            let [w, h] = cam.resolution;
            let inside = body
                .iter()
                .flatten()
                .filter_map(|&x| cam.project_pinhole(x))
                .filter(|p| p.x >= 0.0 && p.y >= 0.0 && p.x < w as f32 && p.y < h as f32)
                .count();
            2 * inside >= joints.max(1)
        })
        .count()
}

/// One round of step 2 (module docs): every camera's detections assigned to the people at the
/// least total re-projection error (a detection fitting only flipped is taken flipped,
/// [`flip::fit`]), each person re-triangulated from what it got (a joint that cannot be keeps
/// its position); people left with fewer than two views are dropped.
fn reassign(
    cameras: &[&Camera],
    people: &[Vec<PersonKeypoints>],
    found: &[Associated],
    opts: &SubjectOptions,
) -> Vec<Associated> {
    let mut next: Vec<Associated> = found
        .iter()
        .map(|p| Associated {
            chosen: vec![None; people.len()],
            flipped: vec![false; people.len()],
            body: p.body.clone(),
        })
        .collect();
    for (c, dets) in people.iter().enumerate() {
        let fits: Vec<Vec<Option<(f32, bool)>>> = found
            .iter()
            .map(|p| dets.iter().map(|d| flip::fit(cameras[c], &p.body, d, opts)).collect())
            .collect();
        let cost: Vec<Vec<Option<f32>>> =
            fits.iter().map(|row| row.iter().map(|f| f.map(|f| f.0)).collect()).collect();
        for (p, q) in assign_min(&cost, dets.len(), opts.agree_px).into_iter().enumerate() {
            next[p].chosen[c] = q;
            next[p].flipped[c] = q.is_some_and(|q| fits[p][q].is_some_and(|f| f.1));
        }
    }
    next.retain(|p| p.views() >= 2);
    for p in &mut next {
        // a joint the views cannot triangulate (two views of little parallax) keeps its
        // position from before, so that the person can still be scored next round
        let views = p.detections(people);
        let refs: Vec<(usize, &PersonKeypoints)> = views.iter().map(|(c, d)| (*c, d)).collect();
        let body = refine_views(cameras, &refs);
        for (was, now) in p.body.iter_mut().zip(body) {
            if now.is_some() {
                *was = now;
            }
        }
    }
    next
}
