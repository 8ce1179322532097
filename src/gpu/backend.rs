//! [`Backend`] on the GPU: the network of `gpu::mlp` driven one submission per call. Nothing is
//! read back unless asked for (`output`, `params`, `grads`, ...).

use std::sync::Arc;

use crate::backend::{check_input, check_output_stats, check_row_mask, AdamHyper, Backend, Mode};
use crate::data::batch::Batch;
use crate::gpu::loss::LossKernels;
use crate::loss_config::{LossConfig, LossTerms};
use crate::error::{Error, Result};
use crate::gpu::buffers;
use crate::gpu::context::Context;
use crate::gpu::linear_path::LinearPath;
use crate::gpu::mlp::GpuMlp;
use crate::gpu::plan::build_plan;
use crate::model::{check_len, MlpSpec};

pub struct GpuBackend {
    pub(crate) mlp: GpuMlp,
    /// Whether the last forward ran in training mode (the backward pass needs one).
    trained_forward: bool,
    /// Output statistics `mu_X`, `sigma_X` (3J).
    out_stats: Option<(Vec<f32>, Vec<f32>)>,
    /// The loss pipelines, made on the first training step for its number of views, with room
    /// for `max_rows / views` frames.
    losses: Option<LossKernels>,
    stepped: bool,
}

impl GpuBackend {
    /// A backend for batches of up to `max_rows` samples, parameters from `seed` (the same
    /// parameters as `CpuBackend::new` with that seed), its linear layers on the adapter's
    /// path (`LinearPath::choose`).
    pub fn new(ctx: Arc<Context>, spec: &MlpSpec, max_rows: usize, seed: u64) -> Result<Self> {
        Self::with_path(ctx, spec, max_rows, seed, None)
    }

    /// The same with the linear layers on `path` (`None`: the adapter's choice); an error says
    /// why a path cannot run here.
    pub fn with_path(ctx: Arc<Context>, spec: &MlpSpec, max_rows: usize, seed: u64, path: Option<LinearPath>) -> Result<Self> {
        spec.validate()?;
        if max_rows == 0 {
            return Err(Error::size("max_rows", "a backend needs room for at least one sample"));
        }
        let path = match path {
            Some(p) => LinearPath::check(p, &ctx, spec, max_rows)?,
            None => LinearPath::choose(&ctx, spec, max_rows)?,
        };
        let mlp = GpuMlp::new(ctx, spec, max_rows, path)?;
        buffers::upload(&mlp.ctx, &mlp.params, &spec.init_params(seed));
        buffers::upload(&mlp.ctx, &mlp.bn_running, &spec.init_state());
        Ok(GpuBackend { mlp, trained_forward: false, out_stats: None, losses: None, stepped: false })
    }

    pub fn context(&self) -> &Arc<Context> {
        &self.mlp.ctx
    }

    /// Which kernels run the linear layers.
    pub fn linear_path(&self) -> LinearPath {
        self.mlp.path
    }
}

impl Backend for GpuBackend {
    fn name(&self) -> String {
        format!("gpu ({})", self.mlp.ctx.info.name)
    }
    fn spec(&self) -> &MlpSpec {
        &self.mlp.spec
    }
    fn max_rows(&self) -> usize {
        self.mlp.max_rows
    }

    fn set_params(&mut self, params: &[f32]) -> Result<()> {
        check_len("params", params.len(), self.mlp.pl.layout.total)?;
        buffers::upload(&self.mlp.ctx, &self.mlp.params, params);
        Ok(())
    }
    fn params(&self) -> Result<Vec<f32>> {
        buffers::read(&self.mlp.ctx, &self.mlp.params, self.mlp.pl.layout.total)
    }
    fn grads(&self) -> Result<Vec<f32>> {
        buffers::read(&self.mlp.ctx, &self.mlp.grads, self.mlp.pl.layout.total)
    }
    fn set_bn_state(&mut self, state: &[f32]) -> Result<()> {
        check_len("bn_state", state.len(), self.mlp.running_layout.total)?;
        buffers::upload(&self.mlp.ctx, &self.mlp.bn_running, state);
        Ok(())
    }
    fn bn_state(&self) -> Result<Vec<f32>> {
        buffers::read(&self.mlp.ctx, &self.mlp.bn_running, self.mlp.running_layout.total)
    }
    fn set_adam_state(&mut self, m: &[f32], v: &[f32], t: u32) -> Result<()> {
        let n = self.mlp.pl.layout.total;
        check_len("adam.m", m.len(), n)?;
        check_len("adam.v", v.len(), n)?;
        buffers::upload(&self.mlp.ctx, &self.mlp.adam_m, m);
        buffers::upload(&self.mlp.ctx, &self.mlp.adam_v, v);
        self.mlp.t = t;
        Ok(())
    }
    fn adam_state(&self) -> Result<(Vec<f32>, Vec<f32>, u32)> {
        let n = self.mlp.pl.layout.total;
        Ok((buffers::read(&self.mlp.ctx, &self.mlp.adam_m, n)?, buffers::read(&self.mlp.ctx, &self.mlp.adam_v, n)?, self.mlp.t))
    }

    fn forward_masked(&mut self, input: &[f32], rows: usize, mode: Mode, row_mask: Option<&[f32]>) -> Result<()> {
        check_input(&self.mlp.spec, self.mlp.max_rows, input, rows)?;
        if let Some(m) = row_mask {
            check_row_mask(m, rows)?;
        }
        build_plan(&mut self.mlp, rows)?;
        buffers::upload(&self.mlp.ctx, &self.mlp.input, input);
        if let Mode::Train { seed, step } = mode {
            self.mlp.write_step(seed, step);
            self.mlp.write_row_mask(rows, row_mask);
        }
        self.mlp.rows = rows;
        self.trained_forward = matches!(mode, Mode::Train { .. });
        let mlp = &self.mlp;
        mlp.submit("forward pass", |pass| mlp.record_forward(pass, rows, mode))
    }

    fn output(&self) -> Result<Vec<f32>> {
        if self.mlp.rows == 0 {
            return Err(Error::size("output", "no forward pass has run yet"));
        }
        buffers::read(&self.mlp.ctx, self.mlp.output_buffer(), self.mlp.rows * self.mlp.spec.out_dim())
    }

    fn backward(&mut self, dout: &[f32]) -> Result<()> {
        if !self.trained_forward {
            return Err(Error::size("backward", "needs a training-mode forward pass first"));
        }
        let rows = self.mlp.rows;
        check_len("dout", dout.len(), rows * self.mlp.spec.out_dim())?;
        buffers::upload(&self.mlp.ctx, &self.mlp.dout, dout);
        let mlp = &self.mlp;
        mlp.submit("backward pass", |pass| mlp.record_backward(pass, rows))
    }

    fn adam_step(&mut self, hp: &AdamHyper) -> Result<()> {
        self.mlp.t += 1;
        self.mlp.write_adam(hp, self.mlp.t);
        let mlp = &self.mlp;
        mlp.submit("Adam step", |pass| mlp.record_adam(pass))
    }

    fn set_frozen_batchnorm(&mut self, frozen: bool) -> Result<()> {
        self.mlp.set_frozen_bn(frozen);
        Ok(())
    }

    fn set_output_stats(&mut self, mu: &[f32], sigma: &[f32]) -> Result<()> {
        check_output_stats(&self.mlp.spec, mu, sigma)?;
        self.out_stats = Some((mu.to_vec(), sigma.to_vec()));
        Ok(())
    }

    fn train_step(&mut self, batch: &Batch, loss: &LossConfig, hp: &AdamHyper, seed: u32, step: u32) -> Result<()> {
        let rows = batch.samples();
        check_input(&self.mlp.spec, self.mlp.max_rows, &batch.input, rows)?;
        check_row_mask(&batch.view_mask, rows)?;
        let (mu, sigma) = self.out_stats.as_ref().ok_or_else(|| Error::size("train_step", "set_output_stats was never called"))?;
        let ctx = self.mlp.ctx.clone();
        let fits = |k: &LossKernels| k.capacity() == (self.mlp.max_rows / batch.views, batch.views);
        if !self.losses.as_ref().is_some_and(fits) {
            let frames = self.mlp.max_rows / batch.views.max(1);
            self.losses = Some(LossKernels::new(&ctx, frames, batch.views, self.mlp.spec.joints)?);
        }
        let losses = self.losses.as_mut().expect("made above");
        losses.write_batch(&ctx, batch, mu, sigma, loss)?;
        build_plan(&mut self.mlp, rows)?;
        buffers::upload(&ctx, &self.mlp.input, &batch.input);
        self.mlp.write_step(seed, step);
        self.mlp.write_row_mask(rows, Some(&batch.view_mask));
        self.mlp.t += 1;
        self.mlp.write_adam(hp, self.mlp.t);
        self.mlp.rows = rows;
        let (mlp, losses) = (&self.mlp, self.losses.as_ref().expect("made above"));
        // Forward, losses, backward, Adam: one encoder, one submission, nothing read back.
        ctx.scoped("training step", || -> Result<()> {
            let mut enc = ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("training step") });
            {
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("forward"), timestamp_writes: None });
                mlp.record_forward(&mut pass, rows, Mode::Train { seed, step });
            }
            losses.encode(&ctx, &mut enc, mlp.output_buffer(), &mlp.dout)?;
            {
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("backward"), timestamp_writes: None });
                mlp.record_backward(&mut pass, rows);
                mlp.record_adam(&mut pass);
            }
            ctx.queue.submit([enc.finish()]);
            Ok(())
        })??;
        self.trained_forward = true;
        self.stepped = true;
        Ok(())
    }

    fn last_losses(&self) -> Result<LossTerms> {
        match (&self.losses, self.stepped) {
            (Some(l), true) => l.read_terms(&self.mlp.ctx),
            _ => Err(Error::size("losses", "no training step has run yet")),
        }
    }
}
