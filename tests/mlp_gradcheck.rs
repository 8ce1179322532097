//! Every CPU backward against central finite differences of its forward, with the scalar
//! `L = sum(r * y)` for a random `r`, so `dL/dy = r` is the upstream gradient.
//!
//! The ops are f32; the loss is accumulated in f64 and the step `h` chosen so that truncation
//! (O(h^2)) and f32 rounding of the forward (~1e-7 |L| / h) are both well under the tolerance.

mod common;

use common::uniform;
use mvlift::backend::{Backend, Mode, StepParts};
use mvlift::cpu;
use mvlift::cpu::activation::DropoutMask;
use mvlift::cpu::batchnorm::{
    batchnorm_backward, batchnorm_backward_frozen, batchnorm_forward_eval,
    batchnorm_forward_frozen, batchnorm_forward_train, Affine, BatchNorm, BnGrads, Normalised,
};
use mvlift::cpu::CpuBackend;
use mvlift::model::{dropout_scale, dropout_threshold, MlpSpec};
use mvlift::tolerance::{assert_close, Tolerance};

fn dot(r: &[f32], y: &[f32]) -> f64 {
    r.iter().zip(y).map(|(a, b)| *a as f64 * *b as f64).sum()
}

/// Central differences of `f` with respect to every element of `x` (or those in `which`).
fn numeric(x: &[f32], h: f32, which: &[usize], mut f: impl FnMut(&[f32]) -> f64) -> Vec<f64> {
    let mut xp = x.to_vec();
    which
        .iter()
        .map(|&i| {
            xp[i] = x[i] + h;
            let up = f(&xp);
            xp[i] = x[i] - h;
            let down = f(&xp);
            xp[i] = x[i];
            (up - down) / (2.0 * h as f64)
        })
        .collect()
}

fn all(n: usize) -> Vec<usize> {
    (0..n).collect()
}

/// f32 forward, f64 loss, h = 1e-2 on O(1) values: FD error ~1e-5 absolute; 1e-3 relative for
/// large gradients.
const FD: Tolerance = Tolerance::new(2e-4, 1e-3);

#[test]
fn linear_backward_matches_finite_differences() {
    let (b, i, o) = (5, 7, 6);
    let (x, w, bias, r) = (
        uniform(1, b * i, -1.0, 1.0),
        uniform(2, o * i, -1.0, 1.0),
        uniform(3, o, -1.0, 1.0),
        uniform(4, b * o, -1.0, 1.0),
    );
    let loss = |x: &[f32], w: &[f32], bias: &[f32]| {
        let mut y = vec![0.0; b * o];
        cpu::linear::linear_forward(x, w, Some(bias), b, i, o, &mut y);
        dot(&r, &y)
    };
    let (mut dx, mut dw, mut db) = (vec![0.0; b * i], vec![0.0; o * i], vec![0.0; o]);
    cpu::linear::linear_backward_input(&r, &w, b, i, o, &mut dx);
    cpu::linear::linear_backward_params(&r, &x, b, i, o, &mut dw, Some(&mut db));
    assert_close("linear dx", &dx, &numeric(&x, 1e-2, &all(b * i), |x| loss(x, &w, &bias)), FD);
    assert_close("linear dw", &dw, &numeric(&w, 1e-2, &all(o * i), |w| loss(&x, w, &bias)), FD);
    assert_close("linear db", &db, &numeric(&bias, 1e-2, &all(o), |bb| loss(&x, &w, bb)), FD);
}

/// Rows 1, 4 and 5 of 8 are padding views (three real rows in a frame of four views, then a
/// frame with two).
const PADDED_ROWS: [f32; 8] = [1.0, 0.0, 1.0, 1.0, 1.0, 0.0, 0.0, 1.0];

#[test]
fn batchnorm_backward_matches_finite_differences() {
    let b = PADDED_ROWS.len();
    batchnorm_backward_matches_fd(b, None);
    // The statistics over the real rows only; the upstream gradient r is nonzero on the padding
    // rows too, so their dx (the direct path alone) and their share of dgamma, dbeta are checked.
    batchnorm_backward_matches_fd(b, Some(&PADDED_ROWS));
}

fn batchnorm_backward_matches_fd(b: usize, row_mask: Option<&[f32]>) {
    let h = 5;
    let x: Vec<f32> = uniform(5, b * h, -2.0, 2.0);
    let (gamma, beta, r) =
        (uniform(6, h, 0.5, 1.5), uniform(7, h, -0.5, 0.5), uniform(8, b * h, -1.0, 1.0));
    let forward = |x: &[f32], gamma: &[f32], beta: &[f32]| {
        let (mut y, mut xhat, mut stats, mut running) =
            (vec![0.0; b * h], vec![0.0; b * h], vec![0.0; 2 * h], vec![0.0; 2 * h]);
        let out = Normalised { y: &mut y, xhat: &mut xhat, stats: &mut stats };
        let affine = Affine { gamma, beta };
        batchnorm_forward_train(BatchNorm::new(b, h), x, row_mask, affine, out, &mut running);
        (y, xhat, stats)
    };
    let loss = |x: &[f32], g: &[f32], bt: &[f32]| dot(&r, &forward(x, g, bt).0);
    let (_, xhat, stats) = forward(&x, &gamma, &beta);
    let (mut dx, mut dgamma, mut dbeta) = (vec![0.0; b * h], vec![0.0; h], vec![0.0; h]);
    let grads = BnGrads { dx: &mut dx, dgamma: &mut dgamma, dbeta: &mut dbeta };
    batchnorm_backward(BatchNorm::new(b, h), &r, row_mask, &xhat, &gamma, &stats, grads);
    // Normalisation divides by a batch std of ~1: h = 1e-2 keeps curvature error ~1e-4.
    let tol = Tolerance::new(5e-4, 2e-3);
    let what = if row_mask.is_some() { "batchnorm (padded rows)" } else { "batchnorm" };
    assert_close(
        &format!("{what} dx"),
        &dx,
        &numeric(&x, 1e-2, &all(b * h), |x| loss(x, &gamma, &beta)),
        tol,
    );
    assert_close(
        &format!("{what} dgamma"),
        &dgamma,
        &numeric(&gamma, 1e-2, &all(h), |g| loss(&x, g, &beta)),
        tol,
    );
    assert_close(
        &format!("{what} dbeta"),
        &dbeta,
        &numeric(&beta, 1e-2, &all(h), |bt| loss(&x, &gamma, bt)),
        tol,
    );
}

/// Frozen: the running statistics normalise every row, so the backward is the direct path alone.
#[test]
fn frozen_batchnorm_backward_matches_finite_differences() {
    let (b, h) = (8, 5);
    let x: Vec<f32> = uniform(5, b * h, -2.0, 2.0);
    let (gamma, beta, r) =
        (uniform(6, h, 0.5, 1.5), uniform(7, h, -0.5, 0.5), uniform(8, b * h, -1.0, 1.0));
    // running (2, H) = [mean; var], var away from 0
    let running: Vec<f32> =
        uniform(9, h, -0.5, 0.5).into_iter().chain(uniform(10, h, 0.5, 2.0)).collect();
    let forward = |x: &[f32], gamma: &[f32], beta: &[f32]| {
        let (mut y, mut xhat, mut stats) = (vec![0.0; b * h], vec![0.0; b * h], vec![0.0; 2 * h]);
        let out = Normalised { y: &mut y, xhat: &mut xhat, stats: &mut stats };
        batchnorm_forward_frozen(BatchNorm::new(b, h), x, Affine { gamma, beta }, &running, out);
        (y, xhat, stats)
    };
    // the training forward with frozen statistics is the evaluation forward (to f32 rounding:
    // evaluation multiplies in another order)
    let mut eval = vec![0.0; b * h];
    let affine = Affine { gamma: &gamma, beta: &beta };
    batchnorm_forward_eval(BatchNorm::new(b, h), &x, affine, &running, &mut eval);
    assert_close(
        "frozen forward vs eval",
        &forward(&x, &gamma, &beta).0,
        &eval.iter().map(|&v| v as f64).collect::<Vec<_>>(),
        Tolerance::new(1e-6, 1e-6),
    );
    let loss = |x: &[f32], g: &[f32], bt: &[f32]| dot(&r, &forward(x, g, bt).0);
    let (_, xhat, stats) = forward(&x, &gamma, &beta);
    let (mut dx, mut dgamma, mut dbeta) = (vec![0.0; b * h], vec![0.0; h], vec![0.0; h]);
    let grads = BnGrads { dx: &mut dx, dgamma: &mut dgamma, dbeta: &mut dbeta };
    batchnorm_backward_frozen(BatchNorm::new(b, h), &r, &xhat, &gamma, &stats, grads);
    assert_close(
        "frozen batchnorm dx",
        &dx,
        &numeric(&x, 1e-2, &all(b * h), |x| loss(x, &gamma, &beta)),
        FD,
    );
    assert_close(
        "frozen batchnorm dgamma",
        &dgamma,
        &numeric(&gamma, 1e-2, &all(h), |g| loss(&x, g, &beta)),
        FD,
    );
    assert_close(
        "frozen batchnorm dbeta",
        &dbeta,
        &numeric(&beta, 1e-2, &all(h), |bt| loss(&x, &gamma, bt)),
        FD,
    );
}

#[test]
fn relu_dropout_backward_matches_finite_differences() {
    let n = 200;
    // Keep inputs away from the kink at 0, where the derivative is undefined.
    let x: Vec<f32> = uniform(9, n, -1.0, 1.0)
        .into_iter()
        .map(|v| if v.abs() < 0.05 { v + 0.1f32.copysign(v) } else { v })
        .collect();
    let r = uniform(10, n, -1.0, 1.0);
    let mask = DropoutMask {
        seed: 5,
        step: 9,
        layer: 1,
        threshold: dropout_threshold(0.4),
        scale: dropout_scale(0.4),
    };
    let loss = |x: &[f32]| {
        let mut y = vec![0.0; n];
        cpu::activation::relu_dropout_forward(x, Some(&mask), &mut y);
        dot(&r, &y)
    };
    let mut dx = vec![0.0; n];
    cpu::activation::relu_dropout_backward(&x, &r, Some(&mask), &mut dx);
    assert_close("relu_dropout dx", &dx, &numeric(&x, 1e-2, &all(n), loss), FD);
}

#[test]
fn residual_backward_matches_finite_differences() {
    let n = 50;
    let (a, b, r) =
        (uniform(11, n, -1.0, 1.0), uniform(12, n, -1.0, 1.0), uniform(13, n, -1.0, 1.0));
    let loss = |a: &[f32], b: &[f32]| {
        let mut y = vec![0.0; n];
        cpu::residual::residual_forward(a, b, &mut y);
        dot(&r, &y)
    };
    // The gradient with respect to either input is the upstream gradient; the backward sums the
    // two paths into a block's input: d(skip) = d(branch input) + d(out).
    let (dbranch, mut dskip) = (uniform(14, n, -1.0, 1.0), vec![0.0; n]);
    cpu::residual::residual_backward(&dbranch, &r, &mut dskip);
    let da = numeric(&a, 1e-2, &all(n), |a| loss(a, &b));
    let db = numeric(&b, 1e-2, &all(n), |b| loss(&a, b));
    assert_close("residual d(branch)", &r, &da, FD);
    assert_close("residual d(skip)", &r, &db, FD);
    let want: Vec<f64> = dbranch.iter().zip(&db).map(|(x, y)| *x as f64 + y).collect();
    assert_close("residual sum of paths", &dskip, &want, FD);
}

#[test]
fn whole_network_backward_matches_finite_differences() {
    whole_network_matches_fd(None, false);
}

/// With batch norm frozen at (random) running statistics, which the steps leave unchanged.
#[test]
fn whole_network_backward_with_frozen_batchnorm_matches_finite_differences() {
    whole_network_matches_fd(None, true);
}

/// The network with every batch norm over the real rows of a batch of 6 frames x 4 views where
/// some views are padding, the upstream gradient nonzero on every row.
#[test]
fn whole_network_backward_with_padding_views_matches_finite_differences() {
    let mask: Vec<f32> =
        (0..24).map(|b| if b % 4 == 3 && b % 8 != 3 || b == 10 { 0.0 } else { 1.0 }).collect();
    assert_eq!(mask.iter().filter(|&&m| m == 0.0).count(), 4);
    whole_network_matches_fd(Some(&mask), false);
}

fn whole_network_matches_fd(row_mask: Option<&[f32]>, frozen: bool) {
    let spec = MlpSpec {
        joints: 4,
        visibility_input: false,
        hidden: 16,
        blocks: 2,
        dropout: 0.25,
        window: 1,
    };
    let rows = 24;
    let input = uniform(15, rows * spec.in_dim(), -2.0, 2.0);
    let r = uniform(16, rows * spec.out_dim(), -1.0, 1.0);
    let mode = Mode::Train { seed: 21, step: 4 };
    let mut net = CpuBackend::new(&spec, rows, 3).unwrap();
    let params = net.params().unwrap();
    let running = frozen_running(&spec);
    if frozen {
        net.set_frozen_batchnorm(true);
        net.set_bn_state(&running).unwrap();
    }
    net.forward_masked(&input, rows, mode, row_mask).unwrap();
    let pattern = net.relu_pattern();
    net.backward(&r).unwrap();
    let grads = net.grads().unwrap();
    // The network is piecewise smooth: a difference quotient whose perturbation moves any ReLU
    // input across 0 measures the kink, not the derivative, so such elements are skipped
    // (and counted: most elements must be checked).
    let h = 1e-3f32;
    let mut loss_on_piece = |p: &[f32]| -> Option<f64> {
        net.set_params(p).unwrap();
        net.forward_masked(&input, rows, mode, row_mask).unwrap();
        (net.relu_pattern() == pattern).then(|| dot(&r, &net.output().unwrap()))
    };
    let layout = spec.param_layout().layout;
    let (mut checked, mut skipped) = (0, 0);
    for t in &layout.tensors {
        let stride = (t.len() / 12).max(1);
        let (mut got, mut fd) = (Vec::new(), Vec::new());
        for i in (0..t.len()).step_by(stride).map(|i| t.offset + i) {
            let mut p = params.clone();
            p[i] = params[i] + h;
            let up = loss_on_piece(&p);
            p[i] = params[i] - h;
            let down = loss_on_piece(&p);
            match (up, down) {
                (Some(u), Some(d)) => {
                    got.push(grads[i]);
                    fd.push((u - d) / (2.0 * h as f64));
                    checked += 1;
                }
                _ => skipped += 1,
            }
        }
        // f32 rounding of a forward through six layers and five batch norms is ~1e-6 of the
        // loss (~10), divided by 2h = 2e-3: ~5e-3 absolute. A wrong term or sign is O(1).
        assert_close(&format!("d{}", t.name), &got, &fd, Tolerance::new(5e-3, 2e-2));
    }
    assert!(
        skipped * 5 <= checked,
        "{skipped} elements crossed a ReLU kink, {checked} checked: too few checked"
    );
    if frozen {
        assert_eq!(
            net.bn_state().unwrap(),
            running,
            "a frozen batch norm must keep its running statistics"
        );
    }
}

/// Running statistics (2, H) per batch norm of `spec`: means in [-0.5, 0.5], variances in [0.5, 2].
fn frozen_running(spec: &MlpSpec) -> Vec<f32> {
    let layout = spec.state_layout();
    let mut out = vec![0.0; layout.total];
    for (i, t) in layout.tensors.iter().enumerate() {
        let h = t.len() / 2;
        let v: Vec<f32> = uniform(40 + i as u64, h, -0.5, 0.5)
            .into_iter()
            .chain(uniform(60 + i as u64, h, 0.5, 2.0))
            .collect();
        out[t.range()].copy_from_slice(&v);
    }
    out
}
