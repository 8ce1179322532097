//! Choosing the subject when a camera's OpenPose file holds several people.
//!
//! Detections of the same person agree geometrically across calibrated views; detections of two
//! people do not. For one frame, a **hypothesis** is a 3D body triangulated (linearly, body joints
//! only) from one person in one camera and one person in another. Each camera then *supports*
//! the hypothesis if one of its people re-projects within `agree_px` of it (median over the
//! joints both have). The hypothesis with the most supporting cameras wins (ties: the smaller
//! total error), and each supporting camera contributes the person that agreed with it; a camera
//! with no agreeing person is left out of the frame (counted), so two people are never mixed.
//!
//! Hypotheses are drawn from a few *anchor* cameras (those with the fewest people first) paired
//! with every other camera, and the search stops as soon as one hypothesis is supported by every
//! camera, so the common single-person case costs one hypothesis.

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::camera::Camera;
use crate::data::openpose::Detection;
use crate::triangulate::{triangulate_joint_with, TriangulateOptions};

/// Settings of the subject choice.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SubjectOptions {
    /// A camera's person agrees with a hypothesis when its median re-projection error is below
    /// this, px. Two people half a metre apart at 3 m are ~250 px apart with f ~ 1500 px, while
    /// the same person re-projects within a few tens of px under real detector noise.
    pub agree_px: f32,
    /// Fewest body joints two detections must share to form or test a hypothesis.
    pub min_joints: usize,
    /// How many anchor cameras hypotheses are drawn from.
    pub anchors: usize,
}

impl Default for SubjectOptions {
    fn default() -> Self {
        SubjectOptions { agree_px: 80.0, min_joints: 4, anchors: 4 }
    }
}

/// The outcome for one frame.
#[derive(Debug, Clone, Default)]
pub struct Choice {
    /// For each input camera slot, the chosen person's index, or `None` (no agreeing person).
    pub chosen: Vec<Option<usize>>,
    /// The winning hypothesis, body joints in world mm (`None` where not triangulated), (18).
    pub body: Vec<Option<Vec3>>,
    /// Cameras that had people but none agreeing with the subject.
    pub rejected: usize,
}

/// Chooses the subject among `people[c]` (the detections of camera `cameras[c]`). Returns
/// `None` when no hypothesis is supported by two cameras.
pub fn choose_subject(cameras: &[&Camera], people: &[Vec<Detection>], opts: &SubjectOptions) -> Option<Choice> {
    let with_people: Vec<usize> = (0..people.len()).filter(|&c| !people[c].is_empty()).collect();
    if with_people.len() < 2 {
        return None;
    }
    let mut order = with_people.clone();
    order.sort_by_key(|&c| (people[c].len(), c));
    let tri_opts = TriangulateOptions { max_iters: 0, ..TriangulateOptions::default() };

    struct Best {
        support: usize,
        err: f32,
        chosen: Vec<Option<usize>>,
        body: Vec<Option<Vec3>>,
    }
    let mut best: Option<Best> = None;
    'search: for &a in order.iter().take(opts.anchors) {
        for &b in &order {
            if b == a {
                continue;
            }
            for pa in &people[a] {
                for pb in &people[b] {
                    let Some(body) = hypothesis(cameras[a], pa, cameras[b], pb, opts.min_joints, &tri_opts) else { continue };
                    let mut support = 0;
                    let mut err = 0.0;
                    let mut chosen = vec![None; people.len()];
                    for &c in &with_people {
                        let scored = people[c]
                            .iter()
                            .enumerate()
                            .filter_map(|(q, d)| median_error(cameras[c], &body, d, opts.min_joints).map(|e| (q, e)))
                            .min_by(|x, y| x.1.total_cmp(&y.1));
                        match scored {
                            Some((q, e)) if e < opts.agree_px => {
                                support += 1;
                                err += e;
                                chosen[c] = Some(q);
                            }
                            _ => err += opts.agree_px,
                        }
                    }
                    let better = match &best {
                        None => true,
                        Some(bst) => support > bst.support || (support == bst.support && err < bst.err),
                    };
                    if better {
                        best = Some(Best { support, err, chosen, body });
                        if support == with_people.len() {
                            break 'search;
                        }
                    }
                }
            }
        }
    }
    let best = best?;
    if best.support < 2 {
        return None;
    }
    Some(Choice { rejected: with_people.len() - best.support, chosen: best.chosen, body: best.body })
}

/// Body joints (COCO-18) triangulated linearly from two detections; `None` if they share fewer
/// than `min_joints` body joints.
fn hypothesis(ca: &Camera, pa: &Detection, cb: &Camera, pb: &Detection, min_joints: usize, opts: &TriangulateOptions) -> Option<Vec<Option<Vec3>>> {
    let mut body = vec![None; 18];
    let mut n = 0;
    for j in 0..18 {
        if pa.vis[j] > 0.0 && pb.vis[j] > 0.0 {
            let obs = [(ca, pa.joints[j], pa.vis[j]), (cb, pb.joints[j], pb.vis[j])];
            if let Some(t) = triangulate_joint_with(&obs, opts) {
                body[j] = Some(t.point);
                n += 1;
            }
        }
    }
    (n >= min_joints).then_some(body)
}

/// Median pixel distance between the hypothesis' re-projection and a detection, over the body
/// joints both have; `None` below `min_joints` such joints (at most 3: a camera that sees the
/// subject only partly can still be tested).
fn median_error(cam: &Camera, body: &[Option<Vec3>], det: &Detection, min_joints: usize) -> Option<f32> {
    let mut errs: Vec<f32> = (0..18)
        .filter(|&j| det.vis[j] > 0.0)
        .filter_map(|j| body[j].and_then(|x| cam.project_pinhole(x)).map(|p| (p - det.joints[j]).length()))
        .collect();
    if errs.len() < min_joints.clamp(1, 3) {
        return None;
    }
    errs.sort_by(|a, b| a.total_cmp(b));
    Some(errs[errs.len() / 2])
}
