//! The CPU geometry ops: every backward against central differences in f64 (a random upstream
//! gradient `u` turns each op into the scalar `<u, op(input)>`), and the depth guard.

#![allow(clippy::needless_range_loop)]

mod loss_common;

use loss_common::{assert_close, dot, numeric_grad, randn, RandomBatch, Tol};
use mvlift::cpu::geometry::*;
use mvlift::loss_config::Projection;

// Central differences of smooth f64 functions with h = 1e-4 on mm-scale inputs have a truncation
// error ~h^2 |f'''| and rounding ~1e-16 |f| / h: 1e-7 relative plus a small absolute floor covers
// both with margin, and a wrong formula is off by O(1).
const FD: Tol = Tol { atol: 1e-8, rtol: 1e-6 };
const H: f64 = 1e-4;

fn rig() -> RandomBatch {
    RandomBatch::random(7, 3, 4, 6)
}

#[test]
fn unnormalize_backward_matches_finite_differences() {
    let rig = rig();
    let n = rig.x_n.len();
    let u = randn(1, n, 1.0);
    let phi = |x_n: &[f64]| {
        let mut x = vec![0.0; n];
        unnormalize_forward(x_n, &rig.mu, &rig.sigma, &mut x);
        dot(&u, &x)
    };
    let mut dx_n = vec![0.0; n];
    unnormalize_backward(&u, &rig.sigma, &mut dx_n);
    assert_close("dX_N", &dx_n, &numeric_grad(&rig.x_n, H, phi), FD);
}

#[test]
fn rotate_to_world_backward_matches_finite_differences() {
    let rig = rig();
    let j = rig.dims.joints;
    let x = randn(2, rig.x_n.len(), 200.0);
    let u = randn(3, x.len(), 1.0);
    let phi = |x: &[f64]| {
        let mut w = vec![0.0; x.len()];
        rotate_to_world_forward(&rig.rot, x, j, &mut w);
        dot(&u, &w)
    };
    let mut dx = vec![0.0; x.len()];
    rotate_to_world_backward(&rig.rot, &u, j, &mut dx);
    assert_close("dX", &dx, &numeric_grad(&x, H, phi), FD);
}

#[test]
fn rotate_to_world_inverts_the_camera_rotation() {
    let rig = rig();
    let world = randn(4, rig.x_n.len(), 200.0);
    // X_ij = R_i Wworld: rotating back must give the world pose again.
    let mut x = vec![0.0; world.len()];
    for s in 0..rig.dims.samples() {
        for j in 0..rig.dims.joints {
            let e = (s * rig.dims.joints + j) * 3;
            x[e..e + 3].copy_from_slice(&loss_common::mat_vec(
                &rig.rot[s * 9..],
                [world[e], world[e + 1], world[e + 2]],
            ));
        }
    }
    let mut w = vec![0.0; x.len()];
    rotate_to_world_forward(&rig.rot, &x, rig.dims.joints, &mut w);
    assert_close("W", &w, &world, Tol { atol: 1e-9, rtol: 1e-12 });
}

#[test]
fn mean_pose_backward_matches_finite_differences() {
    let rig = rig();
    let w = randn(5, rig.x_n.len(), 200.0);
    let nb = rig.dims.frames * rig.dims.joints * 3;
    let u = randn(6, nb, 1.0);
    let phi = |w: &[f64]| {
        let mut wbar = vec![0.0; nb];
        mean_pose_forward(w, &rig.view_mask, rig.dims, &mut wbar);
        dot(&u, &wbar)
    };
    let mut dw = vec![0.0; w.len()];
    mean_pose_backward(&u, &rig.view_mask, rig.dims, &mut dw);
    assert_close("dW", &dw, &numeric_grad(&w, H, phi), FD);
}

#[test]
fn mean_pose_ignores_masked_views() {
    let rig = rig();
    let mut w = randn(5, rig.x_n.len(), 200.0);
    let nb = rig.dims.frames * rig.dims.joints * 3;
    let mut before = vec![0.0; nb];
    mean_pose_forward(&w, &rig.view_mask, rig.dims, &mut before);
    let masked = rig.view_mask.iter().position(|&m| m == 0.0).expect("the rig masks a view");
    let per = rig.dims.joints * 3;
    for e in &mut w[masked * per..(masked + 1) * per] {
        *e = f64::NAN;
    }
    let mut after = vec![0.0; nb];
    mean_pose_forward(&w, &rig.view_mask, rig.dims, &mut after);
    assert_close("Wbar with NaN in a masked view", &after, &before, Tol { atol: 0.0, rtol: 0.0 });
}

fn check_reproject(projection: Projection, min_depth: f64, wbar: &[f64], rig: &RandomBatch) {
    let nx = rig.dims.samples() * rig.dims.joints * 2;
    let u = randn(8, nx, 1.0);
    let phi = |wbar: &[f64]| {
        let mut xbar = vec![0.0; nx];
        reproject_forward(wbar, &rig.view(), projection, min_depth, &mut xbar);
        dot(&u, &xbar)
    };
    let mut dwbar = vec![0.0; wbar.len()];
    reproject_backward(&u, wbar, &rig.view(), projection, min_depth, &mut dwbar);
    assert_close(
        &format!("dWbar ({projection:?}, min depth {min_depth})"),
        &dwbar,
        &numeric_grad(wbar, H, phi),
        FD,
    );
}

#[test]
fn reproject_backward_matches_finite_differences_perspective() {
    let rig = rig();
    let wbar = randn(9, rig.dims.frames * rig.dims.joints * 3, 250.0);
    check_reproject(Projection::Perspective, 100.0, &wbar, &rig);
}

#[test]
fn reproject_backward_matches_finite_differences_orthographic() {
    let rig = rig();
    let wbar = randn(9, rig.dims.frames * rig.dims.joints * 3, 250.0);
    check_reproject(Projection::Orthographic, 100.0, &wbar, &rig);
}

#[test]
fn reproject_backward_matches_finite_differences_where_the_guard_clamps() {
    // With min_depth above every depth of the rig (~3.2 m), every point is clamped: the projection
    // is then (Y_x, Y_y) / min_depth, smooth, and its gradient has no depth term.
    let rig = rig();
    let wbar = randn(9, rig.dims.frames * rig.dims.joints * 3, 250.0);
    check_reproject(Projection::Perspective, 10_000.0, &wbar, &rig);
    check_reproject(Projection::Orthographic, 10_000.0, &wbar, &rig);
}

#[test]
fn orthographic_and_perspective_agree_at_the_root() {
    // At the root joint (Wbar = 0) the point's depth is the root's depth: both forms coincide.
    let rig = rig();
    let wbar = vec![0.0; rig.dims.frames * rig.dims.joints * 3];
    let nx = rig.dims.samples() * rig.dims.joints * 2;
    let (mut a, mut b) = (vec![0.0; nx], vec![0.0; nx]);
    reproject_forward(&wbar, &rig.view(), Projection::Perspective, 100.0, &mut a);
    reproject_forward(&wbar, &rig.view(), Projection::Orthographic, 100.0, &mut b);
    assert_close("xbar at the root", &b, &a, Tol { atol: 1e-9, rtol: 1e-12 });
}

#[test]
fn depth_guard_keeps_points_at_or_behind_the_camera_finite() {
    let mut rig = RandomBatch::random(11, 2, 3, 5);
    let d = rig.dims;
    // Put the cameras of frame 0 so that the root lies exactly on the image plane of view 0,
    // 1e-6 mm in front of view 1 and 500 mm behind view 2 (t_z cancels the root's depth).
    for (i, offset) in [0.0, 1e-6, -500.0].into_iter().enumerate() {
        let r = [rig.root[0], rig.root[1], rig.root[2]];
        let depth = loss_common::mat_vec(&rig.rot[i * 9..], r)[2];
        rig.trans[i * 3 + 2] = offset - depth;
    }
    let wbar = randn(12, d.frames * d.joints * 3, 250.0);
    for projection in [Projection::Perspective, Projection::Orthographic] {
        let nx = d.samples() * d.joints * 2;
        let mut xbar = vec![0.0; nx];
        reproject_forward(&wbar, &rig.view(), projection, 100.0, &mut xbar);
        assert!(xbar.iter().all(|v| v.is_finite()), "{projection:?}: xbar not finite: {xbar:?}");
        let u = randn(13, nx, 1.0);
        let mut dwbar = vec![0.0; wbar.len()];
        reproject_backward(&u, &wbar, &rig.view(), projection, 100.0, &mut dwbar);
        assert!(dwbar.iter().all(|v| v.is_finite()), "{projection:?}: dWbar not finite: {dwbar:?}");
        // Clamped points divide by min_depth: |p| <= |Y_xy| / 100 mm, so pixels stay bounded.
        let bound = 1e5;
        assert!(xbar.iter().all(|v| v.abs() < bound), "{projection:?}: xbar beyond {bound} px");
    }
    // And in f32, where a division by a tiny depth would overflow first.
    let f = |v: &[f64]| RandomBatch::f32s(v);
    let (rot, trans, intr, root, mask) =
        (f(&rig.rot), f(&rig.trans), f(&rig.intr), f(&rig.root), f(&rig.view_mask));
    let cams = Cameras { rot: &rot, trans: &trans, intr: &intr };
    // What the projection reads; the 2D and the 3D targets it does not.
    let (x2d, vis, target3d, target_w) = (&[], &[], &[], &[]);
    let b =
        LossBatch { dims: d, view_mask: &mask, x2d, vis, cams, root: &root, target3d, target_w };
    let wbar32 = f(&wbar);
    let mut xbar = vec![0.0f32; d.samples() * d.joints * 2];
    reproject_forward(&wbar32, &b, Projection::Perspective, 100.0f32, &mut xbar);
    assert!(xbar.iter().all(|v| v.is_finite()), "f32 xbar not finite");
}
