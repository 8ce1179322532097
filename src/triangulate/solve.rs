//! The numerical core of one joint's triangulation: observations in f64, the two-view ray
//! midpoint used as a consensus hypothesis, the confidence-weighted linear solve and the Huber
//! Levenberg-Marquardt refinement (module docs of [`super`], steps 2 and 3).

use glam::Vec2;
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

use super::TriangulateOptions;
use crate::camera::Camera;

/// An observation in f64: camera matrices, its centre and the measured pixel.
pub(super) struct Obs {
    k: Matrix3<f64>,
    r: Matrix3<f64>,
    t: Vector3<f64>,
    /// Camera centre in the world, `-R^T t`, mm.
    centre: Vector3<f64>,
    /// World direction of the pixel's ray, `R^T (n, 1)`, unit length.
    ray: Vector3<f64>,
    /// Normalised coordinates `K^-1 (u, 1)`.
    n: [f64; 2],
    /// Measured pixel.
    u: [f64; 2],
    /// Confidence weight of the fit.
    w: f64,
}

impl Obs {
    pub fn new(cam: &Camera, p: Vec2, w: f64) -> Self {
        let k = Matrix3::from_row_slice(&cam.k_rows().map(|v| v as f64));
        let r = Matrix3::from_row_slice(&cam.r_rows().map(|v| v as f64));
        let t = Vector3::new(cam.t.x as f64, cam.t.y as f64, cam.t.z as f64);
        let nd = cam.pixel_to_normalized(p);
        let ray = (r.transpose() * Vector3::new(nd.x, nd.y, 1.0)).normalize();
        Obs {
            k,
            r,
            t,
            centre: -(r.transpose() * t),
            ray,
            n: [nd.x, nd.y],
            u: [p.x as f64, p.y as f64],
            w,
        }
    }

    /// Camera coordinates of `x`.
    fn cam(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.r * x + self.t
    }

    /// Pixel re-projection error, `None` at or behind the camera.
    pub fn error(&self, x: &Vector3<f64>) -> Option<f64> {
        // the projection alone: the consensus vote calls this for every view of every pair
        let y = self.cam(x);
        if y.z <= crate::camera::MIN_DEPTH_MM as f64 {
            return None;
        }
        let (px, py) = (y.x / y.z, y.y / y.z);
        let k = &self.k;
        let du = k[(0, 0)] * px + k[(0, 1)] * py + k[(0, 2)] - self.u[0];
        let dv = k[(1, 0)] * px + k[(1, 1)] * py + k[(1, 2)] - self.u[1];
        Some((du * du + dv * dv).sqrt())
    }

    /// Parallax angle between this view's ray and another's, degrees in [0, 90]: the angle
    /// between the two lines, so that rays from opposite sides (180 degrees apart, as blind to
    /// depth along their common line as parallel ones) count as 0.
    pub fn parallax_deg(&self, o: &Obs) -> f64 {
        self.ray.dot(&o.ray).abs().min(1.0).acos().to_degrees()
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

/// Midpoint of the shortest segment between the rays of two views, unweighted (a hypothesis
/// must not depend on the confidences); `None` for (nearly) parallel rays or a point behind
/// either camera.
pub(super) fn ray_midpoint(a: &Obs, b: &Obs) -> Option<Vector3<f64>> {
    let w = a.centre - b.centre;
    let (d1, d2) = (&a.ray, &b.ray);
    let bb = d1.dot(d2);
    let den = 1.0 - bb * bb; // both rays are unit length
    if den <= 1e-12 {
        return None;
    }
    let (d, e) = (d1.dot(&w), d2.dot(&w));
    let s = (bb * e - d) / den;
    let t = (e - bb * d) / den;
    (s > 0.0 && t > 0.0).then(|| 0.5 * ((a.centre + d1 * s) + (b.centre + d2 * t)))
}

/// How the views of a fit are weighted.
#[derive(Clone, Copy, PartialEq, Eq)]
pub(super) enum Weights {
    /// Every view alike: for deciding which views agree, where confidence has no say.
    Equal,
    /// By confidence: the fit of the views believed.
    Confidence,
}

impl Weights {
    fn of(self, o: &Obs) -> f64 {
        match self {
            Weights::Equal => 1.0,
            Weights::Confidence => o.w,
        }
    }
}

/// Linear least squares (module docs, step 2).
pub(super) fn linear(obs: &[&Obs], weights: Weights) -> Option<Vector3<f64>> {
    let mut a = DMatrix::<f64>::zeros(2 * obs.len(), 3);
    let mut b = DVector::<f64>::zeros(2 * obs.len());
    for (i, o) in obs.iter().enumerate() {
        for (row, c) in [(0usize, o.n[0]), (1usize, o.n[1])] {
            // (n r3 - r_row) . X = t_row - n t3
            let w = weights.of(o);
            for col in 0..3 {
                a[(2 * i + row, col)] = w * (c * o.r[(2, col)] - o.r[(row, col)]);
            }
            b[2 * i + row] = w * (o.t[row] - c * o.t[2]);
        }
    }
    let svd = a.svd(true, true);
    let x = svd.solve(&b, 1e-12).ok()?;
    let x = Vector3::new(x[0], x[1], x[2]);
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// Levenberg-Marquardt with Huber IRLS weights (module docs, step 2).
pub(super) fn refine(
    obs: &[&Obs],
    x0: Vector3<f64>,
    weights: Weights,
    opts: &TriangulateOptions,
) -> Vector3<f64> {
    let cost = |x: &Vector3<f64>| -> f64 {
        obs.iter()
            .map(|o| match o.error(x) {
                Some(e) => weights.of(o) * huber(e, opts.huber_px),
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
            let w = weights.of(o) * if e > opts.huber_px { opts.huber_px / e } else { 1.0 };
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
