//! The `Backend` trait: what the training loop asks of a compute backend. `cpu::CpuBackend` (the
//! reference) and `gpu::GpuBackend` (wgpu) implement it with the same parameters in the same flat
//! layout (`model::MlpSpec::param_layout`), so a test can run N steps on both and compare every
//! tensor. Nothing here names a wgpu type.

use crate::data::batch::Batch;
use crate::error::Result;
use crate::loss_config::{LossConfig, LossTerms};
use crate::model::MlpSpec;

/// Training (batch statistics, dropout with the mask of this seed and step) or evaluation
/// (running statistics, no dropout).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    Train { seed: u32, step: u32 },
    Eval,
}

/// Adam's hyper-parameters for one step (the learning rate already decayed for the epoch).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdamHyper {
    pub lr: f32,
    pub beta1: f32,
    pub beta2: f32,
    pub eps: f32,
    pub weight_decay: f32,
}

impl AdamHyper {
    /// `(1 - beta1^t, 1 - beta2^t)`, computed once on the host in f64 for both backends.
    pub fn bias_corrections(&self, t: u32) -> (f32, f32) {
        let t = t as i32;
        ((1.0 - (self.beta1 as f64).powi(t)) as f32, (1.0 - (self.beta2 as f64).powi(t)) as f32)
    }
}

impl Default for AdamHyper {
    fn default() -> Self {
        AdamHyper { lr: 5e-4, beta1: 0.9, beta2: 0.999, eps: 1e-8, weight_decay: 0.0 }
    }
}

/// A compute backend for the lifting network.
///
/// # Shapes
/// - parameters, gradients, Adam moments: flat, `spec().param_layout().layout.total`
/// - batch-norm state: flat, `spec().state_layout().total`
/// - input: (rows, in_dim); output and its gradient: (rows, 3J)
pub trait Backend {
    /// A short name for logs: `cpu`, or `gpu (<adapter>)`.
    fn name(&self) -> String;
    fn spec(&self) -> &MlpSpec;
    /// The largest batch (rows) this backend was built for.
    fn max_rows(&self) -> usize;

    fn set_params(&mut self, params: &[f32]) -> Result<()>;
    fn params(&self) -> Result<Vec<f32>>;
    /// Gradients of the last `backward`.
    fn grads(&self) -> Result<Vec<f32>>;
    fn set_bn_state(&mut self, state: &[f32]) -> Result<()>;
    fn bn_state(&self) -> Result<Vec<f32>>;
    /// Adam's first and second moments and its step count.
    fn set_adam_state(&mut self, m: &[f32], v: &[f32], t: u32) -> Result<()>;
    fn adam_state(&self) -> Result<(Vec<f32>, Vec<f32>, u32)>;

    /// Runs the network on `rows` samples, every row real; keeps what `backward` needs in
    /// training mode.
    fn forward(&mut self, input: &[f32], rows: usize, mode: Mode) -> Result<()> {
        self.forward_masked(input, rows, mode, None)
    }
    /// [`Backend::forward`] with the training batch-norm statistics over the rows that
    /// `row_mask` (rows) marks real (1; 0 = a padding view), as `train_step` runs it with the
    /// batch's `view_mask`; `None`: every row. Evaluation ignores the mask (it normalises with
    /// the running statistics). A mask with no real row is an error ([`check_row_mask`]).
    fn forward_masked(&mut self, input: &[f32], rows: usize, mode: Mode, row_mask: Option<&[f32]>) -> Result<()>;
    /// The output of the last `forward`, (rows, 3J).
    fn output(&self) -> Result<Vec<f32>>;
    /// Back-propagates `dout` (rows, 3J) through the last training `forward` (with its row mask),
    /// writing every parameter gradient.
    fn backward(&mut self, dout: &[f32]) -> Result<()>;
    /// One Adam step over every parameter with the current gradients.
    fn adam_step(&mut self, hp: &AdamHyper) -> Result<()>;

    /// With `frozen`, training-mode batch norm normalises with the running statistics, as
    /// evaluation does, and leaves them unchanged (gamma and beta still train): for adapting a
    /// trained network on small batches of one person, whose own statistics would differ from
    /// the population's it was trained on (`cpu::batchnorm`, "Frozen"). Off by default.
    fn set_frozen_batchnorm(&mut self, frozen: bool) -> Result<()>;

    /// Sets the training set's statistics of the network output, `mu_X` and `sigma_X` (3J), that
    /// un-normalise it before the losses (`X = X_N sigma_X + mu_X`).
    fn set_output_stats(&mut self, mu: &[f32], sigma: &[f32]) -> Result<()>;

    /// One whole training step on `batch`: forward (training mode, dropout of `seed`, `step`),
    /// the losses of `loss`, backward, and Adam with `hp`. On the GPU this is one submission with
    /// no read-back.
    fn train_step(&mut self, batch: &Batch, loss: &LossConfig, hp: &AdamHyper, seed: u32, step: u32) -> Result<()>;

    /// The loss terms of the last `train_step` (on the GPU this reads them back).
    fn last_losses(&self) -> Result<LossTerms>;

    /// The network's evaluation-mode output (rows, 3J) for `input` (rows, in_dim).
    fn predict(&mut self, input: &[f32], rows: usize) -> Result<Vec<f32>> {
        self.forward(input, rows, Mode::Eval)?;
        self.output()
    }
}

/// Checks a pair of output statistics against the spec; the error names the tensor.
pub fn check_output_stats(spec: &MlpSpec, mu: &[f32], sigma: &[f32]) -> Result<()> {
    use crate::error::Error;
    let n = spec.out_dim();
    if mu.len() != n {
        return Err(Error::shape("mu_X", &[n], &[mu.len()]));
    }
    if sigma.len() != n {
        return Err(Error::shape("sigma_X", &[n], &[sigma.len()]));
    }
    if let Some(i) = mu.iter().chain(sigma).position(|v| !v.is_finite()) {
        return Err(Error::NonFinite { what: "output statistics".into(), msg: format!("element {i} of mu_X ++ sigma_X is not finite") });
    }
    Ok(())
}

/// Checks a batch's input against the spec and the backend's capacity.
pub fn check_input(spec: &MlpSpec, max_rows: usize, input: &[f32], rows: usize) -> Result<()> {
    use crate::error::Error;
    if rows == 0 {
        return Err(Error::size("batch", "zero rows: a batch needs at least one sample"));
    }
    if rows > max_rows {
        return Err(Error::size("batch", format!("{rows} rows exceed the backend's capacity of {max_rows}")));
    }
    if input.len() != rows * spec.in_dim() {
        return Err(Error::shape("input", &[rows, spec.in_dim()], &[input.len()]));
    }
    Ok(())
}

/// Checks a row mask of `rows` rows (the batch's `view_mask`, (F, V) flattened): one value per
/// row, each 0 or 1, at least one 1 (batch norm's statistics need a real row).
pub fn check_row_mask(row_mask: &[f32], rows: usize) -> Result<()> {
    use crate::error::Error;
    if row_mask.len() != rows {
        return Err(Error::shape("row_mask", &[rows], &[row_mask.len()]));
    }
    if let Some(b) = row_mask.iter().position(|&m| m != 0.0 && m != 1.0) {
        return Err(Error::size("row_mask", format!("row {b} has weight {}, a row is real (1) or padding (0)", row_mask[b])));
    }
    if !row_mask.contains(&1.0) {
        return Err(Error::size("row_mask", format!("none of the {rows} rows is a real view: batch norm needs at least one")));
    }
    Ok(())
}
