//! The CPU losses: the golden values of `tests/golden/losses.json` (f64 and f32), every
//! backward against central differences in f64, and the properties the issue asks for.

#![allow(clippy::needless_range_loop)]

mod loss_common;

use loss_common::{
    assert_close, assert_close_f32, dot, flat, golden, numeric_grad, randn, Golden, GoldenCase,
    RandomBatch, Tol, HUBER_3D,
};
use mvlift::cpu::geometry::{self, Cameras, LossBatch, Real};
use mvlift::cpu::loss::*;
use mvlift::cpu::loss_step::*;
use mvlift::loss_config::LengthUnit;

// Central differences in f64 (see geometry_cpu.rs for the reasoning behind these numbers).
const FD: Tol = Tol { atol: 1e-8, rtol: 1e-6 };
const H: f64 = 1e-4;

/// [`FD`] for a 3D term in `h`'s unit: the term scales with `scale^2`, so does the absolute floor.
fn fd_3d(h: ScaledHuber<f64>) -> Tol {
    Tol { atol: FD.atol * h.scale * h.scale, rtol: FD.rtol }
}

fn case_settings<T: Real>(g: &Golden, case: &GoldenCase, supervision: Supervision) -> Settings<T> {
    Settings {
        supervision,
        projection: case.projection,
        lambda: T::from_f64(g.lambda),
        delta: T::from_f64(case.delta),
        length_scale: T::from_f64(case.length_unit.per_mm()),
        detach_mean: case.detach_mean,
        min_depth: T::from_f64(100.0),
    }
}

/// Runs every golden case through `loss_forward_backward`'s generic core in `T` and compares.
fn check_golden<T: Real>(value_tol: Tol, grad_tol: Tol) {
    let g = golden();
    let cast = |v: &[f64]| v.iter().map(|&x| T::from_f64(x)).collect::<Vec<T>>();
    let r = &g.rig;
    let (mask, x2d, vis, rot, trans, intr, root, tgt, tw) = (
        cast(&r.view_mask),
        cast(&r.x2d),
        cast(&r.vis),
        cast(&r.rot),
        cast(&r.trans),
        cast(&r.intr),
        cast(&r.root),
        cast(&r.target3d),
        cast(&r.target_w),
    );
    let b = LossBatch {
        dims: r.dims,
        view_mask: &mask,
        x2d: &x2d,
        vis: &vis,
        cams: Cameras { rot: &rot, trans: &trans, intr: &intr },
        root: &root,
        target3d: &tgt,
        target_w: &tw,
    };
    let (x_n, mu, sigma) = (cast(&r.x_n), cast(&r.mu), cast(&r.sigma));
    let back = |v: &[T]| v.iter().map(|x| x.as_f64()).collect::<Vec<f64>>();
    for case in &g.cases {
        let c = GoldenCase::of(case);
        let name = &c.name;
        let weak = case_settings::<T>(&g, &c, Supervision::Weak);
        let fwd = losses_forward(&weak, &b, &x_n, &mu, &sigma);
        let t = fwd.terms;
        let got = [t.l_m, t.l_r, t.l, t.l_s].map(|v| v.as_f64());
        let want = ["L_M", "L_R", "L", "L_S"].map(|k| case[k].as_f64().unwrap());
        assert_close(&format!("{name}: L_M, L_R, L, L_S"), &got, &want, value_tol);
        let dx = losses_backward(&weak, &b, &fwd, &sigma);
        assert_close(&format!("{name}: dL/dX"), &back(&dx), &flat(&case["dL_dX"]), grad_tol);
        let strong = case_settings::<T>(&g, &c, Supervision::Strong);
        let fwd = losses_forward(&strong, &b, &x_n, &mu, &sigma);
        assert_close(
            &format!("{name}: strong L"),
            &[fwd.terms.l.as_f64()],
            &[case["L_S"].as_f64().unwrap()],
            value_tol,
        );
        let dx = losses_backward(&strong, &b, &fwd, &sigma);
        assert_close(&format!("{name}: dL_S/dX"), &back(&dx), &flat(&case["dL_S_dX"]), grad_tol);
    }
}

#[test]
fn golden_losses_match_in_f64() {
    // The golden was made in float64 by an independent implementation: only summation order
    // differs, ~1e-15 relative; 1e-10 is the bar the brief sets. Gradients of ~1e-6 size need a
    // small absolute floor relative to the largest (~1e-2).
    check_golden::<f64>(Tol { atol: 0.0, rtol: 1e-10 }, Tol { atol: 1e-14, rtol: 1e-10 });
}

#[test]
fn golden_losses_match_in_f32() {
    // f32 inputs round to ~6e-8 relative; pixels ~1000 carry ~6e-5 px of rounding against
    // residuals of ~1.5 px, so the values lose ~2e-6 relative (measured). A gradient entry is a
    // Huber derivative, i.e. a residual known to ~ulp(1000 px): its error scales with the largest
    // entry (~1.6e-2), measured up to 1.03e-5 of it; the floor 3e-5 x 1.6e-2 = 5e-7 allows 3x that.
    check_golden::<f32>(Tol { atol: 0.0, rtol: 2e-5 }, Tol { atol: 5e-7, rtol: 1e-4 });
}

#[test]
fn huber_backward_matches_finite_differences() {
    // Residuals spread over both sides of delta (kinks are not hit by a random draw at h = 1e-4).
    let r = randn(21, 200, 2.0);
    let u = randn(22, 200, 1.0);
    for delta in [0.5, 1.0, 3.0] {
        let phi = |r: &[f64]| {
            let mut y = vec![0.0; r.len()];
            huber_forward(r, delta, &mut y);
            dot(&u, &y)
        };
        let mut dr = vec![0.0; r.len()];
        huber_backward(&r, &u, delta, &mut dr);
        assert_close(&format!("dr (delta {delta})"), &dr, &numeric_grad(&r, H, phi), FD);
    }
    assert_eq!(huber(0.5f64, 1.0), 0.125);
    assert_eq!(huber(-3.0f64, 1.0), 2.5);
    assert_eq!(huber_derivative(-3.0f64, 1.0), -1.0);
}

#[test]
fn consistency_backward_matches_finite_differences() {
    let rig = RandomBatch::random(23, 3, 4, 6);
    let d = rig.dims;
    let w = randn(24, rig.x_n.len(), 3.0); // mm-scale disagreement: both Huber branches
    let nb = d.frames * d.joints * 3;
    let mean = |w: &[f64]| {
        let mut wbar = vec![0.0; nb];
        geometry::mean_pose_forward(w, &rig.view_mask, d, &mut wbar);
        wbar
    };
    let dl_m = 0.7;
    for h in HUBER_3D {
        for detach_mean in [false, true] {
            let wbar0 = mean(&w);
            // detach_mean: the target is the mean of the unperturbed w, a constant.
            let phi = |wp: &[f64]| {
                let target = if detach_mean { wbar0.clone() } else { mean(wp) };
                dl_m * consistency_forward(wp, &target, &rig.view(), h)
            };
            let (mut dw, mut dwbar) = (vec![0.0; w.len()], vec![0.0; nb]);
            let b = rig.view();
            consistency_backward(dl_m, (&w, &wbar0), &b, h, detach_mean, &mut dw, &mut dwbar);
            geometry::mean_pose_backward(&dwbar, &rig.view_mask, d, &mut dw);
            let name = format!("dW ({h:?}, detach_mean {detach_mean})");
            assert_close(&name, &dw, &numeric_grad(&w, H, phi), fd_3d(h));
        }
    }
}

#[test]
fn reprojection_loss_backward_matches_finite_differences() {
    let rig = RandomBatch::random(25, 3, 4, 6);
    let xbar: Vec<f64> =
        rig.x2d.iter().zip(randn(26, rig.x2d.len(), 2.0)).map(|(x, n)| x + n).collect();
    let dl_r = 0.3;
    let phi = |xb: &[f64]| dl_r * reprojection_loss_forward(xb, &rig.view(), 1.0);
    let mut dxbar = vec![0.0; xbar.len()];
    reprojection_loss_backward(dl_r, &xbar, &rig.view(), 1.0, &mut dxbar);
    assert_close("dxbar", &dxbar, &numeric_grad(&xbar, H, phi), FD);
}

#[test]
fn strong_loss_backward_matches_finite_differences() {
    let rig = RandomBatch::random(27, 3, 4, 6);
    let x: Vec<f64> =
        rig.target3d.iter().zip(randn(28, rig.target3d.len(), 2.0)).map(|(t, n)| t + n).collect();
    for h in HUBER_3D {
        let phi = |x: &[f64]| 1.3 * strong_loss_forward(x, &rig.view(), h);
        let mut dx = vec![0.0; x.len()];
        strong_loss_backward(1.3, &x, &rig.view(), h, &mut dx);
        assert_close(&format!("dX ({h:?})"), &dx, &numeric_grad(&x, H, phi), fd_3d(h));
    }
}

/// The whole loss as a function of `x_n`, for finite differences; with `detach_mean` the
/// consistency target is the mean of `x_n0`'s poses, held fixed.
fn loss_of(cfg: &Settings<f64>, rig: &RandomBatch, x_n: &[f64], x_n0: &[f64]) -> f64 {
    let b = rig.view();
    let fwd = losses_forward(cfg, &b, x_n, &rig.mu, &rig.sigma);
    if cfg.supervision == Supervision::Strong || !cfg.detach_mean {
        return fwd.terms.l.as_f64();
    }
    let fwd0 = losses_forward(cfg, &b, x_n0, &rig.mu, &rig.sigma);
    let l_m = consistency_forward(&fwd.w, &fwd0.wbar, &b, cfg.huber_3d());
    total_forward(cfg.lambda, l_m, fwd.terms.l_r)
}

#[test]
fn loss_backward_matches_finite_differences_every_setting() {
    let rig = RandomBatch::random(29, 3, 4, 6);
    let b = rig.view();
    let units = [LengthUnit::Mm, LengthUnit::Cm];
    for (supervision, length_unit) in
        [Supervision::Weak, Supervision::Strong].into_iter().flat_map(|s| units.map(|u| (s, u)))
    {
        for projection in [Projection::Perspective, Projection::Orthographic] {
            for detach_mean in [false, true] {
                let cfg = Settings::<f64>::from_config(&LossConfig {
                    supervision,
                    projection,
                    detach_mean,
                    length_unit,
                    ..LossConfig::paper()
                });
                let fwd = losses_forward(&cfg, &b, &rig.x_n, &rig.mu, &rig.sigma);
                let dx_n = losses_backward(&cfg, &b, &fwd, &rig.sigma);
                // x_n is normalised (~1): a smaller step keeps the X it implies within ~1e-2 mm.
                let num = numeric_grad(&rig.x_n, 1e-6, |xn| loss_of(&cfg, &rig, xn, &rig.x_n));
                let name = format!("dL/dX_N ({supervision:?}, {length_unit:?}, {projection:?}, detach_mean {detach_mean})");
                // Step 1e-6 on values ~1: rounding ~1e-16 * L / 1e-6; relative 1e-5 with a floor.
                assert_close(&name, &dx_n, &num, Tol { atol: 1e-9, rtol: 1e-5 });
                assert!(dx_n.iter().any(|&g| g.abs() > 1e-6), "{name}: the gradient is all zero");
            }
        }
    }
}

#[test]
fn consistency_is_zero_when_every_view_sees_the_same_world_pose() {
    let mut rig = RandomBatch::random(31, 3, 4, 6);
    let d = rig.dims;
    // Make x_n exactly R_i P_f for one world pose P_f per frame.
    let world = randn(32, d.frames * d.joints * 3, 250.0);
    for s in 0..d.samples() {
        let f = s / d.views;
        for j in 0..d.joints {
            let e = (f * d.joints + j) * 3;
            let x = loss_common::mat_vec(&rig.rot[s * 9..], [world[e], world[e + 1], world[e + 2]]);
            for c in 0..3 {
                let k = j * 3 + c;
                rig.mu[k] = 0.0;
                rig.sigma[k] = 1.0;
                rig.x_n[(s * d.joints + j) * 3 + c] = x[c];
            }
        }
    }
    let cfg = Settings::<f64>::from_config(&LossConfig { lambda: 1.0, ..LossConfig::paper() });
    let fwd = losses_forward(&cfg, &rig.view(), &rig.x_n, &rig.mu, &rig.sigma);
    assert!(fwd.terms.l_m.abs() < 1e-20, "L_M = {}", fwd.terms.l_m);
    let dx_n = losses_backward(&cfg, &rig.view(), &fwd, &rig.sigma);
    assert!(
        dx_n.iter().all(|g| g.abs() < 1e-12),
        "lambda = 1 and L_M = 0 must give a zero gradient"
    );
    // And it is not zero by accident: perturb one view.
    rig.x_n[3] += 5.0;
    let fwd = losses_forward(&cfg, &rig.view(), &rig.x_n, &rig.mu, &rig.sigma);
    assert!(fwd.terms.l_m > 1e-3, "L_M = {} after a 5 mm disagreement", fwd.terms.l_m);
}

#[test]
fn reprojection_is_zero_when_the_mean_pose_projects_onto_the_input() {
    for projection in [Projection::Perspective, Projection::Orthographic] {
        let mut rig = RandomBatch::random(33, 3, 4, 6);
        let cfg = Settings::<f64>::from_config(&LossConfig {
            projection,
            lambda: 0.0,
            ..LossConfig::paper()
        });
        let fwd = losses_forward(&cfg, &rig.view(), &rig.x_n, &rig.mu, &rig.sigma);
        // Replace the detections of real views by the re-projection itself.
        for s in 0..rig.dims.samples() {
            if rig.view_mask[s] != 0.0 {
                let n = rig.dims.joints * 2;
                rig.x2d[s * n..(s + 1) * n].copy_from_slice(&fwd.xbar[s * n..(s + 1) * n]);
            }
        }
        let fwd = losses_forward(&cfg, &rig.view(), &rig.x_n, &rig.mu, &rig.sigma);
        assert_eq!(fwd.terms.l_r, 0.0, "{projection:?}");
        let dx_n = losses_backward(&cfg, &rig.view(), &fwd, &rig.sigma);
        assert!(
            dx_n.iter().all(|&g| g == 0.0),
            "{projection:?}: L_R = 0 at its minimum must give a zero gradient"
        );
    }
}

#[test]
fn masked_views_and_invisible_joints_get_zero_gradient() {
    let mut rig = RandomBatch::random(35, 3, 4, 6);
    let d = rig.dims;
    // Joint 4 of frame 0 invisible in every view (2D and 3D): with lambda = 0 only L_R drives it.
    for i in 0..d.views {
        rig.vis[i * d.joints + 4] = 0.0;
        rig.target_w[i * d.joints + 4] = 0.0;
    }
    for supervision in [Supervision::Weak, Supervision::Strong] {
        for projection in [Projection::Perspective, Projection::Orthographic] {
            let cfg = Settings::<f64>::from_config(&LossConfig {
                supervision,
                projection,
                lambda: 0.0,
                ..LossConfig::paper()
            });
            let fwd = losses_forward(&cfg, &rig.view(), &rig.x_n, &rig.mu, &rig.sigma);
            let dx_n = losses_backward(&cfg, &rig.view(), &fwd, &rig.sigma);
            let row = 3 * d.joints;
            for s in 0..d.samples() {
                if rig.view_mask[s] == 0.0 {
                    assert!(
                        dx_n[s * row..(s + 1) * row].iter().all(|&g| g == 0.0),
                        "masked view {s} has a gradient"
                    );
                }
            }
            for i in 0..d.views {
                let e = (i * d.joints + 4) * 3;
                assert_eq!(
                    &dx_n[e..e + 3],
                    &[0.0; 3],
                    "{supervision:?} {projection:?}: invisible joint, view {i}"
                );
            }
            assert!(dx_n.iter().any(|&g| g != 0.0), "the other joints do get a gradient");
        }
    }
    // Under lambda > 0 the consistency term still moves invisible joints, but masked views never.
    let cfg = Settings::<f64>::from_config(&LossConfig::paper());
    let fwd = losses_forward(&cfg, &rig.view(), &rig.x_n, &rig.mu, &rig.sigma);
    let dx_n = losses_backward(&cfg, &rig.view(), &fwd, &rig.sigma);
    let masked = rig.view_mask.iter().position(|&m| m == 0.0).unwrap();
    let row = 3 * d.joints;
    assert!(dx_n[masked * row..(masked + 1) * row].iter().all(|&g| g == 0.0));
}

#[test]
fn nan_in_masked_views_does_not_leak() {
    let rig = RandomBatch::random(37, 3, 4, 6);
    let mut dirty = rig.clone();
    let d = rig.dims;
    let masked = rig.view_mask.iter().position(|&m| m == 0.0).unwrap();
    for e in &mut dirty.x_n[masked * 3 * d.joints..(masked + 1) * 3 * d.joints] {
        *e = f64::NAN;
    }
    for e in &mut dirty.x2d[masked * 2 * d.joints..(masked + 1) * 2 * d.joints] {
        *e = f64::NAN;
    }
    for supervision in [Supervision::Weak, Supervision::Strong] {
        let cfg = Settings::<f64>::from_config(&LossConfig { supervision, ..LossConfig::paper() });
        let clean = losses_forward(&cfg, &rig.view(), &rig.x_n, &rig.mu, &rig.sigma);
        let fwd = losses_forward(&cfg, &dirty.view(), &dirty.x_n, &dirty.mu, &dirty.sigma);
        assert_eq!(fwd.terms, clean.terms);
        let g = losses_backward(&cfg, &dirty.view(), &fwd, &dirty.sigma);
        let g0 = losses_backward(&cfg, &rig.view(), &clean, &rig.sigma);
        assert_close("dX_N with NaN padding", &g, &g0, Tol { atol: 0.0, rtol: 0.0 });
    }
}

#[test]
fn permuting_the_views_of_a_frame_changes_nothing() {
    let rig = RandomBatch::random(39, 3, 4, 6);
    let d = rig.dims;
    let perm = [2usize, 0, 3, 1]; // new view i holds old view perm[i]
    let mut p = rig.clone();
    let per_view = |v: &[f64], dst: &mut Vec<f64>, k: usize| {
        for f in 0..d.frames {
            for i in 0..d.views {
                let (to, from) = ((f * d.views + i) * k, (f * d.views + perm[i]) * k);
                dst[to..to + k].copy_from_slice(&v[from..from + k]);
            }
        }
    };
    let j = d.joints;
    per_view(&rig.view_mask, &mut p.view_mask, 1);
    per_view(&rig.x2d, &mut p.x2d, 2 * j);
    per_view(&rig.vis, &mut p.vis, j);
    per_view(&rig.rot, &mut p.rot, 9);
    per_view(&rig.trans, &mut p.trans, 3);
    per_view(&rig.intr, &mut p.intr, 9);
    per_view(&rig.target3d, &mut p.target3d, 3 * j);
    per_view(&rig.target_w, &mut p.target_w, j);
    per_view(&rig.x_n, &mut p.x_n, 3 * j);
    for supervision in [Supervision::Weak, Supervision::Strong] {
        for detach_mean in [false, true] {
            let cfg = Settings::<f64>::from_config(&LossConfig {
                supervision,
                detach_mean,
                ..LossConfig::paper()
            });
            let a = losses_forward(&cfg, &rig.view(), &rig.x_n, &rig.mu, &rig.sigma);
            let b = losses_forward(&cfg, &p.view(), &p.x_n, &p.mu, &p.sigma);
            let t = |t: LossTerms<f64>| vec![t.l_m, t.l_r, t.l, t.l_s];
            // Only the order of the sums over views changes: rounding, ~1e-16 relative.
            assert_close(
                "terms after permuting views",
                &t(b.terms),
                &t(a.terms),
                Tol { atol: 0.0, rtol: 1e-13 },
            );
            let ga = losses_backward(&cfg, &rig.view(), &a, &rig.sigma);
            let gb = losses_backward(&cfg, &p.view(), &b, &p.sigma);
            let mut ga_perm = ga.clone();
            per_view(&ga, &mut ga_perm, 3 * j);
            assert_close(
                "dX_N after permuting views",
                &gb,
                &ga_perm,
                Tol { atol: 1e-18, rtol: 1e-11 },
            );
        }
    }
}

#[test]
fn nothing_visible_gives_zero_loss_and_zero_gradient() {
    let mut rig = RandomBatch::random(41, 2, 3, 5);
    rig.vis.iter_mut().for_each(|v| *v = 0.0);
    rig.target_w.iter_mut().for_each(|v| *v = 0.0);
    rig.view_mask.iter_mut().for_each(|v| *v = 0.0);
    for supervision in [Supervision::Weak, Supervision::Strong] {
        let cfg = Settings::<f64>::from_config(&LossConfig { supervision, ..LossConfig::paper() });
        let fwd = losses_forward(&cfg, &rig.view(), &rig.x_n, &rig.mu, &rig.sigma);
        assert_eq!(fwd.terms, LossTerms { l_m: 0.0, l_r: 0.0, l: 0.0, l_s: 0.0 });
        let g = losses_backward(&cfg, &rig.view(), &fwd, &rig.sigma);
        assert!(g.iter().all(|&v| v == 0.0));
    }
}

#[test]
fn behind_the_camera_the_loss_stays_finite() {
    let mut rig = RandomBatch::random(43, 2, 3, 5);
    // View 0 of frame 0: move the camera so the root sits 300 mm behind it.
    let r = [rig.root[0], rig.root[1], rig.root[2]];
    rig.trans[2] = -300.0 - loss_common::mat_vec(&rig.rot, r)[2];
    let batch = rig.batch();
    let (x_n, mu, sigma) =
        (RandomBatch::f32s(&rig.x_n), RandomBatch::f32s(&rig.mu), RandomBatch::f32s(&rig.sigma));
    for projection in [Projection::Perspective, Projection::Orthographic] {
        let cfg = LossConfig { projection, ..LossConfig::paper() };
        let (t, g) = loss_forward_backward(&cfg, &batch, &x_n, &mu, &sigma).unwrap();
        assert!([t.l_m, t.l_r, t.l, t.l_s].iter().all(|v| v.is_finite()), "{projection:?}: {t:?}");
        assert!(g.iter().all(|v| v.is_finite()), "{projection:?}: non-finite gradient");
    }
}

#[test]
fn f32_api_agrees_with_f64_core() {
    let rig = RandomBatch::random(45, 3, 4, 6);
    let cfg = LossConfig::paper();
    let (t, g) = loss_forward_backward(
        &cfg,
        &rig.batch(),
        &RandomBatch::f32s(&rig.x_n),
        &RandomBatch::f32s(&rig.mu),
        &RandomBatch::f32s(&rig.sigma),
    )
    .unwrap();
    let settings = Settings::<f64>::from_config(&cfg);
    let fwd = losses_forward(&settings, &rig.view(), &rig.x_n, &rig.mu, &rig.sigma);
    let g64 = losses_backward(&settings, &rig.view(), &fwd, &rig.sigma);
    // f32 rounding of pixel-scale inputs, as for the golden f32 check.
    assert_close(
        "terms f32 vs f64",
        &[t.l_m, t.l_r, t.l, t.l_s].map(|v| v as f64),
        &[fwd.terms.l_m, fwd.terms.l_r, fwd.terms.l, fwd.terms.l_s],
        Tol { atol: 0.0, rtol: 2e-5 },
    );
    let gmax = g64.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    // A gradient entry is a Huber derivative, i.e. a residual (mm or px) that f32 knows to ~ulp(250 mm)
    // ~ 3e-5 mm, scaled by sigma (~200): errors scale with the largest entry, not with each entry.
    assert_close_f32(
        "dX_N f32 vs f64",
        &g,
        &RandomBatch::f32s(&g64),
        Tol { atol: 1e-4 * gmax, rtol: 1e-4 },
    );
}

#[test]
fn bad_sizes_are_errors_that_name_the_tensor() {
    let rig = RandomBatch::random(47, 2, 3, 5);
    let mut batch = rig.batch();
    let (x_n, mu, sigma) =
        (RandomBatch::f32s(&rig.x_n), RandomBatch::f32s(&rig.mu), RandomBatch::f32s(&rig.sigma));
    let cfg = LossConfig::paper();
    batch.vis.pop();
    let msg = loss_forward_backward(&cfg, &batch, &x_n, &mu, &sigma).unwrap_err().to_string();
    assert!(msg.contains("batch.vis"), "{msg}");
    let batch = rig.batch();
    let msg = loss_forward_backward(&cfg, &batch, &x_n[1..], &mu, &sigma).unwrap_err().to_string();
    assert!(msg.contains("x_n"), "{msg}");
    let msg = loss_forward_backward(&cfg, &batch, &x_n, &mu[1..], &sigma).unwrap_err().to_string();
    assert!(msg.contains("mu_X"), "{msg}");
    let mut no_targets = rig.batch();
    no_targets.target3d.clear();
    no_targets.target_w.clear();
    assert!(
        loss_forward_backward(&cfg, &no_targets, &x_n, &mu, &sigma).is_ok(),
        "weak supervision needs no 3D targets"
    );
    let strong = LossConfig { supervision: Supervision::Strong, ..cfg };
    let msg =
        loss_forward_backward(&strong, &no_targets, &x_n, &mu, &sigma).unwrap_err().to_string();
    assert!(msg.contains("target3d"), "{msg}");
    let bad_cfg = LossConfig { delta: -1.0, ..cfg };
    assert!(loss_forward_backward(&bad_cfg, &batch, &x_n, &mu, &sigma)
        .unwrap_err()
        .to_string()
        .contains("loss.delta"));
}
