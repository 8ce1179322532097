//! `people = "one"`: which of a sequence's people is *the* subject.
//!
//! The rule: **the person whose body joints were seen inside the images most often over the
//! sequence**, i.e. the track with the largest
//!
//! `score = sum over its frames, sum over its views, of the body joints (COCO-18) detected inside the image`
//!
//! (ties: the lower id, the one seen first). It counts cameras and joints, never confidences:
//! an intruder who is detected confidently but stands partly outside one camera's image, or is
//! seen by fewer cameras, or for fewer frames, scores lower than the subject the capture was set
//! up for, however sure the detector is of them. A keypoint outside the image or clamped to its
//! edge is missing by the time it gets here (the loader drops them), so it does not count.

use std::collections::BTreeMap;

use crate::data::frame::MultiViewFrame;
use crate::skeleton::BODY_JOINTS;

/// One person's score under the rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SubjectScore {
    pub person: u32,
    /// Body joints seen inside the images, summed over views and frames.
    pub joints: usize,
    /// Frames the person is in.
    pub frames: usize,
}

/// The body joints of one view that count: those detected (inside the image).
pub fn view_joints(vis: &[f32]) -> usize {
    vis.iter().take(BODY_JOINTS).filter(|&&w| w > 0.0).count()
}

/// Every person's score over the samples `(person, body joints seen over its views)` of one
/// sequence, by id.
pub fn scores(samples: impl IntoIterator<Item = (u32, usize)>) -> Vec<SubjectScore> {
    let mut by: BTreeMap<u32, SubjectScore> = BTreeMap::new();
    for (person, joints) in samples {
        let s = by.entry(person).or_insert(SubjectScore { person, joints: 0, frames: 0 });
        s.frames += 1;
        s.joints += joints;
    }
    by.into_values().collect()
}

/// The subject among the samples `(person, body joints seen)` (module docs); `None` when there
/// is no one.
pub fn subject_of(samples: impl IntoIterator<Item = (u32, usize)>) -> Option<SubjectScore> {
    // max_by keeps the last of equal elements: compare ids reversed so the lower id wins ties
    scores(samples).into_iter().max_by(|a, b| a.joints.cmp(&b.joints).then(b.person.cmp(&a.person)))
}

/// The subject among a sequence's `frames` (module docs); `None` when there is no one.
pub fn subject_track<'a>(
    frames: impl IntoIterator<Item = &'a MultiViewFrame>,
) -> Option<SubjectScore> {
    subject_of(
        frames.into_iter().map(|f| (f.person, f.views.iter().map(|v| view_joints(&v.vis)).sum())),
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
        MultiViewFrame { frame: n, person, views, truth: None, truth_id: None, triangulated: None }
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
        assert_eq!((s.person, s.joints, s.frames), (0, 10 * 72, 10));
        // equal scores: the lower id
        let tie = [frame(0, 3, &[18, 18]), frame(0, 2, &[18, 18])];
        assert_eq!(subject_track(&tie).unwrap().person, 2);
        assert!(subject_track(&[]).is_none());
    }
}
