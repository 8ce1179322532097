//! [`Backend`] on the GPU: the network of `gpu::mlp` and the losses of `gpu::loss`. Nothing is
//! read back unless asked for (`output`, `params`, `grads`, ...).
//!
//! Training steps are recorded into one encoder and submitted together, up to
//! [`STEPS_PER_SUBMISSION`] at a time: the loop reads nothing inside a step, and reads the losses
//! only every `log_every` steps. Each step's batch, uniforms and Adam step are staged into a
//! region of their own (`gpu::uploads`) and copied into place by commands recorded just before
//! the step, so the steps run exactly as if submitted one by one. Any other call (a read, a
//! forward pass, new parameters) submits the recorded steps first.

use std::sync::{Arc, Mutex};

use crate::backend::{
    check_new, AdamHyper, Backend, CallOrder, KernelReport, Mode, OutputStats, StepParts,
};
use crate::data::batching::batch::Batch;
use crate::error::Result;
use crate::gpu::context::Context;
use crate::gpu::kernels::{Dispatch, Kernels};
use crate::gpu::loss::LossKernels;
use crate::gpu::mlp::{GpuMlp, MlpMemory};
use crate::gpu::tiles::{TileChoice, TileSetting};
use crate::gpu::uploads::{StepStaging, Uploads};
use crate::loss_config::{LossConfig, LossTerms};
use crate::model::MlpSpec;

/// Training steps recorded into one encoder before it is submitted (`[train]`'s log steps
/// submit sooner: reading the losses submits what is recorded).
pub const STEPS_PER_SUBMISSION: usize = 8;

/// Steps recorded and not yet submitted.
struct Pending {
    enc: wgpu::CommandEncoder,
    steps: usize,
}

pub struct GpuBackend {
    mlp: GpuMlp,
    /// How many training steps one submission holds (1: each step submitted alone).
    steps_per_submission: usize,
    pending: Mutex<Option<Pending>>,
    staging: StepStaging,
    /// The losses, made on the first training step for its number of views, with room for
    /// `max_rows / views` frames.
    losses: Option<LossKernels>,
    out_stats: OutputStats,
    order: CallOrder,
}

impl GpuBackend {
    /// A backend for batches of up to `max_rows` samples, parameters from `seed` (the same
    /// parameters as `CpuBackend::new` with that seed), the linear tiles timed (`auto`).
    pub fn new(ctx: Arc<Context>, spec: &MlpSpec, max_rows: usize, seed: u64) -> Result<Self> {
        Self::with_tiles(ctx, spec, max_rows, seed, TileSetting::Auto)
    }

    /// [`GpuBackend::new`] with the linear tiles chosen by `tiles`.
    pub fn with_tiles(
        ctx: Arc<Context>,
        spec: &MlpSpec,
        max_rows: usize,
        seed: u64,
        tiles: TileSetting,
    ) -> Result<Self> {
        check_new(spec, max_rows)?;
        let mlp = GpuMlp::new(ctx, spec, max_rows, tiles)?;
        mlp.set_params(&spec.init_params(seed))?;
        mlp.set_bn_state(&spec.init_state())?;
        Ok(GpuBackend {
            mlp,
            steps_per_submission: STEPS_PER_SUBMISSION,
            pending: Mutex::new(None),
            staging: StepStaging::new(),
            losses: None,
            out_stats: OutputStats::default(),
            order: CallOrder::default(),
        })
    }

    pub fn context(&self) -> &Arc<Context> {
        self.mlp.ctx()
    }

    /// How many training steps one submission holds (at least 1); submits what is recorded.
    pub fn set_steps_per_submission(&mut self, steps: usize) -> Result<()> {
        self.flush()?;
        self.steps_per_submission = steps.max(1);
        Ok(())
    }

    /// Submits the training steps recorded so far (nothing when there are none).
    pub fn flush(&self) -> Result<()> {
        let pending = self.pending.lock().unwrap_or_else(|p| p.into_inner()).take();
        let Some(p) = pending else { return Ok(()) };
        let ctx = self.mlp.ctx();
        ctx.scoped(&format!("submitting {} training steps", p.steps), || {
            ctx.queue.submit([p.enc.finish()]);
        })
    }

    /// How the linear tiles were chosen, and which.
    pub fn tile_choice(&self) -> &TileChoice {
        self.mlp.tile_choice()
    }

    /// The kernels every dispatch of this backend records.
    pub fn kernels(&self) -> &Kernels {
        self.mlp.kernels()
    }

    /// The dispatches of the last training step in order: forward, losses, backward, Adam (the
    /// benchmark times each kernel family alone from these).
    pub fn step_dispatches(&self) -> Result<Vec<&Dispatch>> {
        self.order.check_last_losses()?;
        let losses = self.losses.as_ref().expect("a training step made the losses");
        Ok(self
            .mlp
            .forward_dispatches()
            .iter()
            .chain(losses.dispatches())
            .chain(self.mlp.backward_dispatches())
            .collect())
    }

    /// Bytes of device memory the network holds, and the losses (0 before the first step).
    pub fn memory(&self) -> (MlpMemory, u64) {
        (self.mlp.memory(), self.losses.as_ref().map_or(0, LossKernels::bytes))
    }
}

impl Drop for GpuBackend {
    /// The steps recorded are submitted: what was asked for runs.
    fn drop(&mut self) {
        let _ = self.flush();
    }
}

/// Whether the losses in `slot` must be made anew for `batch`'s number of views.
fn losses_stale(slot: &Option<LossKernels>, mlp: &GpuMlp, batch: &Batch) -> bool {
    let (frames, views) = (mlp.max_rows() / batch.views.max(1), batch.views);
    slot.as_ref().is_none_or(|l| l.capacity() != (frames, views))
}

/// The losses in `slot` for `batch`'s number of views, made anew for `mlp` when it changes.
fn losses_for<'a>(
    slot: &'a mut Option<LossKernels>,
    mlp: &GpuMlp,
    batch: &Batch,
) -> Result<&'a mut LossKernels> {
    let (frames, views) = (mlp.max_rows() / batch.views.max(1), batch.views);
    if slot.as_ref().is_none_or(|l| l.capacity() != (frames, views)) {
        *slot = Some(LossKernels::new(
            mlp.ctx(),
            mlp.kernels(),
            frames,
            views,
            mlp.spec().joints,
            mlp.output_buffer(),
            mlp.dout_buffer(),
        )?);
    }
    Ok(slot.as_mut().expect("made above"))
}

impl Backend for GpuBackend {
    fn name(&self) -> String {
        format!("gpu ({})", self.mlp.ctx().info.name)
    }
    fn kernel_report(&self) -> KernelReport {
        self.mlp.tile_choice().report()
    }
    fn spec(&self) -> &MlpSpec {
        self.mlp.spec()
    }
    fn max_rows(&self) -> usize {
        self.mlp.max_rows()
    }

    fn set_params(&mut self, params: &[f32]) -> Result<()> {
        self.flush()?;
        self.mlp.set_params(params)
    }
    fn params(&self) -> Result<Vec<f32>> {
        self.flush()?;
        self.mlp.params()
    }
    fn set_bn_state(&mut self, state: &[f32]) -> Result<()> {
        self.flush()?;
        self.mlp.set_bn_state(state)
    }
    fn bn_state(&self) -> Result<Vec<f32>> {
        self.flush()?;
        self.mlp.bn_state()
    }
    fn set_adam_state(&mut self, m: &[f32], v: &[f32], t: u32) -> Result<()> {
        self.flush()?;
        self.mlp.set_adam_state(m, v, t)
    }
    fn adam_state(&self) -> Result<(Vec<f32>, Vec<f32>, u32)> {
        self.flush()?;
        self.mlp.adam_state()
    }

    /// Steps recorded and not yet submitted keep the setting they were recorded with: their
    /// dispatches and uniforms live on in the encoder when the plans are dropped.
    fn set_frozen_batchnorm(&mut self, frozen: bool) {
        self.mlp.set_frozen_bn(frozen);
    }

    fn set_output_stats(&mut self, mu: &[f32], sigma: &[f32]) -> Result<()> {
        self.out_stats.set(self.mlp.spec(), mu, sigma, &mut self.order)
    }

    fn train_step(
        &mut self,
        batch: &Batch,
        loss: &LossConfig,
        hp: &AdamHyper,
        seed: u32,
        step: u32,
    ) -> Result<()> {
        self.order.check_train_step()?;
        if losses_stale(&self.losses, &self.mlp, batch) {
            // The recorded steps bind the losses' buffers of their own batch shape.
            self.flush()?;
        }
        let losses = losses_for(&mut self.losses, &self.mlp, batch)?;
        let mut up = Uploads::default();
        losses.gather_batch(&mut up, batch, &self.out_stats.mu, &self.out_stats.sigma, loss)?;
        let mode = Mode::Train { seed, step };
        let rows = batch.samples();
        self.mlp.gather_forward(&mut up, &batch.input, rows, mode, Some(&batch.view_mask))?;
        self.mlp.gather_adam(&mut up, hp);
        let (mlp, losses) = (&self.mlp, self.losses.as_ref().expect("made above"));
        // Forward, losses, backward, Adam: one pass, nothing read back.
        let record = |pass: &mut wgpu::ComputePass<'_>| {
            mlp.record_forward(pass, mode);
            losses.record(mlp.kernels(), pass)?;
            mlp.record_backward(pass);
            mlp.record_adam(pass);
            Ok(())
        };
        if self.steps_per_submission <= 1 {
            up.apply(mlp.ctx());
            mlp.submit("training step", record)?;
        } else {
            let ctx = mlp.ctx();
            let mut pending = self.pending.lock().unwrap_or_else(|p| p.into_inner());
            if pending.is_some() && !self.staging.fits(&up) {
                let p = pending.take().expect("checked");
                ctx.scoped("submitting training steps", || ctx.queue.submit([p.enc.finish()]))?;
            }
            if pending.is_none() {
                self.staging.reset(ctx, &up, self.steps_per_submission);
                let enc = ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("training steps"),
                });
                *pending = Some(Pending { enc, steps: 0 });
            }
            let p = pending.as_mut().expect("made above");
            self.staging.stage(ctx, &mut p.enc, up);
            if let Err(e) = mlp.record_pass(&mut p.enc, "training step", record) {
                *pending = None;
                return Err(e);
            }
            p.steps += 1;
            if p.steps >= self.steps_per_submission {
                let p = pending.take().expect("recorded");
                let during = format!("submitting {} training steps", p.steps);
                ctx.scoped(&during, || ctx.queue.submit([p.enc.finish()]))?;
            }
        }
        self.order.ran_train_step();
        Ok(())
    }

    fn last_losses(&self) -> Result<LossTerms> {
        self.order.check_last_losses()?;
        self.flush()?;
        self.losses.as_ref().expect("a training step made the losses").read_terms(self.mlp.ctx())
    }

    fn predict(&mut self, input: &[f32], rows: usize) -> Result<Vec<f32>> {
        self.forward(input, rows, Mode::Eval)?;
        self.output()
    }
}

impl StepParts for GpuBackend {
    fn forward_masked(
        &mut self,
        input: &[f32],
        rows: usize,
        mode: Mode,
        row_mask: Option<&[f32]>,
    ) -> Result<()> {
        self.flush()?;
        self.mlp.prepare_forward(input, rows, mode, row_mask)?;
        self.order.ran_forward(mode);
        let mlp = &self.mlp;
        mlp.submit("forward pass", |pass| {
            mlp.record_forward(pass, mode);
            Ok(())
        })
    }

    fn output(&self) -> Result<Vec<f32>> {
        self.order.check_output()?;
        self.flush()?;
        self.mlp.output()
    }

    fn backward(&mut self, dout: &[f32]) -> Result<()> {
        self.order.check_backward()?;
        self.flush()?;
        self.mlp.prepare_backward(dout)?;
        let mlp = &self.mlp;
        mlp.submit("backward pass", |pass| {
            mlp.record_backward(pass);
            Ok(())
        })
    }

    fn grads(&self) -> Result<Vec<f32>> {
        self.flush()?;
        self.mlp.grads()
    }

    fn adam_step(&mut self, hp: &AdamHyper) -> Result<()> {
        self.flush()?;
        self.mlp.prepare_adam(hp);
        let mlp = &self.mlp;
        mlp.submit("Adam step", |pass| {
            mlp.record_adam(pass);
            Ok(())
        })
    }
}
