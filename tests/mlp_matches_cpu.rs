//! The whole network on the GPU against the CPU reference: forward (training, with every row
//! real and with padding views, and evaluation), every parameter gradient, and five Adam steps
//! from one seed.

mod common;

use common::{gpu, uniform};
use mvlift::backend::{AdamHyper, Backend, Mode, StepParts};
use mvlift::cpu::CpuBackend;
use mvlift::gpu::GpuBackend;
use mvlift::model::MlpSpec;
use mvlift::tolerance::{assert_close, compare, Tolerance};

const ROWS: usize = 37;

fn spec() -> MlpSpec {
    // 13 joints with visibility flags: input 39, output 39; width 67: no size is a tile multiple.
    MlpSpec { joints: 13, visibility_input: true, hidden: 67, blocks: 2, dropout: 0.2, window: 1 }
}

fn max_abs(v: &[f32]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs() as f64))
}

/// Six layers of f32 products, each with its own summation order, then batch norms that rescale:
/// relative errors of ~1e-5 per layer add up; 1e-3 relative plus 1e-4 of the tensor's largest
/// value absolute (for elements near zero) leaves a margin of ~10x over what we observe.
fn deep(want: &[f32]) -> Tolerance {
    Tolerance::new(1e-4 * max_abs(want), 1e-3)
}

#[test]
fn mlp_forward_backward_matches_cpu() {
    let Some(ctx) = gpu() else { return };
    let spec = spec();
    let mut gpu = GpuBackend::new(ctx, &spec, ROWS, 7).unwrap();
    let mut cpu = CpuBackend::new(&spec, ROWS, 7).unwrap();
    assert_eq!(cpu.params().unwrap(), gpu.params().unwrap(), "same seed, same initial parameters");

    let input = uniform(1, ROWS * spec.in_dim(), -2.0, 2.0);
    let dout = uniform(2, ROWS * spec.out_dim(), -1.0, 1.0);
    let mode = Mode::Train { seed: 99, step: 5 };
    // Frames of 4 views with the last view of every third frame padding (and the output
    // gradient nonzero there too).
    let padded: Vec<f32> = (0..ROWS).map(|b| if b % 12 == 11 { 0.0 } else { 1.0 }).collect();
    for (what, row_mask) in [("train", None), ("train, padding views", Some(&padded[..]))] {
        for b in [&mut cpu as &mut dyn StepParts, &mut gpu] {
            b.forward_masked(&input, ROWS, mode, row_mask).unwrap();
            b.backward(&dout).unwrap();
        }
        let want = cpu.output().unwrap();
        assert_close(&format!("output ({what})"), &gpu.output().unwrap(), &want, deep(&want));
        let (gc, gg) = (cpu.grads().unwrap(), gpu.grads().unwrap());
        let layout = spec.param_layout().layout;
        for t in &layout.tensors {
            let want = &gc[t.range()];
            assert_close(&format!("d{} ({what})", t.name), &gg[t.range()], want, deep(want));
        }
        let (sc, sg) = (cpu.bn_state().unwrap(), gpu.bn_state().unwrap());
        assert_close(&format!("bn running stats ({what})"), &sg, &sc, Tolerance::new(1e-5, 1e-5));
    }

    for b in [&mut cpu as &mut dyn StepParts, &mut gpu] {
        b.forward(&input, ROWS, Mode::Eval).unwrap();
    }
    let want = cpu.output().unwrap();
    assert_close("output (eval)", &gpu.output().unwrap(), &want, deep(&want));
}

#[test]
fn mlp_five_adam_steps_match_cpu() {
    let Some(ctx) = gpu() else { return };
    let spec = spec();
    let mut gpu = GpuBackend::new(ctx, &spec, ROWS, 11).unwrap();
    let mut cpu = CpuBackend::new(&spec, ROWS, 11).unwrap();
    let hp = AdamHyper { lr: 1e-3, weight_decay: 1e-4, ..AdamHyper::default() };
    let steps = 5;
    for step in 0..steps {
        // A smaller last batch exercises a second dispatch plan.
        let rows = if step == steps - 1 { 23 } else { ROWS };
        let input = uniform(100 + step as u64, rows * spec.in_dim(), -2.0, 2.0);
        let dout = uniform(200 + step as u64, rows * spec.out_dim(), -1.0, 1.0);
        for b in [&mut cpu as &mut dyn StepParts, &mut gpu] {
            b.forward(&input, rows, Mode::Train { seed: 3, step: step as u32 }).unwrap();
            b.backward(&dout).unwrap();
            b.adam_step(&hp).unwrap();
        }
    }
    let (pc, pg) = (cpu.params().unwrap(), gpu.params().unwrap());
    let pl = spec.param_layout();
    for t in &pl.layout.tensors {
        // Adam's step is lr * m / sqrt(v): a gradient error of ~1e-3 relative moves a parameter
        // by ~1e-3 lr per step, so parameters agree to ~1e-6 absolute after five steps.
        let c = compare(&t.name, &pg[t.range()], &pc[t.range()], Tolerance::new(2e-5, 1e-4));
        assert!(c.ok(), "after {steps} Adam steps: {c}");
    }
    let (mc, vc, tc) = cpu.adam_state().unwrap();
    let (mg, vg, tg) = gpu.adam_state().unwrap();
    assert_eq!(tc, tg);
    assert_eq!(tc, steps as u32);
    for t in &pl.layout.tensors {
        // The moments are running averages of the gradients: the gradients' tolerance.
        assert_close(
            &format!("adam.m {}", t.name),
            &mg[t.range()],
            &mc[t.range()],
            deep(&mc[t.range()]),
        );
        assert_close(
            &format!("adam.v {}", t.name),
            &vg[t.range()],
            &vc[t.range()],
            deep(&vc[t.range()]),
        );
    }
    assert_close(
        "bn running stats",
        &gpu.bn_state().unwrap(),
        &cpu.bn_state().unwrap(),
        Tolerance::new(1e-5, 1e-4),
    );
}
