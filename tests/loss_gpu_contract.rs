//! What the loss kernels promise beyond the maths: they refuse what they cannot run, saying why (a
//! record before any batch, a batch larger than they were built for, caller buffers too small
//! for their capacity, a zero size), and a step run twice gives the same bits (no float atomics).

mod common;
mod loss_common;
mod loss_gpu_common;

use loss_common::RandomBatch;
use loss_gpu_common::{f32s, kernels, setup, Losses, J};
use mvlift::gpu::buffers;
use mvlift::gpu::loss::LossKernels;
use mvlift::loss_config::LossConfig;
use mvlift::Error;

#[test]
fn out_of_order_oversized_and_undersized_are_errors() {
    let Some(ctx) = common::test_context() else { return };
    let mut l = Losses::new(ctx, 2, 3, J);
    let mut enc = ctx.device.create_command_encoder(&Default::default());
    let err =
        l.k.record(kernels(ctx), &mut enc.begin_compute_pass(&Default::default())).unwrap_err();
    assert!(
        matches!(err, Error::CallOrder { .. }) && err.to_string().contains("write_batch first"),
        "{err}"
    );
    let rig = RandomBatch::random(38, 3, 3, J);
    let err =
        l.k.write_batch(ctx, &rig.batch(), &f32s(&rig.mu), &f32s(&rig.sigma), &LossConfig::paper())
            .unwrap_err();
    assert!(err.to_string().contains("F=3"), "{err}");
    let rig = RandomBatch::random(39, 2, 3, J);
    l.k.write_batch(ctx, &rig.batch(), &f32s(&rig.mu), &f32s(&rig.sigma), &LossConfig::paper())
        .unwrap();
    let small = buffers::storage(ctx, "small", 10);
    let err =
        LossKernels::new(ctx, kernels(ctx), 2, 3, J, &small, &l.dx_n).err().expect("x_n too small");
    assert!(err.to_string().contains("x_n"), "{err}");
    let err =
        LossKernels::new(ctx, kernels(ctx), 2, 3, J, &l.x_n, &small).err().expect("dx_n too small");
    assert!(err.to_string().contains("dx_n"), "{err}");
    assert!(LossKernels::new(ctx, kernels(ctx), 0, 3, J, &l.x_n, &l.dx_n).is_err());
}

#[test]
fn loss_step_is_deterministic() {
    let Some(t) = setup(36, &LossConfig::paper()) else { return };
    let (a, ga) = t.step();
    let (b, gb) = t.step();
    assert_eq!(a, b, "two runs of the same step must give the same bits (no float atomics)");
    assert_eq!(ga, gb);
}
