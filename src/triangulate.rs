//! Multi-view triangulation of 2D joints (undistorted pixels) into world 3D (mm), per joint and
//! per frame, with no temporal information.
//!
//! For one joint seen by views `i` with pixel `u_i`, confidence `c_i` and camera `(K_i, R_i, t_i)`:
//!
//! 1. **Linear initialisation.** With normalised coordinates `n_i = K_i^-1 (u_i, 1)`, the
//!    perspective constraint `n_i x (R_i X + t_i) = 0` gives two equations per view, linear in
//!    `X`: `(n_ix r_i3 - r_i1) . X = t_i1 - n_ix t_i3` and the same with `y`/row 2. Each row is
//!    scaled by `c_i` and the 2N x 3 system is solved by least squares (SVD, f64).
//! 2. **Refinement.** Levenberg-Marquardt on the pixel re-projection error
//!    `E(X) = sum_i c_i rho(|pi_i(X) - u_i|)`, with `rho` the Huber function (`huber_px`) applied
//!    by iteratively re-weighted least squares, so one bad view pulls the point less than its
//!    square would.
//! 3. **Outlier rejection.** While more than `min_views` views remain, the view with the largest
//!    re-projection error is dropped if that error exceeds `outlier_px`, and 1-2 are redone.
//!
//! A joint needs at least `min_views` (default 2) views with a non-zero weight and must end in
//! front of every camera it uses.

use glam::{Vec2, Vec3};
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::camera::Camera;
use crate::data::frame::{Dataset, MultiViewFrame, Pose3d};

/// Settings of the triangulation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TriangulateOptions {
    /// Fewest views a joint must have (at least 2).
    pub min_views: usize,
    /// Huber threshold of the refinement, px: residuals above it count linearly.
    pub huber_px: f64,
    /// A view whose re-projection error exceeds this after refinement is dropped, px.
    pub outlier_px: f64,
    /// Levenberg-Marquardt iterations.
    pub max_iters: usize,
}

impl Default for TriangulateOptions {
    fn default() -> Self {
        // 15 px is about the median error of a real detector (DESIGN.md); 60 px is its 90th
        // percentile, beyond which a view is more likely wrong than noisy.
        TriangulateOptions { min_views: 2, huber_px: 15.0, outlier_px: 60.0, max_iters: 30 }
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
}

/// One observation of a joint: the camera, the undistorted pixel, the confidence weight.
pub type Observation<'a> = (&'a Camera, Vec2, f32);

/// Triangulates one joint with the default options; `None` with fewer than two usable views or
/// when the point does not end in front of the cameras. Returns the point and its mean
/// re-projection error (px).
pub fn triangulate_joint(observations: &[Observation]) -> Option<(Vec3, f32)> {
    triangulate_joint_with(observations, &TriangulateOptions::default()).map(|t| (t.point, t.residual))
}

/// Triangulates one joint (see the module docs).
pub fn triangulate_joint_with(observations: &[Observation], opts: &TriangulateOptions) -> Option<Triangulated> {
    let min_views = opts.min_views.max(2);
    let mut obs: Vec<Obs> = observations
        .iter()
        .filter(|(_, p, w)| *w > 0.0 && w.is_finite() && p.is_finite())
        .map(|(c, p, w)| Obs::new(c, *p, *w as f64))
        .collect();
    loop {
        if obs.len() < min_views {
            return None;
        }
        let x0 = linear(&obs)?;
        let x = refine(&obs, x0, opts);
        let errors: Vec<Option<f64>> = obs.iter().map(|o| o.error(&x)).collect();
        // behind a camera: treat that view as the worst
        let (worst, worst_err) = errors
            .iter()
            .enumerate()
            .map(|(i, e)| (i, e.unwrap_or(f64::INFINITY)))
            .fold((0, -1.0), |acc, (i, e)| if e > acc.1 { (i, e) } else { acc });
        if worst_err > opts.outlier_px && obs.len() > min_views {
            obs.remove(worst);
            continue;
        }
        if !worst_err.is_finite() || !x.iter().all(|v| v.is_finite()) {
            return None;
        }
        let mean = errors.iter().map(|e| e.unwrap()).sum::<f64>() / obs.len() as f64;
        return Some(Triangulated {
            point: Vec3::new(x[0] as f32, x[1] as f32, x[2] as f32),
            residual: mean as f32,
            views: obs.len(),
        });
    }
}

/// Triangulates every joint of a frame from its views. A joint that cannot be triangulated gets
/// weight 0; the others weight 1.
pub fn triangulate_frame(frame: &MultiViewFrame, cameras: &[Camera], joints: usize, opts: &TriangulateOptions) -> Pose3d {
    let mut pose = Pose3d::missing(joints);
    let mut obs = Vec::with_capacity(frame.views.len());
    for j in 0..joints {
        obs.clear();
        for v in &frame.views {
            if let (Some(cam), Some(&p), Some(&w)) = (cameras.get(v.camera), v.joints.get(j), v.vis.get(j)) {
                if w > 0.0 {
                    obs.push((cam, p, w));
                }
            }
        }
        if let Some(t) = triangulate_joint_with(&obs, opts) {
            pose.joints[j] = t.point;
            pose.weight[j] = 1.0;
        }
    }
    pose
}

/// Fills `triangulated` of every frame of the dataset, in parallel over frames.
pub fn triangulate_dataset(data: &mut Dataset, opts: &TriangulateOptions) {
    let joints = data.joints();
    for seq in &mut data.sequences {
        let cameras = &seq.cameras;
        seq.frames.par_iter_mut().for_each(|f| {
            f.triangulated = Some(triangulate_frame(f, cameras, joints, opts));
        });
    }
}

/// Error of the triangulation against the dataset's 3D truth.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TruthError {
    /// Mean Euclidean distance over every joint present in both, mm.
    pub mean_mm: f64,
    /// Median of the same distances, mm.
    pub median_mm: f64,
    /// Mean per joint, mm (`None` where no frame has the joint in both), (J).
    pub per_joint_mm: Vec<Option<f64>>,
    /// Number of joint comparisons.
    pub count: usize,
    /// Number of frames with truth.
    pub frames: usize,
}

/// Compares `triangulated` with `truth` over the whole dataset; `None` without any truth.
pub fn error_vs_truth(data: &Dataset) -> Option<TruthError> {
    let j = data.joints();
    let mut sum = vec![0.0f64; j];
    let mut n = vec![0usize; j];
    let mut all = Vec::new();
    let mut frames = 0;
    for f in data.sequences.iter().flat_map(|s| &s.frames) {
        let (Some(t), Some(e)) = (&f.truth, &f.triangulated) else { continue };
        frames += 1;
        for k in 0..j {
            if t.has(k) && e.has(k) {
                let d = (t.joints[k] - e.joints[k]).length() as f64;
                sum[k] += d;
                n[k] += 1;
                all.push(d);
            }
        }
    }
    if all.is_empty() {
        return None;
    }
    all.sort_by(|a, b| a.total_cmp(b));
    Some(TruthError {
        mean_mm: all.iter().sum::<f64>() / all.len() as f64,
        median_mm: all[all.len() / 2],
        per_joint_mm: sum.iter().zip(&n).map(|(s, &c)| (c > 0).then(|| s / c as f64)).collect(),
        count: all.len(),
        frames,
    })
}

/// An observation in f64: camera matrices and the measured pixel.
struct Obs {
    k: Matrix3<f64>,
    r: Matrix3<f64>,
    t: Vector3<f64>,
    /// Normalised coordinates `K^-1 (u, 1)`.
    n: [f64; 2],
    /// Measured pixel.
    u: [f64; 2],
    w: f64,
}

impl Obs {
    fn new(cam: &Camera, p: Vec2, w: f64) -> Self {
        let k = Matrix3::from_row_slice(&cam.k_rows().map(|v| v as f64));
        let r = Matrix3::from_row_slice(&cam.r_rows().map(|v| v as f64));
        let t = Vector3::new(cam.t.x as f64, cam.t.y as f64, cam.t.z as f64);
        let nd = cam.pixel_to_normalized(p);
        Obs { k, r, t, n: [nd.x, nd.y], u: [p.x as f64, p.y as f64], w }
    }

    /// Camera coordinates of `x`.
    fn cam(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.r * x + self.t
    }

    /// Pixel re-projection error, `None` at or behind the camera.
    fn error(&self, x: &Vector3<f64>) -> Option<f64> {
        let (res, _) = self.residual_jacobian(x)?;
        Some((res[0] * res[0] + res[1] * res[1]).sqrt())
    }

    /// Residual `pi(X) - u` (2) and its Jacobian d/dX (2 x 3).
    fn residual_jacobian(&self, x: &Vector3<f64>) -> Option<([f64; 2], [[f64; 3]; 2])> {
        let y = self.cam(x);
        if y.z <= crate::camera::MIN_DEPTH_MM as f64 {
            return None;
        }
        let (px, py) = (y.x / y.z, y.y / y.z);
        let k = &self.k;
        let u = k[(0, 0)] * px + k[(0, 1)] * py + k[(0, 2)];
        let v = k[(1, 1)] * py + k[(1, 2)] + k[(1, 0)] * px;
        // dp/dY = [[1/z, 0, -x/z^2], [0, 1/z, -y/z^2]]; du/dp = K[0:2, 0:2]; dY/dX = R
        let iz = 1.0 / y.z;
        let dp = [[iz, 0.0, -px * iz], [0.0, iz, -py * iz]];
        let mut jac = [[0.0; 3]; 2];
        for a in 0..2 {
            for c in 0..3 {
                let mut s = 0.0;
                for b in 0..3 {
                    let du_dy = k[(a, 0)] * dp[0][b] + k[(a, 1)] * dp[1][b];
                    s += du_dy * self.r[(b, c)];
                }
                jac[a][c] = s;
            }
        }
        Some(([u - self.u[0], v - self.u[1]], jac))
    }
}

/// Confidence-weighted linear least squares (see the module docs, step 1).
fn linear(obs: &[Obs]) -> Option<Vector3<f64>> {
    let mut a = DMatrix::<f64>::zeros(2 * obs.len(), 3);
    let mut b = DVector::<f64>::zeros(2 * obs.len());
    for (i, o) in obs.iter().enumerate() {
        for (row, c) in [(0usize, o.n[0]), (1usize, o.n[1])] {
            // (n r3 - r_row) . X = t_row - n t3
            for col in 0..3 {
                a[(2 * i + row, col)] = o.w * (c * o.r[(2, col)] - o.r[(row, col)]);
            }
            b[2 * i + row] = o.w * (o.t[row] - c * o.t[2]);
        }
    }
    let svd = a.svd(true, true);
    let x = svd.solve(&b, 1e-12).ok()?;
    let x = Vector3::new(x[0], x[1], x[2]);
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// Levenberg-Marquardt with Huber IRLS weights (see the module docs, step 2).
fn refine(obs: &[Obs], x0: Vector3<f64>, opts: &TriangulateOptions) -> Vector3<f64> {
    let cost = |x: &Vector3<f64>| -> f64 {
        obs.iter()
            .map(|o| match o.error(x) {
                Some(e) => o.w * huber(e, opts.huber_px),
                None => f64::INFINITY,
            })
            .sum()
    };
    let mut x = x0;
    let mut c = cost(&x);
    if !c.is_finite() {
        // the linear solution is behind a camera; nothing sensible to refine from
        return x;
    }
    let mut lambda = 1e-3;
    for _ in 0..opts.max_iters {
        let mut h = Matrix3::<f64>::zeros();
        let mut g = Vector3::<f64>::zeros();
        for o in obs {
            let Some((res, jac)) = o.residual_jacobian(&x) else { return x };
            let e = (res[0] * res[0] + res[1] * res[1]).sqrt();
            // IRLS weight of the Huber function: 1 inside, delta / e outside
            let w = o.w * if e > opts.huber_px { opts.huber_px / e } else { 1.0 };
            for a in 0..2 {
                for p in 0..3 {
                    g[p] += w * jac[a][p] * res[a];
                    for q in 0..3 {
                        h[(p, q)] += w * jac[a][p] * jac[a][q];
                    }
                }
            }
        }
        let mut improved = false;
        for _ in 0..10 {
            let mut hl = h;
            for p in 0..3 {
                hl[(p, p)] += lambda * h[(p, p)].max(1e-12);
            }
            let Some(step) = hl.lu().solve(&(-g)) else { break };
            let xn = x + step;
            let cn = cost(&xn);
            if cn < c {
                let small = step.norm() < 1e-9 * (1.0 + x.norm());
                x = xn;
                c = cn;
                lambda = (lambda * 0.3).max(1e-9);
                improved = !small;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    x
}

/// Huber function of a distance `e >= 0`: `e^2 / 2` inside `delta`, `delta (e - delta / 2)` outside.
fn huber(e: f64, delta: f64) -> f64 {
    if e <= delta {
        0.5 * e * e
    } else {
        delta * (e - 0.5 * delta)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ring(n: usize) -> Vec<Camera> {
        // cameras on a 3 m circle looking at the origin, x_cam = R X + t
        (0..n)
            .map(|i| {
                let a = i as f32 / n as f32 * std::f32::consts::TAU;
                let c = Vec3::new(3000.0 * a.cos(), -500.0, 3000.0 * a.sin());
                let z = (-c).normalize();
                let x = Vec3::Y.cross(z).normalize();
                let y = z.cross(x);
                let r = glam::Mat3::from_cols(x, y, z).transpose();
                let t = -(r * c);
                Camera { name: format!("00_{i:02}"), k: glam::Mat3::from_cols_array(&[1500.0, 0.0, 0.0, 0.5, 1480.0, 0.0, 960.0, 540.0, 1.0]), r, t, dist: [0.0; 5], resolution: [1920, 1080] }
            })
            .collect()
    }

    #[test]
    fn noise_free_joint_is_exact() {
        let cams = ring(5);
        let x = Vec3::new(123.0, -456.0, 78.0);
        let obs: Vec<Observation> = cams.iter().map(|c| (c, c.project_pinhole(x).unwrap(), 0.7)).collect();
        let (p, res) = triangulate_joint(&obs).unwrap();
        assert!((p - x).length() < 0.1, "{p} vs {x}");
        assert!(res < 0.01);
    }

    #[test]
    fn one_bad_view_is_dropped() {
        let cams = ring(5);
        let x = Vec3::new(-50.0, 200.0, 300.0);
        let mut obs: Vec<Observation> = cams.iter().map(|c| (c, c.project_pinhole(x).unwrap(), 1.0)).collect();
        obs[2].1 += Vec2::new(250.0, -180.0);
        let t = triangulate_joint_with(&obs, &TriangulateOptions::default()).unwrap();
        assert_eq!(t.views, 4);
        assert!((t.point - x).length() < 0.1, "{} vs {x}", t.point);
    }

    #[test]
    fn needs_two_views() {
        let cams = ring(3);
        let x = Vec3::ZERO;
        let obs = [(&cams[0], cams[0].project_pinhole(x).unwrap(), 1.0), (&cams[1], Vec2::ZERO, 0.0)];
        assert!(triangulate_joint(&obs).is_none());
    }
}
