//! Training steps recorded several to a submission (`gpu::backend::STEPS_PER_SUBMISSION`) train
//! exactly as steps submitted one by one: each step's batch and uniforms are staged apart and
//! copied in just before it, and any read submits what is recorded.

mod common;

use mvlift::backend::{AdamHyper, Backend};
use mvlift::check::random_batch::RandomBatch;
use mvlift::gpu::GpuBackend;
use mvlift::loss_config::{LossConfig, Supervision};
use mvlift::model::MlpSpec;

#[test]
fn steps_recorded_together_give_the_same_bits_as_steps_submitted_alone() {
    let Some(ctx) = common::gpu() else { return };
    let spec = MlpSpec {
        joints: 7,
        visibility_input: true,
        hidden: 37,
        blocks: 2,
        dropout: 0.5,
        window: 1,
    };
    let (frames, views) = (3, 5);
    // Different data every step, so that a step reading another's batch would show.
    let batches: Vec<_> = (0..11)
        .map(|i| RandomBatch::step_inputs(i, frames, views, spec.joints, true).unwrap())
        .collect();
    let run = |per_submission: usize| {
        let mut gpu = GpuBackend::new(ctx.clone(), &spec, frames * views, 3).unwrap();
        gpu.set_steps_per_submission(per_submission).unwrap();
        let (_, mu, sigma) = &batches[0];
        gpu.set_output_stats(mu, sigma).unwrap();
        let mut terms = Vec::new();
        for (i, (batch, _, _)) in batches.iter().enumerate() {
            let supervision = if i % 3 == 2 { Supervision::Strong } else { Supervision::Weak };
            let loss = LossConfig { supervision, ..LossConfig::paper() };
            let hp = AdamHyper { lr: 1e-3 * (1.0 + i as f32), ..AdamHyper::default() };
            gpu.train_step(batch, &loss, &hp, 7 + i as u32, i as u32).unwrap();
            // A read in the middle of a group submits what is recorded.
            if i == 4 {
                terms.push(gpu.last_losses().unwrap());
            }
        }
        terms.push(gpu.last_losses().unwrap());
        (gpu.params().unwrap(), gpu.bn_state().unwrap(), gpu.adam_state().unwrap(), terms)
    };
    let (one, eight) = (run(1), run(8));
    let same = |a: &[f32], b: &[f32]| a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
    assert!(same(&one.0, &eight.0), "parameters differ");
    assert!(same(&one.1, &eight.1), "batch-norm statistics differ");
    assert!(same(&one.2 .0, &eight.2 .0) && same(&one.2 .1, &eight.2 .1), "Adam moments differ");
    assert_eq!(one.2 .2, eight.2 .2, "Adam step count");
    assert_eq!(format!("{:?}", one.3), format!("{:?}", eight.3), "loss terms");
}
