//! Multi-view triangulation of 2D joints (undistorted pixels) into world 3D (mm), per joint and
//! per frame, with no temporal information.
//!
//! For one joint seen by views `i` with pixel `u_i`, confidence `c_i` and camera `(K_i, R_i, t_i)`:
//!
//! 1. **Consensus** ([`consensus`]). Every pair of views whose rays meet at a parallax angle of
//!    at least `min_ray_angle_deg` (the angle between the two lines, in [0, 90] degrees: rays from
//!    opposite sides are as blind to depth along their common line as parallel ones) proposes the midpoint of its two rays; the views that re-project within
//!    `outlier_px` of a proposal are its inliers; the proposal with the most inliers wins (ties:
//!    the lowest truncated residual `sum_i min(e_i, outlier_px)`; but if tied hypotheses with
//!    different inliers place the joint more than 300 mm apart, it is ambiguous). Confidences
//!    are not used here: they weight the fit, never which views are believed, so one confident
//!    wrong view (an edge-clamped keypoint, another person's limb) is outvoted by the views that
//!    agree.
//! 2. **Fit on the inliers.** With normalised coordinates `n_i = K_i^-1 (u_i, 1)`, the
//!    perspective constraint `n_i x (R_i X + t_i) = 0` gives two equations per view, linear in
//!    `X`, each scaled by `c_i` and solved by least squares (SVD, f64); then Levenberg-Marquardt
//!    on `E(X) = sum_i c_i rho(|pi_i(X) - u_i|)`, `rho` the Huber function (`huber_px`) by
//!    iteratively re-weighted least squares. Before that the inliers are settled with every view
//!    weighted alike (fit, re-read every view within `outlier_px` of the point, at most 4
//!    rounds), so that a hypothesis' inliers agree with each other and not only with its two
//!    rays, and the confidences cannot choose which of them stay.
//! 3. **No guesses.** The joint is missing (weight 0, counted in [`TriangulationReport`]) when
//!    it is ambiguous (step 1); when fewer than `min_views` views are inliers; when the largest parallax angle between two
//!    inliers' rays is below `min_ray_angle_deg` (the parallax guard: at 10 degrees a 10 px
//!    error, ~20 mm across the ray at 3 m, is already ~115 mm along it); or, with exactly two inliers, when their
//!    re-projection errors add up to more than `outlier_px` (for two views that sum is about the
//!    distance of one detection from the other's epipolar line: they do not agree).
//! 4. **Confidence.** The weight written for a joint (the strong loss's target weight, and the
//!    confidence of the Panoptic-format output) comes from the triangulation:
//!
//!    `conf = (1 - 0.5^(n - 1)) * 1 / (1 + (r / huber_px)^2) * min(1, sin(theta) / sin(30 deg))`
//!
//!    with `n` the views kept, `r` their mean re-projection error (px) and `theta` the largest
//!    parallax angle between their rays. Two views give at most 0.5, five 0.94; a residual of `huber_px`
//!    halves it; rays closer than 30 degrees lower it. A joint with `conf <= 0.1` is missing
//!    (Panoptic's convention for its own 3D), and counted.
//! 5. **Plausibility** (over a sequence, [`plausible`]). A bone longer than the skeleton's
//!    absolute bound or than `BONE_RELATIVE_MAX` times the person's median length of that bone
//!    over the sequence (plus `BONE_SLACK_MM`; [`crate::skeleton`]) marks a wrong joint: the end
//!    with the most such bones (ties: the lower confidence) is dropped and counted, until none is left.

mod consensus;
pub mod output;
mod plausible;
pub mod rig;
mod solve;
pub mod trc;
mod truth;
pub mod units;

use glam::{Vec2, Vec3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::camera::Camera;
use crate::data::formats::panoptic::truth3d::MIN_CONFIDENCE_3D;
use crate::data::frame::{Dataset, MultiViewFrame, Pose3d};
use solve::{Obs, Weights};

pub use truth::{error_vs_truth, TruthError, CORRECT_VIEW_PX, FAR_MM};

/// Settings of the triangulation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TriangulateOptions {
    /// Fewest inlier views a joint must have (at least 2).
    pub min_views: usize,
    /// Huber threshold of the refinement, px: residuals above it count linearly.
    pub huber_px: f64,
    /// A view re-projecting farther than this from a hypothesis is not one of its inliers, px.
    pub outlier_px: f64,
    /// Levenberg-Marquardt iterations.
    pub max_iters: usize,
    /// Parallax guard: the largest parallax angle between two kept views' rays must reach this,
    /// degrees.
    pub min_ray_angle_deg: f64,
}

impl Default for TriangulateOptions {
    fn default() -> Self {
        // 15 px is about the median error of a real detector (OpenPose on a real capture: 6-14
        // px per joint); 60 px is the top of its 90th percentiles (20-60 px), beyond which a
        // view is more likely wrong than noisy. 10 degrees: see the
        // module docs, step 3.
        TriangulateOptions {
            min_views: 2,
            huber_px: 15.0,
            outlier_px: 60.0,
            max_iters: 30,
            min_ray_angle_deg: 10.0,
        }
    }
}

/// A triangulated joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Triangulated {
    /// World position, mm.
    pub point: Vec3,
    /// Mean re-projection error over the views kept, px.
    pub residual: f32,
    /// Number of views kept.
    pub views: usize,
    /// Largest parallax angle between two kept views' rays, degrees in [0, 90].
    pub ray_angle_deg: f32,
    /// The triangulation's own confidence in (0, 1] (module docs, step 4).
    pub confidence: f32,
}

/// Why a joint seen by some views was not triangulated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Missing {
    /// Fewer than `min_views` views saw it at all.
    TooFewViews,
    /// Fewer than `min_views` views agree (or the fit failed).
    NoConsensus,
    /// The agreeing views' rays are too close to parallel.
    NoParallax,
    /// Two views only, and they disagree by more than `outlier_px`.
    TwoViewsDisagree,
    /// Two equally supported sets of views place it far apart.
    Ambiguous,
}

/// What the triangulation of a dataset did, for the user.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct TriangulationReport {
    /// Joint slots over all frames (frames x J).
    pub joints: usize,
    /// Joints present in the output.
    pub triangulated: usize,
    /// Seen by fewer than `min_views` views.
    pub too_few_views: usize,
    /// Seen by enough views, but fewer than `min_views` agree.
    pub no_consensus: usize,
    /// Rays of the agreeing views too close to parallel.
    pub no_parallax: usize,
    /// Two views only that disagree.
    pub two_views_disagree: usize,
    /// Two equally supported sets of views that disagree.
    pub ambiguous: usize,
    /// Triangulated with a confidence of 0.1 or less.
    pub low_confidence: usize,
    /// Dropped for an implausible bone length.
    pub implausible: usize,
}

impl TriangulationReport {
    pub fn add(&mut self, o: &TriangulationReport) {
        self.joints += o.joints;
        self.triangulated += o.triangulated;
        self.too_few_views += o.too_few_views;
        self.no_consensus += o.no_consensus;
        self.no_parallax += o.no_parallax;
        self.two_views_disagree += o.two_views_disagree;
        self.ambiguous += o.ambiguous;
        self.low_confidence += o.low_confidence;
        self.implausible += o.implausible;
    }

    fn count(&mut self, m: Missing) {
        match m {
            Missing::TooFewViews => self.too_few_views += 1,
            Missing::NoConsensus => self.no_consensus += 1,
            Missing::NoParallax => self.no_parallax += 1,
            Missing::TwoViewsDisagree => self.two_views_disagree += 1,
            Missing::Ambiguous => self.ambiguous += 1,
        }
    }
}

impl std::fmt::Display for TriangulationReport {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(
            f,
            "triangulated {} of {} joints; missing: {} seen by too few views, {} without consensus, {} ambiguous, {} without parallax, {} two disagreeing views, {} confidence <= 0.1, {} implausible bones",
            self.triangulated,
            self.joints,
            self.too_few_views,
            self.no_consensus,
            self.ambiguous,
            self.no_parallax,
            self.two_views_disagree,
            self.low_confidence,
            self.implausible
        )
    }
}

/// One observation of a joint: the camera, the undistorted pixel, the confidence weight.
pub type Observation<'a> = (&'a Camera, Vec2, f32);

/// Triangulates one joint with the default options; `None` when it is missing (module docs).
/// Returns the point and its mean re-projection error (px).
pub fn triangulate_joint(observations: &[Observation]) -> Option<(Vec3, f32)> {
    triangulate_joint_with(observations, &TriangulateOptions::default())
        .map(|t| (t.point, t.residual))
}

/// Triangulates one joint (see the module docs); `None` when it is missing.
pub fn triangulate_joint_with(
    observations: &[Observation],
    opts: &TriangulateOptions,
) -> Option<Triangulated> {
    triangulate_joint_why(observations, opts).ok()
}

/// Triangulates one joint, saying why it is missing when it is.
pub fn triangulate_joint_why(
    observations: &[Observation],
    opts: &TriangulateOptions,
) -> Result<Triangulated, Missing> {
    let min_views = opts.min_views.max(2);
    let obs: Vec<Obs> = observations
        .iter()
        .filter(|(_, p, w)| *w > 0.0 && w.is_finite() && p.is_finite())
        .map(|(c, p, w)| Obs::new(c, *p, *w as f64))
        .collect();
    if obs.len() < min_views {
        return Err(Missing::TooFewViews);
    }
    let mut kept = match consensus::best_inliers(&obs, opts) {
        consensus::Vote::Inliers(k) => k,
        consensus::Vote::NoPair => return Err(Missing::NoParallax),
        consensus::Vote::Ambiguous => return Err(Missing::Ambiguous),
    };
    // settle the inliers with every view alike: a hypothesis' inliers need not agree with each
    // other, and a confidence-weighted fit would let the confident ones decide who stays
    for _ in 0..4 {
        if kept.len() < min_views {
            return Err(Missing::NoConsensus);
        }
        let sub: Vec<&Obs> = kept.iter().map(|&k| &obs[k]).collect();
        let fit = solve::refine(
            &sub,
            solve::linear(&sub, Weights::Equal).ok_or(Missing::NoConsensus)?,
            Weights::Equal,
            opts,
        );
        let now: Vec<usize> = (0..obs.len())
            .filter(|&k| obs[k].error(&fit).is_some_and(|e| e <= opts.outlier_px))
            .collect();
        if now == kept {
            break;
        }
        kept = now;
    }
    if kept.len() < min_views {
        return Err(Missing::NoConsensus);
    }
    let sub: Vec<&Obs> = kept.iter().map(|&k| &obs[k]).collect();
    let x = solve::refine(
        &sub,
        solve::linear(&sub, Weights::Confidence).ok_or(Missing::NoConsensus)?,
        Weights::Confidence,
        opts,
    );
    // the views believed were chosen above; here a low-confidence one may end farther than
    // outlier_px from the weighted point, and its error lowers the confidence (step 4)
    let errors: Vec<f64> = sub.iter().filter_map(|o| o.error(&x)).collect();
    if errors.len() != kept.len() || !x.iter().all(|v| v.is_finite()) {
        return Err(Missing::NoConsensus);
    }
    let angle = consensus::best_parallax_deg(&obs, &kept);
    if angle < opts.min_ray_angle_deg {
        return Err(Missing::NoParallax);
    }
    if kept.len() == 2 && errors[0] + errors[1] > opts.outlier_px {
        return Err(Missing::TwoViewsDisagree);
    }
    let residual = errors.iter().sum::<f64>() / errors.len() as f64;
    Ok(Triangulated {
        point: Vec3::new(x[0] as f32, x[1] as f32, x[2] as f32),
        residual: residual as f32,
        views: kept.len(),
        ray_angle_deg: angle as f32,
        confidence: confidence(kept.len(), residual, angle, opts.huber_px),
    })
}

/// The triangulation's confidence (module docs, step 4).
pub fn confidence(views: usize, residual_px: f64, ray_angle_deg: f64, huber_px: f64) -> f32 {
    let v = 1.0 - 0.5f64.powi(views as i32 - 1);
    let r = 1.0 / (1.0 + (residual_px / huber_px).powi(2));
    let a = (ray_angle_deg.to_radians().sin() / 30f64.to_radians().sin()).min(1.0);
    (v * r * a).clamp(0.0, 1.0) as f32
}

/// Triangulates every joint of a frame from its views: each joint's weight is its confidence,
/// 0 where it is missing.
pub fn triangulate_frame(
    frame: &MultiViewFrame,
    cameras: &[Camera],
    joints: usize,
    opts: &TriangulateOptions,
) -> Pose3d {
    triangulate_frame_counted(frame, cameras, joints, opts).0
}

/// [`triangulate_frame`], with what it did.
pub fn triangulate_frame_counted(
    frame: &MultiViewFrame,
    cameras: &[Camera],
    joints: usize,
    opts: &TriangulateOptions,
) -> (Pose3d, TriangulationReport) {
    let mut pose = Pose3d::missing(joints);
    let mut report = TriangulationReport { joints, ..TriangulationReport::default() };
    let mut obs = Vec::with_capacity(frame.views.len());
    for j in 0..joints {
        obs.clear();
        for v in &frame.views {
            if let (Some(cam), Some(&p), Some(&w)) =
                (cameras.get(v.camera), v.joints.get(j), v.vis.get(j))
            {
                if w > 0.0 {
                    obs.push((cam, p, w));
                }
            }
        }
        match triangulate_joint_why(&obs, opts) {
            Ok(t) if t.confidence as f64 > MIN_CONFIDENCE_3D => {
                pose.joints[j] = t.point;
                pose.weight[j] = t.confidence;
                report.triangulated += 1;
            }
            Ok(_) => report.low_confidence += 1,
            Err(m) => report.count(m),
        }
    }
    (pose, report)
}

/// Fills `triangulated` of every frame of the dataset (in parallel over frames), then drops the
/// joints of implausible bones per person of each sequence (module docs, step 5).
pub fn triangulate_dataset(data: &mut Dataset, opts: &TriangulateOptions) -> TriangulationReport {
    // the skeleton's joints, and the detector's extra markers when the dataset holds them
    let joints = data.pose_len();
    let bounds = data.skeleton.bone_bounds();
    let mut report = TriangulationReport::default();
    for seq in &mut data.sequences {
        let cameras = &seq.cameras;
        let reports: Vec<TriangulationReport> = seq
            .frames
            .par_iter_mut()
            .map(|f| {
                let (pose, r) = triangulate_frame_counted(f, cameras, joints, opts);
                f.triangulated = Some(pose);
                r
            })
            .collect();
        reports.iter().for_each(|r| report.add(r));
        let dropped = plausible::drop_implausible_per_person(&mut seq.frames, &bounds);
        report.implausible += dropped;
        report.triangulated -= dropped;
    }
    report
}

#[cfg(test)]
mod tests;
