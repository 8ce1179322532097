//! [`Backend`] on the GPU: the network of `gpu::mlp` driven one submission per call. Nothing is
//! read back unless asked for (`output`, `params`, `grads`, ...).

use std::sync::Arc;

use crate::backend::{check_input, AdamHyper, Backend, Mode};
use crate::error::{Error, Result};
use crate::gpu::buffers;
use crate::gpu::context::Context;
use crate::gpu::mlp::GpuMlp;
use crate::model::{check_len, MlpSpec};

pub struct GpuBackend {
    pub(crate) mlp: GpuMlp,
    /// Whether the last forward ran in training mode (the backward pass needs one).
    trained_forward: bool,
}

impl GpuBackend {
    /// A backend for batches of up to `max_rows` samples, parameters from `seed` (the same
    /// parameters as `CpuBackend::new` with that seed).
    pub fn new(ctx: Arc<Context>, spec: &MlpSpec, max_rows: usize, seed: u64) -> Result<Self> {
        spec.validate()?;
        if max_rows == 0 {
            return Err(Error::size("max_rows", "a backend needs room for at least one sample"));
        }
        let mlp = GpuMlp::new(ctx, spec, max_rows)?;
        buffers::upload(&mlp.ctx, &mlp.params, &spec.init_params(seed));
        buffers::upload(&mlp.ctx, &mlp.state, &spec.init_state());
        Ok(GpuBackend { mlp, trained_forward: false })
    }

    pub fn context(&self) -> &Arc<Context> {
        &self.mlp.ctx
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
        check_len("bn_state", state.len(), self.mlp.sl.total)?;
        buffers::upload(&self.mlp.ctx, &self.mlp.state, state);
        Ok(())
    }
    fn bn_state(&self) -> Result<Vec<f32>> {
        buffers::read(&self.mlp.ctx, &self.mlp.state, self.mlp.sl.total)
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

    fn forward(&mut self, input: &[f32], rows: usize, mode: Mode) -> Result<()> {
        check_input(&self.mlp.spec, self.mlp.max_rows, input, rows)?;
        self.mlp.prepare(rows)?;
        buffers::upload(&self.mlp.ctx, &self.mlp.input, input);
        if let Mode::Train { seed, step } = mode {
            self.mlp.write_step(seed, step);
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
}
