//! `people = "one"`: which of a sequence's people is *the* subject.
//!
//! A track's *score* is the number of its body joints (COCO-18) detected inside the images,
//! summed over its views and frames. The rule: **the subject is the set of tracks, no two of
//! them in the same frames, with the highest total score**, i.e. the person whose body joints
//! were seen inside the images most often over the sequence, where that person may have several
//! tracks because they left and came back, or jumped (a cut in the footage, or a failed
//! association in between: [`super::track`] gives such a person a new id).
//!
//! Two tracks are "in the same frames" when the spans from their first to their last frame
//! overlap; the best set is found exactly (weighted interval scheduling: tracks in order of
//! their last frame, each either left out or added to the best set of the tracks that ended
//! before it began). When every track spans the whole sequence this is the track with the highest
//! score. Ties go to the set found first in that order (for two equal tracks in the same
//! frames, the lower id).
//!
//! It counts cameras and joints, never confidences: an intruder who is detected confidently but
//! stands partly outside one camera's image, or is seen by fewer cameras, or for fewer frames,
//! scores lower than the subject the capture was set up for, however sure the detector is of
//! them; to win frames the subject is in, an intruder's track has to outscore every track of the
//! subject's that it overlaps, together. What the rule cannot tell: someone who is there only
//! while the subject is not (they share no frames with the subject) joins the subject's set. A
//! keypoint outside the image or clamped to its edge is missing by the time it gets here (the
//! loader drops them), so it does not count.

use std::collections::BTreeMap;

use crate::data::frame::MultiViewFrame;
use crate::skeleton::BODY_JOINTS;

/// One track under the rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TrackScore {
    pub person: u32,
    /// Body joints seen inside the images, summed over views and frames.
    pub joints: usize,
    /// Frames the track is in.
    pub frames: usize,
    /// Its first and last frame number.
    pub first: u32,
    pub last: u32,
}

/// The subject: the tracks chosen by the rule (module docs).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Subject {
    /// Their ids, ascending.
    pub persons: Vec<u32>,
    /// Body joints seen inside the images, summed over the tracks.
    pub joints: usize,
    /// Frames the subject is in.
    pub frames: usize,
}

impl Subject {
    pub fn has(&self, person: u32) -> bool {
        self.persons.binary_search(&person).is_ok()
    }
}

/// The body joints of one view that count: those detected (inside the image).
pub fn view_joints(vis: &[f32]) -> usize {
    vis.iter().take(BODY_JOINTS).filter(|&&w| w > 0.0).count()
}

/// Every track's score over the samples `(person, frame number, body joints seen over its
/// views)` of one sequence, by id.
pub fn scores(samples: impl IntoIterator<Item = (u32, u32, usize)>) -> Vec<TrackScore> {
    let mut by: BTreeMap<u32, TrackScore> = BTreeMap::new();
    for (person, frame, joints) in samples {
        let s = by.entry(person).or_insert(TrackScore {
            person,
            joints: 0,
            frames: 0,
            first: frame,
            last: frame,
        });
        s.frames += 1;
        s.joints += joints;
        s.first = s.first.min(frame);
        s.last = s.last.max(frame);
    }
    by.into_values().collect()
}

/// The subject among the samples `(person, frame number, body joints seen)` of one sequence
/// (module docs); `None` when there is no one.
pub fn subject_of(samples: impl IntoIterator<Item = (u32, u32, usize)>) -> Option<Subject> {
    let mut tracks = scores(samples);
    if tracks.is_empty() {
        return None;
    }
    tracks.sort_by_key(|t| (t.last, t.person));
    // best[i]: the highest total of the first i tracks; before[i]: how many tracks ended before
    // track i began (the tracks are in order of their last frame)
    let before: Vec<usize> =
        tracks.iter().map(|t| tracks.partition_point(|u| u.last < t.first)).collect();
    let mut best = vec![0usize; tracks.len() + 1];
    let mut take = vec![false; tracks.len()];
    for (i, t) in tracks.iter().enumerate() {
        let with = t.joints + best[before[i]];
        take[i] = with > best[i];
        best[i + 1] = best[i].max(with);
    }
    let mut chosen = Vec::new();
    let mut i = tracks.len();
    while i > 0 {
        if take[i - 1] {
            chosen.push(tracks[i - 1]);
            i = before[i - 1];
        } else {
            i -= 1;
        }
    }
    if chosen.is_empty() {
        // nobody has a joint inside an image: the track seen first
        chosen.push(*tracks.iter().min_by_key(|t| (t.first, t.person)).expect("not empty"));
    }
    let mut persons: Vec<u32> = chosen.iter().map(|t| t.person).collect();
    persons.sort_unstable();
    Some(Subject {
        persons,
        joints: chosen.iter().map(|t| t.joints).sum(),
        frames: chosen.iter().map(|t| t.frames).sum(),
    })
}

/// The subject among a sequence's `frames` (module docs); `None` when there is no one.
pub fn subject_track<'a>(frames: impl IntoIterator<Item = &'a MultiViewFrame>) -> Option<Subject> {
    subject_of(
        frames
            .into_iter()
            .map(|f| (f.person, f.frame, f.views.iter().map(|v| view_joints(&v.vis)).sum())),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::frame::View;
    use glam::Vec2;

    fn frame(n: u32, person: u32, views: &[usize]) -> MultiViewFrame {
        let views = views
            .iter()
            .enumerate()
            .map(|(c, &seen)| {
                let vis: Vec<f32> =
                    (0..BODY_JOINTS).map(|j| if j < seen { 0.9 } else { 0.0 }).collect();
                View { camera: c, joints: vec![Vec2::ZERO; BODY_JOINTS], vis }
            })
            .collect();
        MultiViewFrame {
            frame: n,
            person,
            track: person,
            views,
            truth: None,
            truth_id: None,
            triangulated: None,
        }
    }

    #[test]
    fn joints_inside_the_images_decide_not_confidence() {
        // person 1 is as confident, in all four cameras, but half outside the fourth image
        let mut frames = Vec::new();
        for n in 0..10 {
            frames.push(frame(n, 1, &[18, 18, 18, 9]));
            frames.push(frame(n, 0, &[18, 18, 18, 18]));
        }
        for v in &mut frames.iter_mut().filter(|f| f.person == 1).flat_map(|f| f.views.iter_mut()) {
            v.vis.iter_mut().filter(|w| **w > 0.0).for_each(|w| *w = 1.0);
        }
        let s = subject_track(&frames).unwrap();
        assert_eq!((s.persons.as_slice(), s.joints, s.frames), ([0].as_slice(), 10 * 72, 10));
        // equal scores in the same frames: the lower id
        let tie = [frame(0, 3, &[18, 18]), frame(0, 2, &[18, 18])];
        assert_eq!(subject_track(&tie).unwrap().persons, [2]);
        assert!(subject_track(&[]).is_none());
    }

    #[test]
    fn a_subject_who_left_and_came_back_is_one_subject() {
        // the subject as tracks 0 (frames 0-9), 2 (20-29) and 3 (30-39, after a cut); a
        // bystander (1) seen less well over frames 5-34, more than any one of the subject's
        // tracks but less than those it overlaps together
        let mut frames = Vec::new();
        for n in 0..40 {
            let id = match n {
                0..=9 => Some(0),
                20..=29 => Some(2),
                30.. => Some(3),
                _ => None,
            };
            if let Some(id) = id {
                frames.push(frame(n, id, &[18, 18, 18, 18]));
            }
            if (5..=34).contains(&n) {
                frames.push(frame(n, 1, &[18, 18, 9, 0]));
            }
        }
        let s = subject_track(&frames).unwrap();
        assert_eq!((s.persons.as_slice(), s.joints, s.frames), ([0, 2, 3].as_slice(), 30 * 72, 30));
        assert!(s.has(2) && !s.has(1));
        // a bystander seen by a fifth camera, better than the subject's three tracks together,
        // wins their frames
        let mut better = frames.clone();
        better.retain(|f| f.person != 1);
        better.extend((5..=34).map(|n| frame(n, 1, &[18, 18, 18, 18, 18])));
        assert_eq!(subject_track(&better).unwrap().persons, [1]);
    }

    #[test]
    fn nobody_seen_is_still_someone() {
        let s = subject_track(&[frame(4, 5, &[0, 0]), frame(2, 6, &[0])]).unwrap();
        assert_eq!((s.persons.as_slice(), s.joints), ([6].as_slice(), 0));
    }
}
