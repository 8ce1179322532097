//! Batch norm's training statistics over the real rows only: a padding view's values change
//! neither the statistics nor the real rows' outputs, an all-real mask is the unmasked op bit for
//! bit, and the whole network on a padded batch gives its real rows what it gives the batch of
//! the real rows alone. A mask without a real row, or of the wrong length, is an error.

mod common;

use common::{gpu, uniform};
use mvlift::backend::{Backend, Mode, StepParts};
use mvlift::cpu::batchnorm::{
    batchnorm_backward, batchnorm_forward_train, Affine, BatchNorm, BnGrads, Normalised,
};
use mvlift::cpu::CpuBackend;
use mvlift::gpu::GpuBackend;
use mvlift::model::{MlpSpec, BN_EPS};
use mvlift::tolerance::{assert_close, Tolerance};

const H: usize = 6;
/// Rows 1 and 4 are padding views.
const MASK: [f32; 6] = [1.0, 0.0, 1.0, 1.0, 0.0, 1.0];
const B: usize = MASK.len();

/// y, xhat, stats and running after one training forward of `x` (B, H) with `row_mask`.
fn bn(x: &[f32], row_mask: Option<&[f32]>) -> [Vec<f32>; 4] {
    let (gamma, beta) = (uniform(2, H, 0.5, 1.5), uniform(3, H, -0.5, 0.5));
    let (mut y, mut xhat, mut stats, mut running) =
        (vec![0.0; B * H], vec![0.0; B * H], vec![0.0; 2 * H], uniform(4, 2 * H, 0.5, 1.0));
    let (affine, out) = (
        Affine { gamma: &gamma, beta: &beta },
        Normalised { y: &mut y, xhat: &mut xhat, stats: &mut stats },
    );
    batchnorm_forward_train(BatchNorm::new(B, H), x, row_mask, affine, out, &mut running);
    [y, xhat, stats, running]
}

fn real_rows(v: &[f32]) -> Vec<f32> {
    v.chunks(H).zip(MASK).filter(|(_, m)| *m == 1.0).flat_map(|(r, _)| r.to_vec()).collect()
}

#[test]
fn padding_values_change_neither_statistics_nor_real_rows() {
    let x = uniform(1, B * H, -2.0, 2.0);
    // The same batch with other values on the padding rows: zeros (as the batcher writes) and
    // large ones.
    let other = |v: f32| -> Vec<f32> {
        x.chunks(H)
            .zip(MASK)
            .flat_map(|(r, m)| if m == 1.0 { r.to_vec() } else { vec![v; H] })
            .collect()
    };
    let [y, xhat, stats, running] = bn(&x, Some(&MASK));
    for v in [0.0, 50.0] {
        let [y2, xhat2, stats2, running2] = bn(&other(v), Some(&MASK));
        assert_eq!(stats, stats2, "stats with padding rows = {v}");
        assert_eq!(running, running2, "running statistics with padding rows = {v}");
        assert_eq!(real_rows(&y), real_rows(&y2), "real rows' y with padding rows = {v}");
        assert_eq!(real_rows(&xhat), real_rows(&xhat2), "real rows' xhat with padding rows = {v}");
    }
    // Without the mask the padding rows move the statistics: the test above can fail.
    assert_ne!(bn(&x, None)[2], stats, "the unmasked statistics include the padding rows");
    // Padding rows are normalised too, with the real rows' statistics.
    for (b, m) in MASK.iter().enumerate() {
        for f in 0..H {
            let want = (x[b * H + f] - stats[f]) * stats[H + f];
            assert_eq!(xhat[b * H + f], want, "xhat of row {b} (mask {m}), feature {f}");
        }
    }
    // The statistics are those of the real rows alone: mean and biased variance over n = 4.
    let real = real_rows(&x);
    for f in 0..H {
        let col: Vec<f64> = real.chunks(H).map(|r| r[f] as f64).collect();
        let mean = col.iter().sum::<f64>() / col.len() as f64;
        let var = col.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / col.len() as f64;
        assert!(
            (stats[f] as f64 - mean).abs() < 1e-6,
            "mean of feature {f}: {} vs {mean}",
            stats[f]
        );
        let invstd = 1.0 / (var + BN_EPS as f64).sqrt();
        assert!(
            (stats[H + f] as f64 - invstd).abs() < 1e-5 * invstd,
            "invstd of feature {f}: {} vs {invstd}",
            stats[H + f]
        );
    }
}

#[test]
fn all_real_mask_is_the_unmasked_op() {
    let x = uniform(5, B * H, -2.0, 2.0);
    let ones = [1.0; B];
    assert_eq!(bn(&x, None), bn(&x, Some(&ones)), "forward");
    let [_, xhat, stats, _] = bn(&x, None);
    let (dy, gamma) = (uniform(6, B * H, -1.0, 1.0), uniform(7, H, 0.5, 1.5));
    let back = |m: Option<&[f32]>| {
        let (mut dx, mut dg, mut db) = (vec![0.0; B * H], vec![0.0; H], vec![0.0; H]);
        let grads = BnGrads { dx: &mut dx, dgamma: &mut dg, dbeta: &mut db };
        batchnorm_backward(BatchNorm::new(B, H), &dy, m, &xhat, &gamma, &stats, grads);
        [dx, dg, db]
    };
    assert_eq!(back(None), back(Some(&ones)), "backward");
}

/// Frames of 4 views, rows 2, 7 and 9 of 12 padding; no dropout, so the dropout hash (which
/// depends on the row index) does not differ between the two batches.
fn network() -> (MlpSpec, Vec<f32>) {
    let mask = (0..12).map(|b| if [2, 7, 9].contains(&b) { 0.0 } else { 1.0 }).collect();
    (
        MlpSpec {
            joints: 4,
            visibility_input: false,
            hidden: 24,
            blocks: 2,
            dropout: 0.0,
            window: 1,
        },
        mask,
    )
}

#[test]
fn padded_batch_gives_its_real_rows_what_the_real_rows_alone_get() {
    let (spec, mask) = network();
    let (rows, real) = (mask.len(), mask.iter().filter(|&&m| m == 1.0).count());
    let input = uniform(8, rows * spec.in_dim(), -2.0, 2.0);
    let keep = |v: &[f32], w: usize| -> Vec<f32> {
        v.chunks(w).zip(&mask).filter(|(_, m)| **m == 1.0).flat_map(|(r, _)| r.to_vec()).collect()
    };
    // The losses give a padding view a zero gradient.
    let dout: Vec<f32> = uniform(9, rows * spec.out_dim(), -1.0, 1.0)
        .chunks(spec.out_dim())
        .zip(&mask)
        .flat_map(|(r, m)| r.iter().map(move |v| v * m))
        .collect();
    let mode = Mode::Train { seed: 1, step: 2 };
    let mut padded = CpuBackend::new(&spec, rows, 5).unwrap();
    padded.forward_masked(&input, rows, mode, Some(&mask)).unwrap();
    padded.backward(&dout).unwrap();
    let mut alone = CpuBackend::new(&spec, rows, 5).unwrap();
    alone.forward(&keep(&input, spec.in_dim()), real, mode).unwrap();
    alone.backward(&keep(&dout, spec.out_dim())).unwrap();
    // The same sums in the same order, but the products may block differently for 12 and 9 rows.
    let tol = Tolerance::new(1e-5, 1e-5);
    let want = alone.output().unwrap();
    assert_close("real rows' output", &keep(&padded.output().unwrap(), spec.out_dim()), &want, tol);
    assert_close("gradients", &padded.grads().unwrap(), &alone.grads().unwrap(), tol);
    assert_close(
        "running statistics",
        &padded.bn_state().unwrap(),
        &alone.bn_state().unwrap(),
        tol,
    );
    // Unmasked, the padding rows' inputs reach the real rows through the statistics.
    let mut unmasked = CpuBackend::new(&spec, rows, 5).unwrap();
    unmasked.forward(&input, rows, mode).unwrap();
    let c = mvlift::tolerance::compare(
        "unmasked",
        &keep(&unmasked.output().unwrap(), spec.out_dim()),
        &want,
        tol,
    );
    assert!(!c.ok(), "the unmasked forward should differ from the real rows alone");
}

#[test]
fn bad_row_masks_are_errors_naming_the_mask() {
    let (spec, mask) = network();
    let rows = mask.len();
    let input = uniform(10, rows * spec.in_dim(), -2.0, 2.0);
    let mut nets: Vec<Box<dyn StepParts>> =
        vec![Box::new(CpuBackend::new(&spec, rows, 5).unwrap())];
    if let Some(ctx) = gpu() {
        nets.push(Box::new(GpuBackend::new(ctx, &spec, rows, 5).unwrap()));
    }
    let mode = Mode::Train { seed: 1, step: 2 };
    let mut half = mask.clone();
    half[3] = 0.5;
    for net in &mut nets {
        for (m, says) in [
            (vec![0.0; rows], "none of the 12 rows is a real view"),
            (mask[1..].to_vec(), "row_mask"),
            (half.clone(), "row 3 has weight 0.5"),
        ] {
            let err = net.forward_masked(&input, rows, mode, Some(&m)).unwrap_err().to_string();
            assert!(
                err.contains(says) && err.contains("row_mask"),
                "{}: error {err:?} should say {says:?}",
                net.name()
            );
        }
    }
}
