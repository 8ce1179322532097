//! OpenCV's fisheye lens model (`cv::fisheye`, equidistant with a polynomial in the angle), as
//! pose2sim and anipose calibrations use it when `fisheye = true`.
//!
//! On normalised pinhole coordinates `(a, b) = (x/z, y/z)` with `r = sqrt(a^2 + b^2)`:
//! ```text
//! theta   = atan(r)
//! theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8)
//! (x_d, y_d) = (theta_d / r) (a, b)
//! ```
//! then pixels `K (x_d, y_d, 1)` (OpenCV's skew `alpha` is `K[0][1] / fx`, so `K` covers it).
//! Undistortion solves the scalar equation `theta_d(theta) = |(x_d, y_d)|` by Newton's method, as
//! `cv::fisheye::undistortPoints` does, and scales back by `tan(theta) / theta_d`.

use glam::DVec2;

/// Below this radius (normalised units) the model is the identity to double precision: `theta_d / r`
/// tends to 1 and dividing by `r` would only add rounding.
const TINY_R: f64 = 1e-12;

/// `theta_d` as a function of `theta` for coefficients `k = [k1, k2, k3, k4]`.
fn theta_d(theta: f64, k: &[f64; 4]) -> f64 {
    let t2 = theta * theta;
    theta * (1.0 + t2 * (k[0] + t2 * (k[1] + t2 * (k[2] + t2 * k[3]))))
}

/// `d theta_d / d theta`.
fn dtheta_d(theta: f64, k: &[f64; 4]) -> f64 {
    let t2 = theta * theta;
    1.0 + t2 * (3.0 * k[0] + t2 * (5.0 * k[1] + t2 * (7.0 * k[2] + t2 * 9.0 * k[3])))
}

/// Fisheye distortion of normalised coordinates; `k = [k1, k2, k3, k4]`.
pub fn distort_fisheye(n: DVec2, k: &[f64; 4]) -> DVec2 {
    let r = n.length();
    if r < TINY_R {
        return n;
    }
    n * (theta_d(r.atan(), k) / r)
}

/// Inverse of [`distort_fisheye`]: Newton on `theta`, started at `theta_d` (the undistorted angle
/// is close to it for the small `k` of real lenses). `None` if it does not converge or the angle
/// leaves `[0, pi/2)`, where the point would be at or behind the camera plane.
pub fn undistort_fisheye(nd: DVec2, k: &[f64; 4]) -> Option<DVec2> {
    let rd = nd.length();
    if rd < TINY_R {
        return Some(nd);
    }
    let mut theta = rd;
    for _ in 0..30 {
        let f = theta_d(theta, k) - rd;
        if f.abs() < 1e-14 {
            break;
        }
        let d = dtheta_d(theta, k);
        if d.is_nan() || d.abs() <= 1e-12 {
            return None;
        }
        theta -= f / d;
        if !theta.is_finite() {
            return None;
        }
    }
    if (theta_d(theta, k) - rd).abs() > 1e-9 || !(0.0..std::f64::consts::FRAC_PI_2).contains(&theta)
    {
        return None;
    }
    Some(nd * (theta.tan() / rd))
}

#[cfg(test)]
mod tests {
    use super::*;

    const K: [f64; 4] = [-0.02, 0.003, -0.0004, 0.00002];

    #[test]
    fn distortion_matches_hand_computation() {
        // n = (0.3, 0.4): r = 0.5, theta = atan(0.5) = 0.463647609
        // theta^2 = 0.214969, poly = 1 - 0.02 * 0.214969 + 0.003 * 0.0462117 - 0.0004 * 0.00993408
        //         + 0.00002 * 0.00213553 = 0.9958353
        // theta_d = 0.4617167, scale = theta_d / r = 0.9234333 -> (0.277030, 0.369373)
        let d = distort_fisheye(DVec2::new(0.3, 0.4), &K);
        assert!((d.x - 0.277_030).abs() < 2e-6, "{d}");
        assert!((d.y - 0.369_373).abs() < 2e-6, "{d}");
        // with k = 0 the model is still not the pinhole one: theta_d = atan(r)
        let d0 = distort_fisheye(DVec2::new(1.0, 0.0), &[0.0; 4]);
        assert!((d0.x - std::f64::consts::FRAC_PI_4).abs() < 1e-12, "{d0}");
        assert_eq!(distort_fisheye(DVec2::ZERO, &K), DVec2::ZERO);
    }

    #[test]
    fn undistortion_inverts_distortion_up_to_wide_angles() {
        // up to r = 3 (71.6 degrees off-axis): the field of a fisheye lens
        for i in 0..=30 {
            for a in 0..8 {
                let r = i as f64 * 0.1;
                let ang = a as f64 * 0.785;
                let n = DVec2::new(r * ang.cos(), r * ang.sin());
                let back = undistort_fisheye(distort_fisheye(n, &K), &K).expect("converges");
                assert!((back - n).length() < 1e-9 * (1.0 + r), "{n} -> {back}");
            }
        }
    }

    #[test]
    fn undistortion_refuses_angles_past_ninety_degrees() {
        // theta_d = 2 with k = 0 means theta = 2 rad > pi/2: behind the camera plane
        assert!(undistort_fisheye(DVec2::new(2.0, 0.0), &[0.0; 4]).is_none());
    }
}
