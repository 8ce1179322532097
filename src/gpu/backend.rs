//! [`Backend`] on the GPU: the network of `gpu::mlp` and the losses of `gpu::loss` driven one
//! submission per call. Nothing is read back unless asked for (`output`, `params`, `grads`, ...).

use std::sync::Arc;

use crate::backend::{
    check_output_stats, AdamHyper, Backend, CallOrder, KernelReport, Mode, StepParts,
};
use crate::data::batching::batch::Batch;
use crate::error::{Error, Result};
use crate::gpu::context::Context;
use crate::gpu::kernels::{Dispatch, Kernels};
use crate::gpu::loss::LossKernels;
use crate::gpu::mlp::{GpuMlp, MlpMemory};
use crate::gpu::tiles::{TileChoice, TileSetting};
use crate::loss_config::{LossConfig, LossTerms};
use crate::model::MlpSpec;

pub struct GpuBackend {
    mlp: GpuMlp,
    /// The losses, made on the first training step for its number of views, with room for
    /// `max_rows / views` frames.
    losses: Option<LossKernels>,
    /// Output statistics `mu_X`, `sigma_X` (3J), once set.
    out_stats: (Vec<f32>, Vec<f32>),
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
        spec.validate()?;
        if max_rows == 0 {
            return Err(Error::size("max_rows", "a backend needs room for at least one sample"));
        }
        let mlp = GpuMlp::new(ctx, spec, max_rows, tiles)?;
        mlp.set_params(&spec.init_params(seed))?;
        mlp.set_bn_state(&spec.init_state())?;
        Ok(GpuBackend {
            mlp,
            losses: None,
            out_stats: (Vec::new(), Vec::new()),
            order: CallOrder::default(),
        })
    }

    pub fn context(&self) -> &Arc<Context> {
        self.mlp.ctx()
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
        self.mlp.set_params(params)
    }
    fn params(&self) -> Result<Vec<f32>> {
        self.mlp.params()
    }
    fn set_bn_state(&mut self, state: &[f32]) -> Result<()> {
        self.mlp.set_bn_state(state)
    }
    fn bn_state(&self) -> Result<Vec<f32>> {
        self.mlp.bn_state()
    }
    fn set_adam_state(&mut self, m: &[f32], v: &[f32], t: u32) -> Result<()> {
        self.mlp.set_adam_state(m, v, t)
    }
    fn adam_state(&self) -> Result<(Vec<f32>, Vec<f32>, u32)> {
        self.mlp.adam_state()
    }

    fn set_frozen_batchnorm(&mut self, frozen: bool) -> Result<()> {
        self.mlp.set_frozen_bn(frozen);
        Ok(())
    }

    fn set_output_stats(&mut self, mu: &[f32], sigma: &[f32]) -> Result<()> {
        check_output_stats(self.mlp.spec(), mu, sigma)?;
        self.out_stats = (mu.to_vec(), sigma.to_vec());
        self.order.set_output_stats();
        Ok(())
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
        let losses = losses_for(&mut self.losses, &self.mlp, batch)?;
        losses.write_batch(self.mlp.ctx(), batch, &self.out_stats.0, &self.out_stats.1, loss)?;
        let mode = Mode::Train { seed, step };
        self.mlp.prepare_forward(&batch.input, batch.samples(), mode, Some(&batch.view_mask))?;
        self.mlp.prepare_adam(hp);
        let (mlp, losses) = (&self.mlp, self.losses.as_ref().expect("made above"));
        // Forward, losses, backward, Adam: one pass, one submission, nothing read back.
        mlp.submit("training step", |pass| {
            mlp.record_forward(pass, mode);
            losses.record(mlp.kernels(), pass)?;
            mlp.record_backward(pass);
            mlp.record_adam(pass);
            Ok(())
        })?;
        self.order.ran_train_step();
        Ok(())
    }

    fn last_losses(&self) -> Result<LossTerms> {
        self.order.check_last_losses()?;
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
        self.mlp.output()
    }

    fn backward(&mut self, dout: &[f32]) -> Result<()> {
        self.order.check_backward()?;
        self.mlp.prepare_backward(dout)?;
        let mlp = &self.mlp;
        mlp.submit("backward pass", |pass| {
            mlp.record_backward(pass);
            Ok(())
        })
    }

    fn grads(&self) -> Result<Vec<f32>> {
        self.mlp.grads()
    }

    fn adam_step(&mut self, hp: &AdamHyper) -> Result<()> {
        self.mlp.prepare_adam(hp);
        let mlp = &self.mlp;
        mlp.submit("Adam step", |pass| {
            mlp.record_adam(pass);
            Ok(())
        })
    }
}
