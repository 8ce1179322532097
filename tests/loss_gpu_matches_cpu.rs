//! The loss kernels on the GPU (`loss_forward_backward`, then `reduce_terms`) against their CPU
//! twin `cpu::loss_step::loss_forward_backward`: the terms and dL/dX_N in every setting
//! (supervision, projection, `detach_mean`, length unit), without 3D targets, with NaN in padding
//! views and points on or behind a camera; and `reduce_terms` alone against an f64 sum. GPU tests
//! need an adapter (`common::test_context`; with CI=true a missing one is a failure).

mod common;
mod loss_common;
mod loss_gpu_common;

use common::ops::{run_once, Data};
use loss_common::{assert_close_f32, randn, RandomBatch, Tol};
use loss_gpu_common::{f32s, max_abs, setup, F, J, PAIRS, V};
use mvlift::cpu::loss_step::loss_forward_backward;
use mvlift::gpu::kernels::loss::{LossParams, ReduceTerms};
use mvlift::gpu::kernels::KernelId;
use mvlift::loss_config::{LengthUnit, LossConfig, LossTerms, Projection, Supervision};

/// A reduced loss is a sum of ~2000 positive terms: f32 summation in a different order costs
/// ~1e-6 relative.
const LOSS: Tol = Tol { atol: 1e-7, rtol: 1e-5 };

/// The whole chain (un-normalise, rotate, mean, project, back) in f32 on both sides; sigma ~200
/// multiplies the Huber derivatives, so errors scale with the largest entry.
fn dx_n_tol(want: &[f32]) -> Tol {
    Tol { atol: 1e-4 * max_abs(want) as f64, rtol: 1e-4 }
}

fn terms(t: LossTerms) -> [f32; 4] {
    [t.l_m, t.l_r, t.l, t.l_s]
}

/// The units the parity tests run in: the default and one that rescales the 3D terms.
const UNITS: [LengthUnit; 2] = [LengthUnit::Mm, LengthUnit::Cm];

#[test]
fn loss_forward_backward_matches_cpu_every_setting() {
    for (supervision, length_unit) in
        [Supervision::Weak, Supervision::Strong].into_iter().flat_map(|s| UNITS.map(|u| (s, u)))
    {
        for projection in [Projection::Perspective, Projection::Orthographic] {
            for detach_mean in [false, true] {
                let cfg = LossConfig {
                    supervision,
                    projection,
                    detach_mean,
                    length_unit,
                    ..LossConfig::paper()
                };
                let Some(t) = setup(34, &cfg) else { return };
                // Garbage in the previous gradient: the kernel must write it, not accumulate onto it.
                t.put_dx_n(&f32s(&randn(35, PAIRS * 3, 10.0)));
                let (got, dx_n) = t.step();
                let (want, g_cpu) = loss_forward_backward(
                    &cfg,
                    &t.rig.batch(),
                    &f32s(&t.rig.x_n),
                    &f32s(&t.rig.mu),
                    &f32s(&t.rig.sigma),
                )
                .unwrap();
                let name = format!(
                    "{supervision:?} {length_unit:?} {projection:?} detach_mean {detach_mean}"
                );
                assert_close_f32(&format!("terms ({name})"), &terms(got), &terms(want), LOSS);
                assert_close_f32(&format!("dX_N ({name})"), &dx_n, &g_cpu, dx_n_tol(&g_cpu));
                let row = 3 * J;
                for s in 0..F * V {
                    if t.rig.view_mask[s] == 0.0 {
                        assert!(
                            dx_n[s * row..(s + 1) * row].iter().all(|&g| g == 0.0),
                            "{name}: masked view {s} has a gradient"
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn weak_batch_without_3d_targets_matches_cpu() {
    let cfg = LossConfig::paper();
    let Some(mut t) = setup(40, &cfg) else { return };
    let mut batch = t.rig.batch();
    batch.target3d.clear();
    batch.target_w.clear();
    let ctx = t.ctx();
    t.losses.k.write_batch(ctx, &batch, &f32s(&t.rig.mu), &f32s(&t.rig.sigma), &cfg).unwrap();
    let (got, dx_n) = t.step();
    let (want, g_cpu) = loss_forward_backward(
        &cfg,
        &batch,
        &f32s(&t.rig.x_n),
        &f32s(&t.rig.mu),
        &f32s(&t.rig.sigma),
    )
    .unwrap();
    assert_eq!(got.l_s, 0.0, "no targets: L_S is 0");
    assert_close_f32("terms", &terms(got)[..3], &terms(want)[..3], LOSS);
    assert_close_f32("dX_N", &dx_n, &g_cpu, dx_n_tol(&g_cpu));
}

/// A rig whose frame-0 cameras see the root on the image plane (view 0), 1 mm in front (view 1)
/// and 500 mm behind (view 2): the depth guard's cases.
fn guard_rig(rig: &mut RandomBatch) {
    for (i, offset) in [0.0, 1.0, -500.0].into_iter().enumerate() {
        let r = [rig.root[0], rig.root[1], rig.root[2]];
        rig.trans[i * 3 + 2] = offset - loss_common::mat_vec(&rig.rot[i * 9..], r)[2];
    }
}

#[test]
fn points_on_or_behind_a_camera_match_cpu_in_both_projections() {
    for projection in [Projection::Perspective, Projection::Orthographic] {
        let cfg = LossConfig { projection, ..LossConfig::paper() };
        let Some(mut t) = setup(15, &cfg) else { return };
        guard_rig(&mut t.rig);
        let ctx = t.ctx();
        t.losses
            .k
            .write_batch(ctx, &t.rig.batch(), &f32s(&t.rig.mu), &f32s(&t.rig.sigma), &cfg)
            .unwrap();
        let (got, dx_n) = t.step();
        assert!(dx_n.iter().all(|v| v.is_finite()), "{projection:?}: non-finite gradient");
        let (want, g_cpu) = loss_forward_backward(
            &cfg,
            &t.rig.batch(),
            &f32s(&t.rig.x_n),
            &f32s(&t.rig.mu),
            &f32s(&t.rig.sigma),
        )
        .unwrap();
        // A clamped point divides by min_depth and lands ~1e4 px out: relative tolerances cover it.
        assert_close_f32(&format!("terms ({projection:?})"), &terms(got), &terms(want), LOSS);
        assert_close_f32(&format!("dX_N ({projection:?})"), &dx_n, &g_cpu, dx_n_tol(&g_cpu));
    }
}

#[test]
fn nan_padding_and_points_behind_cameras_stay_out_of_the_gpu_loss() {
    let cfg = LossConfig::paper();
    let Some(mut t) = setup(37, &cfg) else { return };
    guard_rig(&mut t.rig);
    let masked = t.rig.view_mask.iter().position(|&m| m == 0.0).unwrap();
    let mut x_n = f32s(&t.rig.x_n);
    x_n[masked * 3 * J..(masked + 1) * 3 * J].iter_mut().for_each(|v| *v = f32::NAN);
    let mut batch = t.rig.batch();
    batch.x2d[masked * 2 * J..(masked + 1) * 2 * J].iter_mut().for_each(|v| *v = f32::NAN);
    let ctx = t.ctx();
    t.losses.k.write_batch(ctx, &batch, &f32s(&t.rig.mu), &f32s(&t.rig.sigma), &cfg).unwrap();
    t.put_x_n(&x_n);
    let (got, dx_n) = t.step();
    assert!(terms(got).iter().all(|v| v.is_finite()), "{got:?}");
    assert!(dx_n.iter().all(|v| v.is_finite()), "non-finite gradient");
    let (want, _) =
        loss_forward_backward(&cfg, &batch, &x_n, &f32s(&t.rig.mu), &f32s(&t.rig.sigma)).unwrap();
    assert_close_f32("terms", &terms(got)[..3], &terms(want)[..3], LOSS);
}

#[test]
fn reduce_terms_matches_cpu() {
    let Some(t) = setup(25, &LossConfig::paper()) else { return };
    // Counts of the order of the rig's (about 500 terms per row).
    let p = LossParams {
        frames: F as u32,
        views: V as u32,
        joints: J as u32,
        lambda: 0.37,
        inv_n_m: 1.0 / 611.0,
        inv_n_r: 1.0 / 577.0,
        inv_n_s: 1.0 / 590.0,
        ..bytemuck::Zeroable::zeroed()
    };
    let partial = f32s(&randn(26, 3 * PAIRS, 1.0)).iter().map(|v| v.abs()).collect::<Vec<f32>>();
    let kernel = KernelId::ReduceTerms.build(t.ctx()).unwrap();
    let run = |p: &LossParams| {
        let ctx = t.ctx();
        let (params, partial_in) = (Data::uniform(ctx, p), Data::new(ctx, &partial));
        let terms = Data::new(ctx, &[0.0; 4]);
        let b = ReduceTerms {
            params: params.bind(),
            partial_in: partial_in.bind(),
            terms: terms.bind(),
        };
        run_once(ctx, &kernel, &b.resources(), [1, 1, 1]).unwrap();
        terms.read(ctx)
    };
    let terms = run(&p);
    let sum =
        |row: usize| partial[row * PAIRS..(row + 1) * PAIRS].iter().map(|&v| v as f64).sum::<f64>();
    let (l_m, l_r, l_s) =
        (sum(0) * p.inv_n_m as f64, sum(1) * p.inv_n_r as f64, sum(2) * p.inv_n_s as f64);
    let l = p.lambda as f64 * l_m + (1.0 - p.lambda as f64) * l_r;
    assert_close_f32("terms", &terms, &[l_m, l_r, l, l_s].map(|v| v as f32), LOSS);
    // The strong step's total is L_S.
    let strong = LossParams { supervision: 1, ..p };
    assert_close_f32("strong total", &run(&strong)[2..3], &[l_s as f32], LOSS);
}
