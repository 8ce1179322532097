//! The loss kernels on the GPU against `tests/golden/losses.json` (an independent PyTorch
//! implementation of the same formulas, in f64), every golden case under both supervisions, with
//! kernels built larger than the batch (only the leading part of each buffer is used).

mod common;
mod loss_common;
mod loss_gpu_common;

use loss_common::{assert_close_f32, golden, GoldenCase, Tol};
use loss_gpu_common::{f32s, max_abs, Losses};
use mvlift::gpu::buffers;
use mvlift::loss_config::{LossConfig, Supervision};

#[test]
fn golden_losses_match_on_the_gpu() {
    let Some(ctx) = common::test_context() else { return };
    let g = golden();
    let d = g.rig.dims;
    let n = d.samples() * d.joints * 3;
    let mut losses = Losses::new(ctx, d.frames + 3, d.views + 1, d.joints);
    buffers::upload(ctx, &losses.x_n, &f32s(&g.rig.x_n));
    for case in &g.cases {
        let c = GoldenCase::of(case);
        for supervision in [Supervision::Weak, Supervision::Strong] {
            let cfg = LossConfig {
                supervision,
                projection: c.projection,
                detach_mean: c.detach_mean,
                length_unit: c.length_unit,
                lambda: g.lambda as f32,
                delta: c.delta as f32,
                ..LossConfig::paper()
            };
            losses
                .k
                .write_batch(ctx, &g.rig.batch(), &f32s(&g.rig.mu), &f32s(&g.rig.sigma), &cfg)
                .unwrap();
            let (t, got) = losses.step(n);
            let name = format!("{} {supervision:?}", c.name);
            let want = |key: &str| case[key].as_f64().unwrap() as f32;
            let l = if supervision == Supervision::Weak { want("L") } else { want("L_S") };
            // As the CPU f32 golden check: pixel rounding dominates, ~1e-5 relative.
            assert_close_f32(
                &format!("{name}: terms"),
                &[t.l_m, t.l_r, t.l, t.l_s],
                &[want("L_M"), want("L_R"), l, want("L_S")],
                Tol { atol: 0.0, rtol: 2e-5 },
            );
            let key = if supervision == Supervision::Weak { "dL_dX" } else { "dL_S_dX" };
            let g_want = f32s(&loss_common::flat(&case[key]));
            // The CPU f32 path is off the f64 golden by up to 1.03e-5 of the largest gradient entry
            // (pixel rounding in the Huber derivatives); allow 3x that on the GPU.
            assert_close_f32(
                &format!("{name}: {key}"),
                &got,
                &g_want,
                Tol { atol: 3e-5 * max_abs(&g_want) as f64, rtol: 1e-4 },
            );
        }
    }
}
