//! Hypotheses of one person among several detected people, by agreement between views: the
//! search that [`crate::associate`] runs again and again to peel the people of a frame off one
//! by one ([`choose_among`]), and the per-frame choice of one subject built on it
//! ([`choose_subject`]; the loader's `people = "one"` chooses per sequence instead,
//! `mvlift::associate::subject`).
//!
//! Detections of the same person agree geometrically across calibrated views; detections of two
//! people do not. For one frame, a **hypothesis** is a 3D body triangulated (linearly, body joints
//! only) from one person in one camera and one person in another. Each camera then *supports*
//! the hypothesis if one of its people re-projects within `agree_px` of it (median over the
//! joints both have). The hypothesis with the most supporting cameras wins (ties: the smaller
//! total error), and each supporting camera contributes the person that agreed with it; a camera
//! with no agreeing person is left out of the frame (counted), so two people are never mixed.
//! [`assemble`] then merges back fragments of the subject that OpenPose split into a second
//! partial detection in the same camera.
//!
//! Hypotheses are drawn from a few *anchor* cameras (those with the fewest people first) paired
//! with every other camera. The search stops as soon as the best hypothesis has at least as much
//! support as any other could get: a rival needs cameras holding a person the best did not
//! take, so when `support >= #cameras with such a person` nothing can beat it. The common cases
//! (one person everywhere, or another person in a few views) cost one hypothesis or a handful.
//! Hypotheses are triangulated by the two-ray midpoint (closed form, no SVD) for speed.

use glam::{Mat3, Vec2, Vec3};
use serde::{Deserialize, Serialize};

use crate::camera::Camera;
use crate::data::formats::openpose::PersonKeypoints;
use crate::skeleton::BODY_JOINTS;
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
    /// `mvlift::associate`: a person must be seen by at least this fraction of the cameras in
    /// whose image their body lies (half of its joints or more inside it, in front of the camera).
    /// Two views of two different figures (a poster in one camera, someone else in another) can
    /// always be read as one body somewhere; the other cameras, which would see that body and do
    /// not, say it is no one.
    pub min_seen: f32,
    /// `mvlift::associate`: a detection's fit to a person when detections are assigned is its
    /// re-projection error at this quantile of its joints (the first tercile: a view up to two
    /// thirds of whose joints are wrong, or another person's in front, still fits; the
    /// triangulation's consensus then leaves those joints out).
    pub assign_quantile: f32,
}

impl Default for SubjectOptions {
    fn default() -> Self {
        SubjectOptions {
            agree_px: 80.0,
            min_joints: 4,
            anchors: 4,
            min_seen: 0.34,
            assign_quantile: 1.0 / 3.0,
        }
    }
}

/// The outcome for one frame.
#[derive(Debug, Clone, Default)]
pub struct Choice {
    /// For each input camera slot, the chosen person's index, or `None` (no agreeing person).
    pub chosen: Vec<Option<usize>>,
    /// The winning hypothesis, body joints in world mm (`None` where not triangulated), (BODY_JOINTS).
    pub body: Vec<Option<Vec3>>,
    /// Cameras that had people but none agreeing with the subject.
    pub rejected: usize,
}

/// Chooses the subject among `people[c]` (the detections of camera `cameras[c]`). Returns
/// `None` when no hypothesis is supported by two cameras.
pub fn choose_subject(
    cameras: &[&Camera],
    people: &[Vec<PersonKeypoints>],
    opts: &SubjectOptions,
) -> Option<Choice> {
    let free: Vec<Vec<bool>> = people.iter().map(|p| vec![true; p.len()]).collect();
    choose_among(cameras, people, &free, opts)
}

/// [`choose_subject`] among the detections still free (`free[c][q]`): the others are neither
/// paired into hypotheses nor counted as support. `mvlift::associate` peels the people of a
/// frame off one by one with it.
pub fn choose_among(
    cameras: &[&Camera],
    people: &[Vec<PersonKeypoints>],
    free: &[Vec<bool>],
    opts: &SubjectOptions,
) -> Option<Choice> {
    let free_of = |c: usize| (0..people[c].len()).filter(move |&q| free[c][q]);
    let with_people: Vec<usize> =
        (0..people.len()).filter(|&c| free_of(c).next().is_some()).collect();
    if with_people.len() < 2 {
        return None;
    }
    let mut order = with_people.clone();
    order.sort_by_key(|&c| (free_of(c).count(), c));
    let rays: Vec<RayCamera> = cameras.iter().map(|c| RayCamera::new(c)).collect();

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
            for pa in free_of(a).map(|q| &people[a][q]) {
                for pb in free_of(b).map(|q| &people[b][q]) {
                    let Some(body) = hypothesis(&rays[a], pa, &rays[b], pb, opts.min_joints) else {
                        continue;
                    };
                    let mut support = 0;
                    let mut err = 0.0;
                    let mut chosen = vec![None; people.len()];
                    for &c in &with_people {
                        let scored = free_of(c)
                            .filter_map(|q| {
                                median_error(cameras[c], &body, &people[c][q], opts.min_joints)
                                    .map(|e| (q, e))
                            })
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
                        Some(bst) => {
                            support > bst.support || (support == bst.support && err < bst.err)
                        }
                    };
                    if better {
                        best = Some(Best { support, err, chosen, body });
                        // Only a hypothesis every camera supports cannot be beaten. (Stopping
                        // once no rival person could gather more cameras let a pair with a
                        // left/right swap win over the subject's other views.)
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
    // A two-view hypothesis from a short baseline is uncertain in depth, so a far camera may
    // have rejected the subject. Re-triangulate from every supporting view and score again;
    // keep the refined choice when it has at least the support of the first.
    let (mut chosen, mut body, mut support) = (best.chosen, best.body, best.support);
    let refined_body = refine(cameras, people, &chosen);
    let (refined, refined_support) =
        score(cameras, people, free, &with_people, &refined_body, opts);
    if refined_support >= support {
        (chosen, body, support) = (refined, refined_body, refined_support);
    }
    Some(Choice { rejected: with_people.len() - support, chosen, body })
}

/// For each camera, the free person agreeing best with `body` if within `agree_px`; and how many.
fn score(
    cameras: &[&Camera],
    people: &[Vec<PersonKeypoints>],
    free: &[Vec<bool>],
    with_people: &[usize],
    body: &[Option<Vec3>],
    opts: &SubjectOptions,
) -> (Vec<Option<usize>>, usize) {
    let mut chosen = vec![None; people.len()];
    let mut support = 0;
    for &c in with_people {
        let scored = people[c]
            .iter()
            .enumerate()
            .filter(|&(q, _)| free[c][q])
            .filter_map(|(q, d)| median_error(cameras[c], body, d, opts.min_joints).map(|e| (q, e)))
            .min_by(|x, y| x.1.total_cmp(&y.1));
        if let Some((q, e)) = scored {
            if e < opts.agree_px {
                chosen[c] = Some(q);
                support += 1;
            }
        }
    }
    (chosen, support)
}

/// Body joints triangulated (linear, with outlier rejection) from the chosen detections.
fn refine(
    cameras: &[&Camera],
    people: &[Vec<PersonKeypoints>],
    chosen: &[Option<usize>],
) -> Vec<Option<Vec3>> {
    let views: Vec<(usize, &PersonKeypoints)> =
        chosen.iter().enumerate().filter_map(|(c, q)| q.map(|q| (c, &people[c][q]))).collect();
    refine_views(cameras, &views)
}

/// Body joints triangulated (linear, with outlier rejection) from `(camera slot, detection)`.
pub(crate) fn refine_views(
    cameras: &[&Camera],
    views: &[(usize, &PersonKeypoints)],
) -> Vec<Option<Vec3>> {
    let opts = TriangulateOptions { max_iters: 0, ..TriangulateOptions::default() };
    let mut obs = Vec::with_capacity(views.len());
    (0..BODY_JOINTS)
        .map(|j| {
            obs.clear();
            for &(c, d) in views {
                if d.vis[j] > 0.0 {
                    obs.push((cameras[c], d.joints[j], d.vis[j]));
                }
            }
            triangulate_joint_with(&obs, &opts).map(|t| t.point)
        })
        .collect()
}

/// A camera as rays: centre and the world direction of a pixel.
struct RayCamera {
    center: Vec3,
    /// `R^T K^-1`: pixel (u, v, 1) to world ray direction.
    back: Mat3,
}

impl RayCamera {
    fn new(c: &Camera) -> Self {
        RayCamera { center: c.center(), back: c.r.transpose() * c.k.inverse() }
    }

    fn ray(&self, p: Vec2) -> Vec3 {
        self.back * p.extend(1.0)
    }
}

/// Midpoint of the shortest segment between two rays `o1 + s d1`, `o2 + t d2`; `None` for
/// (nearly) parallel rays or a point behind either camera.
fn midpoint(o1: Vec3, d1: Vec3, o2: Vec3, d2: Vec3) -> Option<Vec3> {
    let w = o1 - o2;
    let (a, b, c) = (d1.dot(d1), d1.dot(d2), d2.dot(d2));
    let (d, e) = (d1.dot(w), d2.dot(w));
    let den = a * c - b * b;
    if den <= 1e-9 * a * c {
        return None;
    }
    let s = (b * e - c * d) / den;
    let t = (a * e - b * d) / den;
    (s > 0.0 && t > 0.0).then(|| 0.5 * ((o1 + s * d1) + (o2 + t * d2)))
}

/// Body joints (COCO-18) triangulated from two detections; `None` if they share fewer than
/// `min_joints` body joints.
fn hypothesis(
    ca: &RayCamera,
    pa: &PersonKeypoints,
    cb: &RayCamera,
    pb: &PersonKeypoints,
    min_joints: usize,
) -> Option<Vec<Option<Vec3>>> {
    let mut body = vec![None; BODY_JOINTS];
    let mut n = 0;
    for j in 0..BODY_JOINTS {
        if pa.vis[j] > 0.0 && pb.vis[j] > 0.0 {
            if let Some(x) =
                midpoint(ca.center, ca.ray(pa.joints[j]), cb.center, cb.ray(pb.joints[j]))
            {
                body[j] = Some(x);
                n += 1;
            }
        }
    }
    (n >= min_joints).then_some(body)
}

/// Median pixel distance between the hypothesis' re-projection and a detection, over the body
/// joints both have; `None` below `min_joints` such joints (at most 3: a camera that sees the
/// subject only partly can still be tested).
pub fn median_error(
    cam: &Camera,
    body: &[Option<Vec3>],
    det: &PersonKeypoints,
    min_joints: usize,
) -> Option<f32> {
    quantile_error(cam, body, det, min_joints, 0.5)
}

/// [`median_error`] at quantile `q` in [0, 1) of the joints' errors (0.5: the median).
pub fn quantile_error(
    cam: &Camera,
    body: &[Option<Vec3>],
    det: &PersonKeypoints,
    min_joints: usize,
    q: f32,
) -> Option<f32> {
    let mut errs: Vec<f32> = (0..BODY_JOINTS)
        .filter(|&j| det.vis[j] > 0.0)
        .filter_map(|j| {
            body[j].and_then(|x| cam.project_pinhole(x)).map(|p| (p - det.joints[j]).length())
        })
        .collect();
    if errs.len() < min_joints.clamp(1, 3) {
        return None;
    }
    errs.sort_by(|a, b| a.total_cmp(b));
    Some(errs[((errs.len() as f32 * q) as usize).min(errs.len() - 1)])
}

/// The chosen detection of each supporting camera, `(camera slot, detection)`, with the
/// subject's split-off fragments merged back: OpenPose sometimes splits one person into two
/// partial detections. Another person of the same camera whose median error to the subject is
/// within `agree_px` is such a fragment; each body joint the chosen detection lacks is taken
/// from it when that joint too re-projects within `agree_px`. Returns the views and how many
/// joints were merged.
pub fn assemble(
    cameras: &[&Camera],
    people: &[Vec<PersonKeypoints>],
    choice: &Choice,
    opts: &SubjectOptions,
) -> (Vec<(usize, PersonKeypoints)>, usize) {
    let mut merged = 0;
    let mut views = Vec::new();
    for (c, q) in choice.chosen.iter().enumerate() {
        let Some(q) = *q else { continue };
        let mut det = people[c][q].clone();
        for (q2, other) in people[c].iter().enumerate() {
            if q2 != q {
                merged += merge_fragment(cameras[c], &choice.body, &mut det, other, opts);
            }
        }
        views.push((c, det));
    }
    (views, merged)
}

/// Merges `other` into `det` when it is a fragment of the same person (`body`, seen by `cam`):
/// its median error to `body` is within `agree_px`; then each body joint `det` lacks is taken
/// from it when that joint too re-projects within `agree_px`. Returns how many were taken.
pub(crate) fn merge_fragment(
    cam: &Camera,
    body: &[Option<Vec3>],
    det: &mut PersonKeypoints,
    other: &PersonKeypoints,
    opts: &SubjectOptions,
) -> usize {
    if !median_error(cam, body, other, opts.min_joints).is_some_and(|e| e < opts.agree_px) {
        return 0;
    }
    let mut merged = 0;
    for j in 0..BODY_JOINTS {
        if det.vis[j] > 0.0 || other.vis[j] <= 0.0 {
            continue;
        }
        let close = body[j]
            .and_then(|x| cam.project_pinhole(x))
            .is_some_and(|p| (p - other.joints[j]).length() < opts.agree_px);
        if close {
            det.joints[j] = other.joints[j];
            det.vis[j] = other.vis[j];
            merged += 1;
        }
    }
    merged
}
