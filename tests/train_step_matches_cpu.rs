//! Whole training steps — network forward, un-normalisation, geometry, losses, backward, Adam — on
//! the GPU (one submission each) against the CPU reference: three weak steps under each
//! projection and three strong steps, comparing the loss terms of every step and every parameter
//! tensor at the end. The batch has padding views, so the batch norms' statistics over the real
//! views are compared too.

mod common;
#[path = "loss_common/mod.rs"]
mod loss_common;

use common::{gpu, uniform};
use loss_common::RandomBatch;
use mvlift::backend::{AdamHyper, Backend};
use mvlift::cpu::CpuBackend;
use mvlift::gpu::GpuBackend;
use mvlift::loss_config::{LossConfig, Projection, Supervision};
use mvlift::model::MlpSpec;
use mvlift::tolerance::{assert_close, Tolerance};

const F: usize = 3;
const V: usize = 5;
const J: usize = 7;

fn run(supervision: Supervision, projection: Projection, detach_mean: bool) {
    let Some(ctx) = gpu() else { return };
    run_on(ctx, supervision, projection, detach_mean, false);
}

fn run_on(
    ctx: std::sync::Arc<mvlift::gpu::Context>,
    supervision: Supervision,
    projection: Projection,
    detach_mean: bool,
    frozen: bool,
) {
    let spec = MlpSpec {
        joints: J,
        visibility_input: false,
        hidden: 40,
        blocks: 2,
        dropout: 0.1,
        window: 1,
    };
    let rig = RandomBatch::random(17, F, V, J);
    let mut batch = rig.batch();
    // Nonzero input on the padding views too: they must stay out of the batch norms' statistics.
    batch.input = uniform(5, F * V * spec.in_dim(), -2.0, 2.0);
    assert!(
        batch.view_mask.contains(&0.0),
        "the rig pads a view (the last of every odd frame), so the row mask is exercised"
    );
    let (mu, sigma) = (RandomBatch::f32s(&rig.mu), RandomBatch::f32s(&rig.sigma));
    let loss = LossConfig { supervision, projection, detach_mean, ..LossConfig::paper() };
    let hp = AdamHyper { lr: 1e-3, weight_decay: 1e-4, ..AdamHyper::default() };
    let mut cpu = CpuBackend::new(&spec, F * V, 9).unwrap();
    let mut gpu = GpuBackend::new(ctx, &spec, F * V, 9).unwrap();
    let what =
        format!("{supervision:?}/{projection:?}/detach {detach_mean}/frozen batch norm {frozen}");
    // Frozen: batch norm at running statistics of their own (means near 0, variances near 1),
    // the same on both backends; the steps must leave them as they are.
    let running: Vec<f32> = uniform(11, spec.state_layout().total, 0.5, 1.5);
    if frozen {
        for b in [&mut cpu as &mut dyn Backend, &mut gpu] {
            b.set_frozen_batchnorm(true);
            b.set_bn_state(&running).unwrap();
        }
    }
    for step in 0..3 {
        for b in [&mut cpu as &mut dyn Backend, &mut gpu] {
            b.set_output_stats(&mu, &sigma).unwrap();
            b.train_step(&batch, &loss, &hp, 4, step).unwrap();
        }
        let (lc, lg) = (cpu.last_losses().unwrap(), gpu.last_losses().unwrap());
        // Loss values are means over O(100) Huber terms of O(100) mm / px residuals computed
        // through the network: 1e-4 relative covers the f32 network differences (~1e-5 per layer).
        let tol = Tolerance::new(1e-4, 1e-4);
        assert_close(
            &format!("{what} step {step} losses [l_m, l_r, l, l_s]"),
            &[lg.l_m, lg.l_r, lg.l, lg.l_s],
            &[lc.l_m, lc.l_r, lc.l, lc.l_s],
            tol,
        );
        assert!(lc.l.is_finite() && lc.l > 0.0, "{what}: loss {}", lc.l);
    }
    let (pc, pg) = (cpu.params().unwrap(), gpu.params().unwrap());
    for t in &spec.param_layout().layout.tensors {
        // Three Adam steps of lr = 1e-3 from identical parameters: gradient differences of ~1e-3
        // relative move parameters by ~1e-6; 2e-5 absolute + 1e-4 relative leaves a margin.
        assert_close(
            &format!("{what}: {}", t.name),
            &pg[t.range()],
            &pc[t.range()],
            Tolerance::new(2e-5, 1e-4),
        );
    }
    assert_close(
        &format!("{what}: bn state"),
        &gpu.bn_state().unwrap(),
        &cpu.bn_state().unwrap(),
        Tolerance::new(1e-5, 1e-4),
    );
    if frozen {
        assert!(
            cpu.bn_state().unwrap() == running && gpu.bn_state().unwrap() == running,
            "{what}: the running statistics moved"
        );
    }
}

#[test]
fn three_weak_steps_with_frozen_batchnorm_match_cpu() {
    let Some(ctx) = gpu() else { return };
    run_on(ctx.clone(), Supervision::Weak, Projection::Perspective, false, true);
    run_on(ctx, Supervision::Strong, Projection::Perspective, false, true);
}

#[test]
fn three_weak_steps_perspective_match_cpu() {
    run(Supervision::Weak, Projection::Perspective, false);
}

#[test]
fn three_weak_steps_orthographic_detached_match_cpu() {
    run(Supervision::Weak, Projection::Orthographic, true);
}

#[test]
fn three_strong_steps_match_cpu() {
    run(Supervision::Strong, Projection::Perspective, false);
}
