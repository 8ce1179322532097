//! The harness of the GPU loss tests (`loss_gpu_*.rs`): the loss kernels of `gpu::loss` on a
//! seeded random rig, with their own X_N and dX_N buffers. Sizes F = 5, V = 7, J = 18 are not
//! multiples of the 64-wide workgroups.
#![allow(dead_code)]

use std::sync::OnceLock;

use crate::common;
use crate::loss_common::RandomBatch;
use mvlift::gpu::buffers;
use mvlift::gpu::kernels::Kernels;
use mvlift::gpu::loss::LossKernels;
use mvlift::gpu::Context;
use mvlift::loss_config::{LossConfig, LossTerms};

pub const F: usize = 5;
pub const V: usize = 7;
pub const J: usize = 18;
pub const PAIRS: usize = F * V * J;

/// Every kernel of the registry, built once per test binary.
pub fn kernels(ctx: &Context) -> &'static Kernels {
    static KERNELS: OnceLock<Kernels> = OnceLock::new();
    KERNELS.get_or_init(|| Kernels::build(ctx).unwrap())
}

pub fn f32s(v: &[f64]) -> Vec<f32> {
    RandomBatch::f32s(v)
}

pub fn max_abs(v: &[f32]) -> f32 {
    v.iter().fold(0.0f32, |a, x| a.max(x.abs()))
}

/// The loss kernels for `frames x views` batches of `joints` joints with their X_N and dX_N.
pub struct Losses {
    pub ctx: &'static Context,
    pub k: LossKernels,
    pub x_n: wgpu::Buffer,
    pub dx_n: wgpu::Buffer,
}

impl Losses {
    pub fn new(ctx: &'static Context, frames: usize, views: usize, joints: usize) -> Losses {
        let n = frames * views * joints * 3;
        let x_n = buffers::storage(ctx, "test x_n", n);
        let dx_n = buffers::storage(ctx, "test dx_n", n);
        let k = LossKernels::new(ctx, kernels(ctx), frames, views, joints, &x_n, &dx_n).unwrap();
        Losses { ctx, k, x_n, dx_n }
    }

    /// Records the losses of the last `write_batch` in one pass, submits, and reads the terms
    /// and the first `n` floats of dX_N back.
    pub fn step(&self, n: usize) -> (LossTerms, Vec<f32>) {
        let mut enc = self.ctx.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            self.k.record(kernels(self.ctx), &mut pass).unwrap();
        }
        self.ctx.scoped("loss step", || self.ctx.queue.submit([enc.finish()])).unwrap();
        (self.k.read_terms(self.ctx).unwrap(), buffers::read(self.ctx, &self.dx_n, n).unwrap())
    }
}

/// A seeded rig of F x V x J with its batch written under `cfg` and its X_N uploaded.
pub struct Setup {
    pub rig: RandomBatch,
    pub losses: Losses,
}

pub fn setup(seed: u64, cfg: &LossConfig) -> Option<Setup> {
    let ctx = common::test_context()?;
    let rig = RandomBatch::random(seed, F, V, J);
    let mut losses = Losses::new(ctx, F, V, J);
    losses.k.write_batch(ctx, &rig.batch(), &f32s(&rig.mu), &f32s(&rig.sigma), cfg).unwrap();
    buffers::upload(ctx, &losses.x_n, &f32s(&rig.x_n));
    Some(Setup { rig, losses })
}

impl Setup {
    pub fn ctx(&self) -> &'static Context {
        self.losses.ctx
    }

    /// The whole loss step: terms and dX_N (S, 3J).
    pub fn step(&self) -> (LossTerms, Vec<f32>) {
        self.losses.step(PAIRS * 3)
    }

    pub fn put_x_n(&self, data: &[f32]) {
        buffers::upload(self.ctx(), &self.losses.x_n, data);
    }

    pub fn put_dx_n(&self, data: &[f32]) {
        buffers::upload(self.ctx(), &self.losses.dx_n, data);
    }
}
