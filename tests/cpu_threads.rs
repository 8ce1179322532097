//! The CPU backend gives the same parameters bit for bit on 1 and on 2 threads: its ops are split
//! over threads only as blocks of whole output rows (`cpu::par`), never as partial sums, so the
//! thread count cannot change a rounding. A few weak and strong steps are trained from the same
//! seed on both counts and every parameter, Adam moment, batch-norm statistic and loss compared.

use mvlift::backend::{AdamHyper, Backend};
use mvlift::check::random_batch::RandomBatch;
use mvlift::cpu::par::block_count;
use mvlift::cpu::CpuBackend;
use mvlift::loss_config::{LossConfig, Supervision};
use mvlift::model::MlpSpec;

/// Width 512 and 8 x 16 = 128 rows: the matrix products and the batch norms' normalisation are
/// above the split threshold, so 2 threads really cut them (checked below).
const HIDDEN: usize = 512;
const FRAMES: usize = 8;
const VIEWS: usize = 16;
const STEPS: u32 = 4;

/// Everything a step changes: parameters, Adam's m and v, the batch-norm state, and the losses.
type Changed = (Vec<f32>, Vec<f32>, Vec<f32>, Vec<f32>, Vec<f32>);

/// The network both thread counts train.
fn spec() -> MlpSpec {
    MlpSpec {
        joints: 18,
        visibility_input: true,
        hidden: HIDDEN,
        blocks: 2,
        dropout: 0.3,
        window: 1,
    }
}

/// Everything a step changes, after `STEPS` alternating weak and strong steps on `threads`.
fn train(threads: usize) -> Changed {
    let spec = spec();
    let (batch, mu, sigma) =
        RandomBatch::step_inputs(3, FRAMES, VIEWS, spec.joints, spec.visibility_input).unwrap();
    let mut cpu = CpuBackend::with_threads(&spec, FRAMES * VIEWS, 11, threads).unwrap();
    cpu.set_output_stats(&mu, &sigma).unwrap();
    let hp = AdamHyper { weight_decay: 1e-5, ..AdamHyper::default() };
    let mut losses = Vec::new();
    for step in 0..STEPS {
        let supervision = if step % 2 == 0 { Supervision::Weak } else { Supervision::Strong };
        cpu.train_step(&batch, &LossConfig { supervision, ..LossConfig::paper() }, &hp, 5, step)
            .unwrap();
        let t = cpu.last_losses().unwrap();
        losses.extend([t.l_m, t.l_r, t.l, t.l_s]);
    }
    let (m, v, t) = cpu.adam_state().unwrap();
    assert_eq!(t, STEPS);
    (cpu.params().unwrap(), m, v, cpu.bn_state().unwrap(), losses)
}

fn assert_bits_equal(what: &str, one: &[f32], two: &[f32]) {
    assert_eq!(one.len(), two.len(), "{what}: lengths differ");
    let differing = one.iter().zip(two).filter(|(a, b)| a.to_bits() != b.to_bits()).count();
    let first = one.iter().zip(two).position(|(a, b)| a.to_bits() != b.to_bits());
    assert_eq!(
        differing,
        0,
        "{what}: {differing} of {} values differ between 1 and 2 threads, first at {first:?}: {:?}",
        one.len(),
        first.map(|i| (one[i], two[i]))
    );
}

#[test]
fn one_and_two_threads_train_the_same_parameters_bit_for_bit() {
    // The comparison means something only if 2 threads split the ops that 1 thread does not.
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
    let rows = FRAMES * VIEWS;
    pool.install(|| {
        // A product counts an eighth of a unit per multiply-add (`cpu::linear`), the batch norm's
        // normalisation 4 per element (`cpu::batchnorm`).
        assert_eq!(block_count(rows, HIDDEN * HIDDEN / 8), 2, "matrix products are split");
        assert_eq!(block_count(rows, 4 * HIDDEN), 2, "batch-norm normalisation is split");
    });

    let one = train(1);
    let two = train(2);
    assert_bits_equal("parameters", &one.0, &two.0);
    assert_bits_equal("Adam m", &one.1, &two.1);
    assert_bits_equal("Adam v", &one.2, &two.2);
    assert_bits_equal("batch-norm running statistics", &one.3, &two.3);
    assert_bits_equal("loss terms", &one.4, &two.4);
    // And training moved them: equal because both trained, not because neither did.
    let init = spec().init_params(11);
    assert!(
        one.0.iter().zip(&init).filter(|(a, b)| a != b).count() > one.0.len() / 2,
        "the steps changed most parameters"
    );
}
