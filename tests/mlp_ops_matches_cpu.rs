//! Each network kernel against its CPU twin on seeded random inputs whose sizes are not multiples
//! of any workgroup or tile size (batch 37, input 41, width 67).

mod common;

use common::ops::{run_once, Data};
use common::{gpu, uniform};
use mvlift::backend::AdamHyper;
use mvlift::cpu;
use mvlift::cpu::activation::DropoutMask;
use mvlift::cpu::batchnorm::{
    batchnorm_backward, batchnorm_backward_frozen, batchnorm_forward_eval,
    batchnorm_forward_frozen, batchnorm_forward_train, Affine, BatchNorm, BnGrads, Normalised,
};
use mvlift::gpu::kernel::groups_1d;
use mvlift::gpu::kernels::adam::{self, AdamUniform};
use mvlift::gpu::kernels::batchnorm::{self, BatchnormDims, DropoutUniform, StepUniform};
use mvlift::gpu::kernels::linear::{self, LinearDims};
use mvlift::gpu::kernels::residual::{self, ResidualParams};
use mvlift::gpu::kernels::KernelId;
use mvlift::gpu::Context;
use mvlift::model::{dropout_scale, dropout_threshold, BN_EPS, BN_MOMENTUM};
use mvlift::tolerance::{assert_close, Tolerance};

const B: usize = 37;
const IN: usize = 41;
const H: usize = 67;

/// The CPU batch norms' size.
const BN_SIZE: BatchNorm = BatchNorm { rows: B, h: H, eps: BN_EPS, momentum: BN_MOMENTUM };

/// Element-wise ops with the same operation order on both sides: only FMA contraction and sqrt
/// rounding differ, a couple of ulps.
const ELEMENTWISE: Tolerance = Tolerance::new(1e-6, 1e-6);
/// Batch-norm reductions run in the same sequential order on both backends, but 1/sqrt and FMA
/// differ by an ulp or two and are amplified by the 1/B-scaled sums of the backward pass.
const BN: Tolerance = Tolerance::new(1e-5, 1e-5);

/// Builds `k` and runs it once over `groups` with `resources` (its bindings struct's).
fn run(ctx: &Context, k: KernelId, resources: &[wgpu::BindingResource<'_>], groups: [u32; 3]) {
    let kernel = k.build(ctx).expect("kernel builds");
    run_once(ctx, &kernel, resources, groups).expect("kernel runs");
}

fn lin_dims() -> LinearDims {
    LinearDims { rows: B as u32, in_dim: IN as u32, out_dim: H as u32, _pad: 0 }
}

/// The products themselves, for every tile, are in `tests/linear_tiles.rs`.
#[test]
fn linear_backward_bias_matches_cpu() {
    let Some(ctx) = gpu() else { return };
    let (dy, x) = (uniform(6, B * H, -1.0, 1.0), uniform(7, B * IN, -1.0, 1.0));
    let (mut dw, mut db) = (vec![0.0; H * IN], vec![0.0; H]);
    cpu::linear::linear_backward_params(&dy, &x, B, IN, H, &mut dw, Some(&mut db));
    let (dims, lhs, result) =
        (Data::uniform(&ctx, &lin_dims()), Data::new(&ctx, &dy), Data::new(&ctx, &[0.0; H]));
    let b =
        linear::LinearBackwardBias { dims: dims.bind(), lhs: lhs.bind(), result: result.bind() };
    run(&ctx, KernelId::LinearBackwardBias, &b.resources(), groups_1d(H, linear::BIAS_WG));
    // The bias sum runs in the same order on both sides.
    assert_close("linear_backward db", &result.read(&ctx), &db, ELEMENTWISE);
}

/// Where beta (dbeta) starts in the `affine` (`dparams`) binding: gamma's length plus a gap that
/// the kernels must neither read nor write, as between two tensors of the parameter layout.
const BETA_OFFSET: usize = H + 5;

fn bn_dims() -> BatchnormDims {
    BatchnormDims {
        rows: B as u32,
        features: H as u32,
        eps: BN_EPS,
        momentum: BN_MOMENTUM,
        beta_offset: BETA_OFFSET as u32,
        frozen: 0,
        residual: 0,
        _pad: 0,
    }
}

/// [`bn_dims`] with the running averages normalising (`[train] init_bn_stats = "frozen"`).
fn bn_dims_frozen() -> BatchnormDims {
    BatchnormDims { frozen: 1, ..bn_dims() }
}

/// gamma and beta in one binding, beta `BETA_OFFSET` floats in, NaN in the gap (a read of it
/// shows in every output).
fn affine(gamma: &[f32], beta: &[f32]) -> Vec<f32> {
    let mut v = vec![f32::NAN; BETA_OFFSET + H];
    v[..H].copy_from_slice(gamma);
    v[BETA_OFFSET..].copy_from_slice(beta);
    v
}

/// The row masks the training kernels are checked with: every row real (what a batch without
/// padding binds), and frames of 5 views where some views are padding (rows 4, 9, ... and 12).
fn row_masks() -> [(&'static str, Vec<f32>); 2] {
    let padded = (0..B).map(|b| if b % 5 == 4 || b == 12 { 0.0 } else { 1.0 }).collect();
    [("all rows real", vec![1.0; B]), ("padding views", padded)]
}

/// Pre-activations with a per-feature offset and scale, as real layers have.
fn bn_input() -> Vec<f32> {
    let raw = uniform(8, B * H, -1.0, 1.0);
    let (off, sc) = (uniform(9, H, -2.0, 2.0), uniform(10, H, 0.5, 3.0));
    (0..B * H).map(|i| raw[i] * sc[i % H] + off[i % H]).collect()
}

fn running_init() -> Vec<f32> {
    let mut r = uniform(11, 2 * H, -0.5, 0.5);
    for v in &mut r[H..] {
        *v = v.abs() + 0.5;
    }
    r
}

const P: f32 = 0.3;

fn dropout() -> DropoutUniform {
    DropoutUniform { layer: 3, threshold: dropout_threshold(P), scale: dropout_scale(P), _pad: 0 }
}

const STEP: StepUniform = StepUniform { seed: 1234, step: 77, _pad: [0; 2] };

fn mask() -> DropoutMask {
    DropoutMask {
        seed: STEP.seed,
        step: STEP.step,
        layer: 3,
        threshold: dropout_threshold(P),
        scale: dropout_scale(P),
    }
}

/// The CPU twins composed: batch norm in training, then ReLU + dropout.
struct CpuTrain {
    y: Vec<f32>,
    xhat: Vec<f32>,
    stats: Vec<f32>,
    running: Vec<f32>,
    a: Vec<f32>,
}

fn cpu_train(x: &[f32], row_mask: &[f32], gamma: &[f32], beta: &[f32]) -> CpuTrain {
    let mut c = CpuTrain {
        y: vec![0.0; B * H],
        xhat: vec![0.0; B * H],
        stats: vec![0.0; 2 * H],
        running: running_init(),
        a: vec![0.0; B * H],
    };
    let out = Normalised { y: &mut c.y, xhat: &mut c.xhat, stats: &mut c.stats };
    let affine = Affine { gamma, beta };
    batchnorm_forward_train(BN_SIZE, x, Some(row_mask), affine, out, &mut c.running);
    cpu::activation::relu_dropout_forward(&c.y, Some(&mask()), &mut c.a);
    c
}

/// Same values, and zero in exactly the same places (the dropout hash and the ReLU agree bit
/// for bit).
fn assert_activation(what: &str, got: &[f32], want: &[f32]) {
    assert_close(what, got, want, BN);
    let differ = got.iter().zip(want).filter(|(g, w)| (**g == 0.0) != (**w == 0.0)).count();
    assert_eq!(differ, 0, "{what}: {differ} elements zero on one backend only");
}

/// What `batchnorm_forward_train` or `batchnorm_forward_eval` wrote.
struct GpuForward {
    stats: Vec<f32>,
    running: Vec<f32>,
    a: Vec<f32>,
    hsum: Vec<f32>,
}

/// The value the stand-ins for skip and hsum hold when a forward is not the end of a block
/// (`skip: None`): hsum must still hold it after the run.
const STAND_IN: f32 = -7.0;

/// What every batch-norm kernel reads of a layer: its input z (B, H), gamma and beta in one
/// binding ([`affine`]), and the batch's row mask (B).
struct Layer<'a> {
    z: &'a [f32],
    affine: &'a [f32],
    row_mask: &'a [f32],
}

/// Runs the training forward (`train`, with `d`, dropout and `STEP`) or the evaluation forward
/// on `layer` with the running statistics `running`; with `skip`, at the end of a residual block
/// (`residual = 1`, hsum = a + skip), else on stand-ins.
fn gpu_forward(
    ctx: &Context,
    train: bool,
    d: BatchnormDims,
    layer: &Layer,
    running: &[f32],
    skip: Option<&[f32]>,
) -> GpuForward {
    let Layer { z: x, affine, row_mask } = *layer;
    let d = BatchnormDims { residual: skip.is_some() as u32, ..d };
    let (dims, dropout, step) =
        (Data::uniform(ctx, &d), Data::uniform(ctx, &dropout()), Data::uniform(ctx, &STEP));
    let [z, affine, running, row_mask] = [x, affine, running, row_mask].map(|v| Data::new(ctx, v));
    let (stats, a) = (Data::new(ctx, &[0.0; 2 * H]), Data::new(ctx, &[0.0; B * H]));
    let (skip, hsum) = match skip {
        Some(skip) => (Data::new(ctx, skip), Data::new(ctx, &[0.0; B * H])),
        None => (Data::new(ctx, &[STAND_IN]), Data::new(ctx, &[STAND_IN])),
    };
    let groups = groups_1d(H, batchnorm::WG);
    if train {
        let b = batchnorm::BatchnormForwardTrain {
            dims: dims.bind(),
            dropout: dropout.bind(),
            step: step.bind(),
            z: z.bind(),
            affine: affine.bind(),
            stats: stats.bind(),
            running: running.bind(),
            a: a.bind(),
            row_mask: row_mask.bind(),
            skip: skip.bind(),
            hsum: hsum.bind(),
        };
        run(ctx, KernelId::BatchnormForwardTrain, &b.resources(), groups);
    } else {
        let b = batchnorm::BatchnormForwardEval {
            dims: dims.bind(),
            z: z.bind(),
            affine: affine.bind(),
            a: a.bind(),
            running_in: running.bind(),
            skip: skip.bind(),
            hsum: hsum.bind(),
        };
        run(ctx, KernelId::BatchnormForwardEval, &b.resources(), groups);
    }
    let hsum = hsum.read(ctx);
    if d.residual == 0 {
        assert_eq!(hsum, [STAND_IN], "a forward that ends no block wrote hsum");
    }
    GpuForward { stats: stats.read(ctx), running: running.read(ctx), a: a.read(ctx), hsum }
}

#[test]
fn batchnorm_forward_train_matches_cpu() {
    let Some(ctx) = gpu() else { return };
    for (rows, row_mask) in row_masks() {
        eprintln!("{rows}");
        forward_train_matches_cpu(&ctx, &row_mask);
    }
}

fn forward_train_matches_cpu(ctx: &Context, row_mask: &[f32]) {
    let (x, gamma, beta) = (bn_input(), uniform(12, H, 0.5, 1.5), uniform(13, H, -0.5, 0.5));
    let want = cpu_train(&x, row_mask, &gamma, &beta);
    let affine = affine(&gamma, &beta);
    let layer = Layer { z: &x, affine: &affine, row_mask };
    let out = gpu_forward(ctx, true, bn_dims(), &layer, &running_init(), None);
    assert_close("batchnorm_forward_train stats", &out.stats, &want.stats, BN);
    assert_close("batchnorm_forward_train running", &out.running, &want.running, BN);
    assert_activation("batchnorm_forward_train a", &out.a, &want.a);
    // The mask drops about p of the elements.
    let m = mask();
    let dropped = (0..B * H).filter(|&i| m.factor(i) == 0.0).count() as f64 / (B * H) as f64;
    assert!((dropped - P as f64).abs() < 0.03, "dropped fraction {dropped}, expected about {P}");
}

#[test]
fn batchnorm_forward_eval_matches_cpu() {
    let Some(ctx) = gpu() else { return };
    let (x, gamma, beta, running) =
        (bn_input(), uniform(14, H, 0.5, 1.5), uniform(15, H, -0.5, 0.5), running_init());
    let (mut y, mut a) = (vec![0.0; B * H], vec![0.0; B * H]);
    batchnorm_forward_eval(BN_SIZE, &x, Affine { gamma: &gamma, beta: &beta }, &running, &mut y);
    cpu::activation::relu_dropout_forward(&y, None, &mut a);
    let affine = affine(&gamma, &beta);
    let layer = Layer { z: &x, affine: &affine, row_mask: &[1.0; B] };
    let out = gpu_forward(&ctx, false, bn_dims(), &layer, &running, None);
    assert_activation("batchnorm_forward_eval a", &out.a, &a);
}

#[test]
fn batchnorm_residual_forward_matches_cpu() {
    let Some(ctx) = gpu() else { return };
    // The end of a residual block: a as in batchnorm_forward_*, and h_{k+1} = a + h_k.
    let (x, gamma, beta, skip) = (
        bn_input(),
        uniform(40, H, 0.5, 1.5),
        uniform(41, H, -0.5, 0.5),
        uniform(42, B * H, -1.0, 1.0),
    );
    let [_, (_, row_mask)] = row_masks();
    let want = cpu_train(&x, &row_mask, &gamma, &beta);
    let mut want_sum = vec![0.0; B * H];
    cpu::residual::residual_forward(&want.a, &skip, &mut want_sum);
    let affine = affine(&gamma, &beta);
    let (running, layer) = (running_init(), Layer { z: &x, affine: &affine, row_mask: &row_mask });
    let out = gpu_forward(&ctx, true, bn_dims(), &layer, &running, Some(&skip));
    assert_close("batchnorm_forward_train (residual) stats", &out.stats, &want.stats, BN);
    assert_close("batchnorm_forward_train (residual) running", &out.running, &want.running, BN);
    assert_activation("batchnorm_forward_train (residual) a", &out.a, &want.a);
    assert_close("batchnorm_forward_train (residual) h", &out.hsum, &want_sum, BN);

    let (mut y, mut a, mut sum) = (vec![0.0; B * H], vec![0.0; B * H], vec![0.0; B * H]);
    batchnorm_forward_eval(BN_SIZE, &x, Affine { gamma: &gamma, beta: &beta }, &running, &mut y);
    cpu::activation::relu_dropout_forward(&y, None, &mut a);
    cpu::residual::residual_forward(&a, &skip, &mut sum);
    let out = gpu_forward(&ctx, false, bn_dims(), &layer, &running, Some(&skip));
    assert_activation("batchnorm_forward_eval (residual) a", &out.a, &a);
    assert_close("batchnorm_forward_eval (residual) h", &out.hsum, &sum, BN);
}

/// Runs `batchnorm_backward` with `d` on `layer`, the forward's `a` and `stats`, from `da`: dz,
/// and dgamma and dbeta in one buffer (dbeta `BETA_OFFSET` floats in, as in the gradient
/// buffer's layout, with a gap of 7s that the kernel must leave alone).
fn gpu_backward(
    ctx: &Context,
    d: BatchnormDims,
    layer: &Layer,
    da: &[f32],
    a: &[f32],
    stats: &[f32],
) -> (Vec<f32>, Vec<f32>) {
    let Layer { z: x, affine, row_mask } = *layer;
    let (dims, dropout) = (Data::uniform(ctx, &d), Data::uniform(ctx, &dropout()));
    let [z, affine, da, a_in, stats_in, row_mask] =
        [x, affine, da, a, stats, row_mask].map(|v| Data::new(ctx, v));
    let (dz, dparams) = (Data::new(ctx, &[0.0; B * H]), Data::new(ctx, &[7.0; BETA_OFFSET + H]));
    let b = batchnorm::BatchnormBackward {
        dims: dims.bind(),
        dropout: dropout.bind(),
        z: z.bind(),
        affine: affine.bind(),
        da: da.bind(),
        a_in: a_in.bind(),
        stats_in: stats_in.bind(),
        dz: dz.bind(),
        dparams: dparams.bind(),
        row_mask: row_mask.bind(),
    };
    run(ctx, KernelId::BatchnormBackward, &b.resources(), groups_1d(H, batchnorm::WG));
    (dz.read(ctx), dparams.read(ctx))
}

#[test]
fn batchnorm_backward_matches_cpu() {
    let Some(ctx) = gpu() else { return };
    for (rows, row_mask) in row_masks() {
        eprintln!("{rows}");
        backward_matches_cpu(&ctx, &row_mask);
    }
}

fn backward_matches_cpu(ctx: &Context, row_mask: &[f32]) {
    // stats and a from a real training forward, so the backward sees consistent inputs (it
    // recomputes xhat from z and the stats).
    let (x, gamma, beta) = (bn_input(), uniform(16, H, 0.5, 1.5), uniform(17, H, -0.5, 0.5));
    let f = cpu_train(&x, row_mask, &gamma, &beta);
    // Nonzero on the padding rows too (the losses give them 0; the op must not rely on it).
    let da = uniform(18, B * H, -1.0, 1.0);
    let mut dy = vec![0.0; B * H];
    cpu::activation::relu_dropout_backward(&f.y, &da, Some(&mask()), &mut dy);
    let (mut dx, mut dgamma, mut dbeta) = (vec![0.0; B * H], vec![0.0; H], vec![0.0; H]);
    let grads = BnGrads { dx: &mut dx, dgamma: &mut dgamma, dbeta: &mut dbeta };
    batchnorm_backward(BN_SIZE, &dy, Some(row_mask), &f.xhat, &gamma, &f.stats, grads);
    let affine = affine(&gamma, &beta);
    let layer = Layer { z: &x, affine: &affine, row_mask };
    let (dz, dparams) = gpu_backward(ctx, bn_dims(), &layer, &da, &f.a, &f.stats);
    assert_close("batchnorm_backward dz", &dz, &dx, BN);
    assert_close("batchnorm_backward dgamma", &dparams[..H], &dgamma, BN);
    assert_close("batchnorm_backward dbeta", &dparams[BETA_OFFSET..], &dbeta, BN);
    assert!(
        dparams[H..BETA_OFFSET].iter().all(|&v| v == 7.0),
        "the gap between dgamma and dbeta was written"
    );
}

#[test]
fn frozen_batchnorm_forward_and_backward_match_cpu() {
    let Some(ctx) = gpu() else { return };
    // Frozen: the running averages normalise and stay as they are, on every row (padding ones
    // included: the statistics do not depend on the batch), and the backward is the direct path.
    let (x, gamma, beta) = (bn_input(), uniform(60, H, 0.5, 1.5), uniform(61, H, -0.5, 0.5));
    let running = running_init();
    let [_, (_, row_mask)] = row_masks();
    let (mut y, mut xhat, mut stats) = (vec![0.0; B * H], vec![0.0; B * H], vec![0.0; 2 * H]);
    let out = Normalised { y: &mut y, xhat: &mut xhat, stats: &mut stats };
    batchnorm_forward_frozen(BN_SIZE, &x, Affine { gamma: &gamma, beta: &beta }, &running, out);
    let mut a = vec![0.0; B * H];
    cpu::activation::relu_dropout_forward(&y, Some(&mask()), &mut a);
    let affine = affine(&gamma, &beta);
    let layer = Layer { z: &x, affine: &affine, row_mask: &row_mask };
    let out = gpu_forward(&ctx, true, bn_dims_frozen(), &layer, &running, None);
    assert_close("frozen batchnorm_forward_train stats", &out.stats, &stats, BN);
    assert_eq!(out.running, running, "frozen batch norm moved its running averages");
    assert_activation("frozen batchnorm_forward_train a", &out.a, &a);

    let da = uniform(62, B * H, -1.0, 1.0);
    let mut dy = vec![0.0; B * H];
    cpu::activation::relu_dropout_backward(&y, &da, Some(&mask()), &mut dy);
    let (mut dx, mut dgamma, mut dbeta) = (vec![0.0; B * H], vec![0.0; H], vec![0.0; H]);
    let grads = BnGrads { dx: &mut dx, dgamma: &mut dgamma, dbeta: &mut dbeta };
    batchnorm_backward_frozen(BN_SIZE, &dy, &xhat, &gamma, &stats, grads);
    let (dz, dparams) = gpu_backward(&ctx, bn_dims_frozen(), &layer, &da, &a, &stats);
    assert_close("frozen batchnorm_backward dz", &dz, &dx, BN);
    assert_close("frozen batchnorm_backward dgamma", &dparams[..H], &dgamma, BN);
    assert_close("frozen batchnorm_backward dbeta", &dparams[BETA_OFFSET..], &dbeta, BN);
}

#[test]
fn residual_backward_matches_cpu() {
    let Some(ctx) = gpu() else { return };
    let (a, b) = (uniform(22, B * H, -1.0, 1.0), uniform(23, B * H, -1.0, 1.0));
    let count = ResidualParams { n: (B * H) as u32, _pad: [0; 3] };
    let mut want = vec![0.0; B * H];
    cpu::residual::residual_backward(&a, &b, &mut want);
    let params = Data::uniform(&ctx, &count);
    let [a, b, out] = [&a[..], &b[..], &[0.0; B * H][..]].map(|v| Data::new(&ctx, v));
    let bind = residual::ResidualBackward {
        params: params.bind(),
        a: a.bind(),
        b: b.bind(),
        out: out.bind(),
    };
    run(&ctx, KernelId::ResidualBackward, &bind.resources(), groups_1d(B * H, residual::WG));
    assert_close("residual_backward dskip", &out.read(&ctx), &want, Tolerance::new(0.0, 0.0));
}

#[test]
fn adam_step_matches_cpu() {
    let Some(ctx) = gpu() else { return };
    let n = 1000;
    let hp = AdamHyper { lr: 1e-2, beta1: 0.9, beta2: 0.999, eps: 1e-8, weight_decay: 1e-3 };
    let mut p = uniform(24, n, -1.0, 1.0);
    let g = uniform(25, n, -1.0, 1.0);
    let mut m = uniform(26, n, -0.1, 0.1);
    let mut v: Vec<f32> = uniform(27, n, 0.0, 0.01);
    let t = 3;
    let hp_uniform = Data::uniform(&ctx, &AdamUniform::new(&hp, t, n));
    let [params, grads, moment1, moment2] = [&p, &g, &m, &v].map(|x| Data::new(&ctx, x));
    let b = adam::AdamStep {
        hp: hp_uniform.bind(),
        params: params.bind(),
        grads: grads.bind(),
        m: moment1.bind(),
        v: moment2.bind(),
    };
    cpu::adam::adam_step(&hp, t, &mut p, &g, &mut m, &mut v);
    run(&ctx, KernelId::AdamStep, &b.resources(), groups_1d(n, adam::WG));
    // Same formula, same order: FMA contraction and sqrt rounding only.
    assert_close("adam params", &params.read(&ctx), &p, ELEMENTWISE);
    assert_close("adam m", &moment1.read(&ctx), &m, ELEMENTWISE);
    assert_close("adam v", &moment2.read(&ctx), &v, ELEMENTWISE);
}
