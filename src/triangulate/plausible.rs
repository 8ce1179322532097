//! Plausibility of a sequence's triangulated poses (module docs of [`super`], step 5): a joint
//! that makes a bone implausibly long is dropped.

use crate::data::frame::MultiViewFrame;
use crate::skeleton::{BONE_RELATIVE_MAX, BONE_SLACK_MM};

/// Fewest frames with a bone for its median length to be trusted; below, only the absolute
/// bound applies.
const MIN_FRAMES_FOR_MEDIAN: usize = 5;

/// [`drop_implausible`] for each person of a sequence's `frames` apart: bone lengths are a
/// person's own, and a child's forearm beside an adult's is not an outlier.
pub(super) fn drop_implausible_per_person(
    frames: &mut [MultiViewFrame],
    bounds: &[((usize, usize), f32)],
) -> usize {
    let mut people: std::collections::BTreeMap<u32, Vec<&mut MultiViewFrame>> =
        std::collections::BTreeMap::new();
    for f in frames.iter_mut() {
        people.entry(f.person).or_default().push(f);
    }
    people.values_mut().map(|frames| drop_implausible(frames, bounds)).sum()
}

/// Drops (weight 0) every joint that makes a bone longer than its limit: the absolute bound of
/// `bounds`, or `BONE_RELATIVE_MAX` x the bone's median length over `frames` (one person's) +
/// `BONE_SLACK_MM`.
/// Per frame, the joint with the most over-long bones goes first (ties: the lower weight, then
/// the later joint), until no bone is over its limit. Returns the number of joints dropped.
pub(super) fn drop_implausible(
    frames: &mut [&mut MultiViewFrame],
    bounds: &[((usize, usize), f32)],
) -> usize {
    let limits: Vec<f32> = bounds
        .iter()
        .map(|&((a, b), abs_max)| {
            let mut lengths: Vec<f32> = frames
                .iter()
                .filter_map(|f| f.triangulated.as_ref())
                .filter(|p| p.has(a) && p.has(b))
                .map(|p| (p.joints[a] - p.joints[b]).length())
                .collect();
            if lengths.len() < MIN_FRAMES_FOR_MEDIAN {
                return abs_max;
            }
            let mid = lengths.len() / 2;
            let median = *lengths.select_nth_unstable_by(mid, |x, y| x.total_cmp(y)).1;
            abs_max.min(BONE_RELATIVE_MAX * median + BONE_SLACK_MM)
        })
        .collect();
    let mut dropped = 0;
    for pose in frames.iter_mut().filter_map(|f| f.triangulated.as_mut()) {
        loop {
            let mut over = vec![0usize; pose.len()];
            for (&((a, b), _), &limit) in bounds.iter().zip(&limits) {
                if pose.has(a) && pose.has(b) && (pose.joints[a] - pose.joints[b]).length() > limit
                {
                    over[a] += 1;
                    over[b] += 1;
                }
            }
            let worst = (0..pose.len()).filter(|&j| over[j] > 0).max_by(|&i, &j| {
                over[i]
                    .cmp(&over[j])
                    .then(pose.weight[j].total_cmp(&pose.weight[i]))
                    .then(i.cmp(&j))
            });
            let Some(j) = worst else { break };
            pose.joints[j] = glam::Vec3::ZERO;
            pose.weight[j] = 0.0;
            dropped += 1;
        }
    }
    dropped
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::frame::Pose3d;
    use crate::skeleton::{SkeletonKind, BODY_JOINTS};
    use glam::Vec3;

    /// A COCO-18 pose whose every joint is 100 mm below its parent (bones of 100 mm).
    fn pose() -> Pose3d {
        let mut p =
            Pose3d { joints: vec![Vec3::ZERO; BODY_JOINTS], weight: vec![0.8; BODY_JOINTS] };
        for (parent, child) in crate::skeleton::COCO18_BONES {
            p.joints[child] = p.joints[parent] + Vec3::new(0.0, 100.0, 0.0);
        }
        p
    }

    fn frames(n: usize) -> Vec<MultiViewFrame> {
        (0..n)
            .map(|i| MultiViewFrame {
                frame: i as u32,
                person: 0,
                track: 0,
                views: vec![],
                truth: None,
                truth_id: None,
                triangulated: Some(pose()),
            })
            .collect()
    }

    #[test]
    fn a_nose_two_metres_away_is_dropped_and_nothing_else() {
        let bounds = SkeletonKind::Body.bone_bounds();
        let mut f = frames(10);
        f[3].triangulated.as_mut().unwrap().joints[0] += Vec3::new(2000.0, 0.0, 0.0);
        assert_eq!(drop_implausible(&mut f.iter_mut().collect::<Vec<_>>(), &bounds), 1);
        let p = f[3].triangulated.as_ref().unwrap();
        assert!(!p.has(0) && (1..BODY_JOINTS).all(|j| p.has(j)));
        assert!(f
            .iter()
            .enumerate()
            .all(|(i, fr)| i == 3
                || fr.triangulated.as_ref().unwrap().weight.iter().all(|&w| w > 0.0)));
    }

    #[test]
    fn medians_are_each_person_s_own() {
        // person 1 (7 of 20 samples) has forearms (3-4, 6-7) of 250 mm, person 0 of 100 mm:
        // pooled, the median would be 100 mm and every one of person 1's wrists would go
        let bounds = SkeletonKind::Body.bone_bounds();
        let mut f = frames(20);
        for fr in f.iter_mut().filter(|fr| fr.frame % 3 == 0) {
            fr.person = 1;
            let p = fr.triangulated.as_mut().unwrap();
            for (e, w) in [(3, 4), (6, 7)] {
                p.joints[w] = p.joints[e] + Vec3::new(0.0, 250.0, 0.0);
            }
        }
        let mut pooled = f.clone();
        assert_eq!(drop_implausible_per_person(&mut f, &bounds), 0);
        assert!(
            drop_implausible(&mut pooled.iter_mut().collect::<Vec<_>>(), &bounds) > 0,
            "the test needs the pooled median to fail"
        );
    }

    #[test]
    fn relative_bound_uses_the_sequence_median() {
        let bounds = SkeletonKind::Body.bone_bounds();
        let mut f = frames(10);
        // forearm (3, 4) of 100 mm; 250 mm is under the 400 mm absolute bound but over
        // 1.6 x 100 + 30 = 190 mm; the lower-confidence end goes
        let p = f[5].triangulated.as_mut().unwrap();
        p.joints[4] = p.joints[3] + Vec3::new(0.0, 250.0, 0.0);
        p.weight[4] = 0.3;
        assert_eq!(drop_implausible(&mut f.iter_mut().collect::<Vec<_>>(), &bounds), 1);
        assert!(!f[5].triangulated.as_ref().unwrap().has(4));
        // with too few frames for a median only the absolute bound applies: 250 mm stays
        let mut few = frames(2);
        few[0].triangulated.as_mut().unwrap().joints[4] += Vec3::new(0.0, 150.0, 0.0);
        assert_eq!(drop_implausible(&mut few.iter_mut().collect::<Vec<_>>(), &bounds), 0);
    }
}
