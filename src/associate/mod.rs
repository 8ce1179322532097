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
//!    ([`crate::data::subject::choose_among`]: re-triangulated from every supporting view and
//!    scored again); its detections are taken, and the search repeats on the detections left
//!    until no hypothesis is supported by two cameras. Real people come first: a hypothesis
//!    mixing two people (a *ghost*) is supported only where some detection happens to lie on
//!    it.
//! 2. **Assignment.** Peeling is greedy: the first person may have taken, in a view where two
//!    people overlap, the other's detection. So every camera's detections are then assigned to
//!    the people at once, one to one, by the least total re-projection error (Kuhn-Munkres,
//!    [`assign::assign_min`]; a pair at or above `agree_px` is never matched, a person or a
//!    detection may stay unmatched), each person is re-triangulated from the views it got, and
//!    this is done twice. A person left with fewer than two views is dropped. The matching is
//!    cycle-consistent by construction: each person holds at most one detection per camera and
//!    every detection belongs to at most one person.
//! 3. **Fragments.** A detection no one got that agrees with exactly the person it re-projects
//!    best onto fills the joints that person's detection in that camera lacks (OpenPose splits a
//!    person in two now and then; [`crate::data::subject::merge_fragment`]). Only unassigned
//!    detections are merged, so a person never takes joints from someone else's detection.
//!
//! Each person is then triangulated as any single person is (`mvlift::triangulate`: per-joint
//! consensus, so joints of another person's limb in one view are outvoted).

pub mod assign;
pub mod subject;
pub mod track;

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::camera::Camera;
use crate::data::openpose::PersonKeypoints;
use crate::data::subject::{choose_among, median_error, merge_fragment, refine, SubjectOptions};

pub use assign::assign_min;
pub use subject::{subject_track, SubjectScore};
pub use track::{TrackOptions, Tracker};

/// Which people a dataset keeps (`[data] people`, `--people`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum People {
    /// Everyone seen by at least two cameras, each with an id stable over the sequence.
    #[default]
    All,
    /// One subject per sequence, chosen by [`subject_track`]'s rule.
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
    /// Body joints (COCO-18) triangulated linearly from the chosen views, world mm; `None` where
    /// not triangulated. (BODY_JOINTS,)
    pub body: Vec<Option<Vec3>>,
}

impl Associated {
    /// Cameras that see this person.
    pub fn views(&self) -> usize {
        self.chosen.iter().flatten().count()
    }
}

/// What [`associate`] found in one frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Association {
    pub people: Vec<Associated>,
    /// Per person (as `people`), its views as `(camera slot, detection)` with fragments merged.
    pub views: Vec<Vec<(usize, PersonKeypoints)>>,
    /// Detections that belong to no person (seen by one camera only, or agreeing with no one).
    pub unassigned: usize,
    /// Body joints taken from split-off fragments.
    pub merged: usize,
}

/// Matches the detections `people[c]` of every camera `cameras[c]` into people (module docs).
pub fn associate(cameras: &[&Camera], people: &[Vec<PersonKeypoints>], opts: &SubjectOptions) -> Association {
    let mut free: Vec<Vec<bool>> = people.iter().map(|p| vec![true; p.len()]).collect();
    let mut found: Vec<Associated> = Vec::new();
    while found.len() < MAX_PEOPLE {
        let Some(choice) = choose_among(cameras, people, &free, opts) else { break };
        for (c, q) in choice.chosen.iter().enumerate() {
            if let Some(q) = q {
                free[c][*q] = false;
            }
        }
        found.push(Associated { chosen: choice.chosen, body: choice.body });
    }
    // alone, a person already holds every camera's best detection within the gate
    if found.len() > 1 {
        for _ in 0..2 {
            found = reassign(cameras, people, &found, opts);
        }
    }
    let mut merged = 0;
    let mut views: Vec<Vec<(usize, PersonKeypoints)>> =
        found.iter().map(|p| p.chosen.iter().enumerate().filter_map(|(c, q)| q.map(|q| (c, people[c][q].clone()))).collect()).collect();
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
                .filter_map(|(i, p)| median_error(cameras[c], &p.body, other, opts.min_joints).map(|e| (i, e)))
                .min_by(|a, b| a.1.total_cmp(&b.1));
            if let Some((i, _)) = best {
                if let Some((_, det)) = views[i].iter_mut().find(|(cc, _)| *cc == c) {
                    merged += merge_fragment(cameras[c], &found[i].body, det, other, opts);
                }
            }
        }
    }
    Association { people: found, views, unassigned, merged }
}

/// One round of step 2 (module docs): every camera's detections assigned to the people at the
/// least total re-projection error, each person re-triangulated from what it got (a joint that
/// cannot be keeps its position); people left with fewer than two views are dropped.
fn reassign(cameras: &[&Camera], people: &[Vec<PersonKeypoints>], found: &[Associated], opts: &SubjectOptions) -> Vec<Associated> {
    let mut chosen: Vec<Vec<Option<usize>>> = vec![vec![None; people.len()]; found.len()];
    for (c, dets) in people.iter().enumerate() {
        let cost: Vec<Vec<Option<f32>>> =
            found.iter().map(|p| dets.iter().map(|d| median_error(cameras[c], &p.body, d, opts.min_joints)).collect()).collect();
        for (p, q) in assign_min(&cost, dets.len(), opts.agree_px).into_iter().enumerate() {
            chosen[p][c] = q;
        }
    }
    chosen
        .into_iter()
        .zip(found)
        .filter(|(ch, _)| ch.iter().flatten().count() >= 2)
        .map(|(ch, before)| {
            // a joint the views cannot triangulate (two views of little parallax) keeps its
            // position from before, so that the person can still be scored next round
            let body = refine(cameras, people, &ch).into_iter().zip(&before.body).map(|(now, was)| now.or(*was)).collect();
            Associated { chosen: ch, body }
        })
        .collect()
}
