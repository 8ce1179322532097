//! The `Backend` trait: what the training loop asks of a compute backend. `cpu::CpuBackend` (the
//! reference) and `gpu::GpuBackend` (wgpu) implement it with the same parameters in the same flat
//! layout (`model::MlpSpec::param_layout`), so a test can run N steps on both and compare every
//! tensor; `StepParts` adds the parts of a step one call at a time, for `check` and the tests, and
//! `CallOrder` the checks, shared by both, that those calls come in an order that means something.
//! Nothing here names a wgpu type.

use crate::data::batching::batch::Batch;
use crate::error::{Error, Result};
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

/// How one matrix product of the network runs, as a backend reports it (the GPU's linear
/// tiles, `gpu::tiles`): for logs and the run folder's `backend.json`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ProductKernel {
    /// `forward`, `backward_input` or `backward_weight`.
    pub product: String,
    /// C (m, n) = A (m, k) B (k, n).
    pub m: usize,
    pub n: usize,
    pub k: usize,
    /// The tile's name (`64x128x16/4x8`).
    pub tile: String,
    /// `tuned` (timed now), `cached`, `small` (too small to time) or `forced` (named).
    pub source: String,
}

/// What a backend says of its kernels: the tile setting, where its choices are cached, and each
/// distinct product (empty on the CPU).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct KernelReport {
    pub linear_tile: Option<String>,
    pub tile_cache: Option<String>,
    pub products: Vec<ProductKernel>,
    /// Lines for the user (a damaged tile cache rebuilt, one that could not be written).
    pub notes: Vec<String>,
}

/// A compute backend for the lifting network: what the training loop, evaluation, prediction and
/// checkpoints ask of it. The parts of one step, called one at a time, are [`StepParts`].
///
/// # Shapes
/// - parameters, gradients, Adam moments: flat, `spec().param_layout().layout.total`
/// - batch-norm state: flat, `spec().state_layout().total`
/// - input: (rows, in_dim); output and its gradient: (rows, 3J)
pub trait Backend {
    /// A short name for logs: `cpu`, or `gpu (<adapter>)`.
    fn name(&self) -> String;
    /// How the backend's products run (the GPU's tiles); nothing to say by default.
    fn kernel_report(&self) -> KernelReport {
        KernelReport::default()
    }
    fn spec(&self) -> &MlpSpec;
    /// The largest batch (rows) this backend was built for.
    fn max_rows(&self) -> usize;

    fn set_params(&mut self, params: &[f32]) -> Result<()>;
    fn params(&self) -> Result<Vec<f32>>;
    fn set_bn_state(&mut self, state: &[f32]) -> Result<()>;
    fn bn_state(&self) -> Result<Vec<f32>>;
    /// Adam's first and second moments and its step count.
    fn set_adam_state(&mut self, m: &[f32], v: &[f32], t: u32) -> Result<()>;
    fn adam_state(&self) -> Result<(Vec<f32>, Vec<f32>, u32)>;

    /// With `frozen`, training-mode batch norm normalises with the running statistics, as
    /// evaluation does, and leaves them unchanged (gamma and beta still train): for adapting a
    /// trained network on small batches of one person, whose own statistics would differ from
    /// the population's it was trained on (`cpu::batchnorm`, "Frozen"). Off by default.
    /// Neither backend can fail here: the setting takes effect from the next forward pass.
    fn set_frozen_batchnorm(&mut self, frozen: bool);

    /// Sets the training set's statistics of the network output, `mu_X` and `sigma_X` (3J), that
    /// un-normalise it before the losses (`X = X_N sigma_X + mu_X`).
    fn set_output_stats(&mut self, mu: &[f32], sigma: &[f32]) -> Result<()>;

    /// One whole training step on `batch`: forward (training mode, dropout of `seed`, `step`,
    /// batch-norm statistics over the batch's real views), the losses of `loss`, backward, and
    /// Adam with `hp`. On the GPU this is one submission with no read-back.
    fn train_step(
        &mut self,
        batch: &Batch,
        loss: &LossConfig,
        hp: &AdamHyper,
        seed: u32,
        step: u32,
    ) -> Result<()>;

    /// The loss terms of the last `train_step` (on the GPU this reads them back).
    fn last_losses(&self) -> Result<LossTerms>;

    /// The network's evaluation-mode output (rows, 3J) for `input` (rows, in_dim).
    fn predict(&mut self, input: &[f32], rows: usize) -> Result<Vec<f32>>;
}

/// The parts of a training step, one call each, for `mvlift check` and the tests that compare
/// the backends op by op; the training loop calls [`Backend::train_step`] instead.
pub trait StepParts: Backend {
    /// Runs the network on `rows` samples, every row real; keeps what `backward` needs in
    /// training mode.
    fn forward(&mut self, input: &[f32], rows: usize, mode: Mode) -> Result<()> {
        self.forward_masked(input, rows, mode, None)
    }
    /// [`StepParts::forward`] with the training batch-norm statistics over the rows that
    /// `row_mask` (rows) marks real (1; 0 = a padding view), as `train_step` runs it with the
    /// batch's `view_mask`; `None`: every row. Evaluation ignores the mask (it normalises with
    /// the running statistics). A mask with no real row is an error ([`check_row_mask`]).
    fn forward_masked(
        &mut self,
        input: &[f32],
        rows: usize,
        mode: Mode,
        row_mask: Option<&[f32]>,
    ) -> Result<()>;
    /// The output of the last `forward`, (rows, 3J).
    fn output(&self) -> Result<Vec<f32>>;
    /// Back-propagates `dout` (rows, 3J) through the last training `forward` (with its row mask),
    /// writing every parameter gradient.
    fn backward(&mut self, dout: &[f32]) -> Result<()>;
    /// Gradients of the last `backward` (or of the last `train_step`'s).
    fn grads(&self) -> Result<Vec<f32>>;
    /// One Adam step over every parameter with the current gradients.
    fn adam_step(&mut self, hp: &AdamHyper) -> Result<()>;
}

/// What a backend has run that later calls depend on, and the one check of each dependency,
/// for both backends: a call that comes too early is [`Error::CallOrder`], naming the call and
/// what must come first.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CallOrder {
    /// The mode of the last forward pass (its own or a training step's), if any.
    forward: Option<ForwardKind>,
    output_stats: bool,
    stepped: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ForwardKind {
    Train,
    Eval,
}

impl CallOrder {
    /// A forward pass in `mode` ran.
    pub fn ran_forward(&mut self, mode: Mode) {
        self.forward = Some(match mode {
            Mode::Train { .. } => ForwardKind::Train,
            Mode::Eval => ForwardKind::Eval,
        });
    }

    /// `set_output_stats` succeeded.
    pub fn set_output_stats(&mut self) {
        self.output_stats = true;
    }

    /// A training step ran (its forward pass in training mode).
    pub fn ran_train_step(&mut self) {
        self.forward = Some(ForwardKind::Train);
        self.stepped = true;
    }

    /// `output` reads the last forward pass.
    pub fn check_output(&self) -> Result<()> {
        match self.forward {
            Some(_) => Ok(()),
            None => Err(Error::call_order("output", "no forward pass has run yet")),
        }
    }

    /// `backward` goes through the last forward pass, which must have been a training one.
    pub fn check_backward(&self) -> Result<()> {
        match self.forward {
            Some(ForwardKind::Train) => Ok(()),
            _ => Err(Error::call_order("backward", "it needs a training-mode forward pass first")),
        }
    }

    /// `train_step` un-normalises the output with the statistics of `set_output_stats`.
    pub fn check_train_step(&self) -> Result<()> {
        if self.output_stats {
            return Ok(());
        }
        Err(Error::call_order("train_step", "set_output_stats was never called"))
    }

    /// `last_losses` reads the last training step's terms.
    pub fn check_last_losses(&self) -> Result<()> {
        if self.stepped {
            return Ok(());
        }
        Err(Error::call_order("last_losses", "no training step has run yet"))
    }
}

/// What both backends' constructors check first: a valid spec and room for at least one sample.
pub fn check_new(spec: &MlpSpec, max_rows: usize) -> Result<()> {
    spec.validate()?;
    if max_rows == 0 {
        return Err(Error::size("max_rows", "a backend needs room for at least one sample"));
    }
    Ok(())
}

/// The training set's statistics of the network output, `mu_X` and `sigma_X` (3J), as both
/// backends keep them for the losses ([`Backend::set_output_stats`]); empty until set.
#[derive(Debug, Clone, Default)]
pub struct OutputStats {
    pub mu: Vec<f32>,
    pub sigma: Vec<f32>,
}

impl OutputStats {
    /// Checks `mu` and `sigma` against `spec` ([`check_output_stats`]), keeps them and tells
    /// `order` that they are set.
    pub fn set(
        &mut self,
        spec: &MlpSpec,
        mu: &[f32],
        sigma: &[f32],
        order: &mut CallOrder,
    ) -> Result<()> {
        check_output_stats(spec, mu, sigma)?;
        (self.mu, self.sigma) = (mu.to_vec(), sigma.to_vec());
        order.set_output_stats();
        Ok(())
    }
}

/// Checks a pair of output statistics against the spec; the error names the tensor.
fn check_output_stats(spec: &MlpSpec, mu: &[f32], sigma: &[f32]) -> Result<()> {
    let n = spec.out_dim();
    if mu.len() != n {
        return Err(Error::shape("mu_X", &[n], &[mu.len()]));
    }
    if sigma.len() != n {
        return Err(Error::shape("sigma_X", &[n], &[sigma.len()]));
    }
    if let Some(i) = mu.iter().chain(sigma).position(|v| !v.is_finite()) {
        return Err(Error::NonFinite {
            what: "output statistics".into(),
            msg: format!("element {i} of mu_X ++ sigma_X is not finite"),
        });
    }
    Ok(())
}

/// Checks a batch's input against the spec and the backend's capacity.
pub fn check_input(spec: &MlpSpec, max_rows: usize, input: &[f32], rows: usize) -> Result<()> {
    if rows == 0 {
        return Err(Error::size("batch", "zero rows: a batch needs at least one sample"));
    }
    if rows > max_rows {
        return Err(Error::size(
            "batch",
            format!("{rows} rows exceed the backend's capacity of {max_rows}"),
        ));
    }
    if input.len() != rows * spec.in_dim() {
        return Err(Error::shape("input", &[rows, spec.in_dim()], &[input.len()]));
    }
    Ok(())
}

/// Checks a row mask of `rows` rows (the batch's `view_mask`, (F, V) flattened): one value per
/// row, each 0 or 1, at least one 1 (batch norm's statistics need a real row).
pub fn check_row_mask(row_mask: &[f32], rows: usize) -> Result<()> {
    if row_mask.len() != rows {
        return Err(Error::shape("row_mask", &[rows], &[row_mask.len()]));
    }
    if let Some(b) = row_mask.iter().position(|&m| m != 0.0 && m != 1.0) {
        return Err(Error::invalid(
            "row_mask",
            format!("row {b} has weight {}, a row is real (1) or padding (0)", row_mask[b]),
        ));
    }
    if !row_mask.contains(&1.0) {
        return Err(Error::size(
            "row_mask",
            format!("none of the {rows} rows is a real view: batch norm needs at least one"),
        ));
    }
    Ok(())
}
