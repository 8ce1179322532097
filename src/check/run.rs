//! Running the check: one seeded random batch, one training step per case on the CPU reference
//! and (when there is an adapter) on the GPU, from the same initial parameters, dropout seed and
//! step, then [`compare_step`] on what each backend holds afterwards.

use std::sync::Arc;

use crate::backend::{AdamHyper, Backend, Mode, StepParts};
use crate::check::compare::{compare_step, StepResult, TensorCheck};
use crate::check::random_batch::RandomBatch;
use crate::cpu::loss_step::loss_forward_backward;
use crate::cpu::CpuBackend;
use crate::data::batching::batch::Batch;
use crate::data::batching::normalize::Normalizer;
use crate::error::{Error, Result};
use crate::gpu::{Context, GpuBackend};
use crate::loss_config::{LossConfig, Projection, Supervision};
use crate::model::MlpSpec;

/// What to check. The defaults are the command line's.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckOptions {
    /// Seeds the rig, the initial parameters and the dropout masks.
    pub seed: u64,
    pub frames: usize,
    pub views: usize,
    pub hidden: usize,
    pub joints: usize,
    /// The weak cases to run, one per projection (the strong case does not project).
    pub projections: Vec<Projection>,
}

impl Default for CheckOptions {
    fn default() -> Self {
        CheckOptions {
            seed: 1,
            frames: 4,
            views: 6,
            hidden: 64,
            joints: 18,
            projections: vec![Projection::Orthographic, Projection::Perspective],
        }
    }
}

impl CheckOptions {
    /// Checks every size; the error names the option.
    pub fn validate(&self) -> Result<()> {
        let bad = |key: &str, msg: &str| {
            Err(Error::Config { key: format!("check.{key}"), msg: msg.into() })
        };
        if self.frames == 0 {
            return bad("frames", "must be at least 1");
        }
        if self.views < 2 {
            return bad("views", "must be at least 2: multi-view consistency needs two views");
        }
        if self.joints < 2 {
            return bad("joints", "must be at least 2: the root and one other joint");
        }
        if self.hidden == 0 {
            return bad("hidden", "must be at least 1");
        }
        if self.projections.is_empty() {
            return bad("projection", "no weak case to run");
        }
        Ok(())
    }
}

/// Everything both backends start from.
///
/// # Shapes
/// `params0`: flat parameter layout of `spec`; `bn0`: flat state layout; the batch as on [`Batch`]
/// with `input` (F*V, 2J) filled.
#[derive(Debug, Clone)]
pub struct CheckInputs {
    pub spec: MlpSpec,
    pub batch: Batch,
    /// Input (2D) and output (3D) normalisation statistics; `mu_3d`, `sigma_3d` are `mu_X`, `sigma_X`.
    pub norm: Normalizer,
    pub params0: Vec<f32>,
    pub bn0: Vec<f32>,
    pub hp: AdamHyper,
    /// Parameter-initialisation seed.
    pub init_seed: u64,
    /// Dropout seed and step of the training step.
    pub dropout_seed: u32,
    pub step: u32,
}

/// One case: a loss configuration, the reference's results and, when compared, the GPU's.
#[derive(Debug, Clone)]
pub struct CaseOutcome {
    /// `weak_orthographic`, `weak_perspective` or `strong`.
    pub name: String,
    pub loss: LossConfig,
    pub cpu: StepResult,
    /// The CPU network's training-mode output `X_N` (F*V, 3J) and `dL/dX_N` (F*V, 3J).
    pub x_n: Vec<f32>,
    pub dx_n: Vec<f32>,
    pub gpu: Option<StepResult>,
    pub checks: Vec<TensorCheck>,
}

/// The result of a whole check.
#[derive(Debug, Clone)]
pub struct CheckReport {
    /// The adapter the GPU side ran on.
    pub adapter: String,
    pub inputs: CheckInputs,
    pub cases: Vec<CaseOutcome>,
}

impl CheckReport {
    pub fn checks(&self) -> impl Iterator<Item = &TensorCheck> {
        self.cases.iter().flat_map(|c| c.checks.iter())
    }
    pub fn failures(&self) -> usize {
        self.checks().filter(|c| !c.ok()).count()
    }
    /// Every tensor of every case compared and within tolerance.
    pub fn ok(&self) -> bool {
        !self.cases.is_empty()
            && self.cases.iter().all(|c| c.gpu.is_some() && !c.checks.is_empty())
            && self.failures() == 0
    }
}

/// The case names and loss configurations of `opts`: the weak ones, then the strong one.
pub fn cases(opts: &CheckOptions) -> Vec<(String, LossConfig)> {
    let mut out: Vec<(String, LossConfig)> = opts
        .projections
        .iter()
        .map(|&p| {
            let name = match p {
                Projection::Orthographic => "weak_orthographic",
                Projection::Perspective => "weak_perspective",
            };
            (
                name.to_string(),
                LossConfig { supervision: Supervision::Weak, projection: p, ..LossConfig::paper() },
            )
        })
        .collect();
    out.push((
        "strong".into(),
        LossConfig { supervision: Supervision::Strong, ..LossConfig::paper() },
    ));
    out
}

/// Added to the seed for the rig that the input statistics come from.
pub const TRAIN_SEED_OFFSET: u64 = 1_000_003;

/// The seeded batch, statistics and initial state of `opts` (no backend involved).
pub fn prepare(opts: &CheckOptions) -> Result<CheckInputs> {
    opts.validate()?;
    // Dropout 0.1 rather than the paper's 0.5: both backends must draw the same mask from the
    // shared hash (a mismatch shows), while most units stay alive so gradients are not mostly 0.
    let spec = MlpSpec {
        joints: opts.joints,
        visibility_input: false,
        hidden: opts.hidden,
        blocks: 2,
        dropout: 0.1,
        window: 1,
    };
    spec.validate()?;
    let rig = RandomBatch::random(opts.seed, opts.frames, opts.views, opts.joints);
    // Input statistics from a separate "training set" rig, as training takes them from the
    // training split: with the batch's own statistics every input column has mean exactly 0, so a
    // view whose input is all 0 (root missing) lands on xhat = 0 in the first batch norm, i.e. on
    // the ReLU's kink, where rounding alone decides the gradient on either backend.
    let train = RandomBatch::random(
        opts.seed.wrapping_add(TRAIN_SEED_OFFSET),
        opts.frames.max(8),
        opts.views,
        opts.joints,
    );
    let norm = Normalizer {
        mu_3d: RandomBatch::f32s(&rig.mu),
        sigma_3d: RandomBatch::f32s(&rig.sigma),
        ..train.normalizer()
    };
    let batch = rig.batch_with_input(&norm, spec.visibility_input)?;
    Ok(CheckInputs {
        params0: spec.init_params(opts.seed),
        bn0: spec.init_state(),
        spec,
        batch,
        norm,
        // Weight decay on, so the check covers the decay term of the update too.
        hp: AdamHyper { weight_decay: 1e-4, ..AdamHyper::default() },
        init_seed: opts.seed,
        dropout_seed: (opts.seed as u32) ^ 0x5eed,
        step: 0,
    })
}

fn step_result(b: &dyn StepParts) -> Result<StepResult> {
    Ok(StepResult {
        losses: b.last_losses()?,
        grads: b.grads()?,
        params: b.params()?,
        bn_state: b.bn_state()?,
    })
}

/// One `train_step` of `loss` on `b`, from the inputs' initial parameters and state.
pub fn run_step(
    b: &mut dyn StepParts,
    inputs: &CheckInputs,
    loss: &LossConfig,
) -> Result<StepResult> {
    b.set_params(&inputs.params0)?;
    b.set_bn_state(&inputs.bn0)?;
    b.set_output_stats(&inputs.norm.mu_3d, &inputs.norm.sigma_3d)?;
    b.train_step(&inputs.batch, loss, &inputs.hp, inputs.dropout_seed, inputs.step)?;
    step_result(b)
}

/// The reference side of a case: the CPU step, plus the network output and `dL/dX_N` of the same
/// forward pass (from a second CPU backend, so the step itself goes through `train_step`).
pub fn reference_case(inputs: &CheckInputs, name: &str, loss: &LossConfig) -> Result<CaseOutcome> {
    let rows = inputs.batch.samples();
    let mut cpu = CpuBackend::new(&inputs.spec, rows, inputs.init_seed)?;
    let result = run_step(&mut cpu, inputs, loss)?;
    let mut fwd = CpuBackend::new(&inputs.spec, rows, inputs.init_seed)?;
    fwd.set_params(&inputs.params0)?;
    fwd.set_bn_state(&inputs.bn0)?;
    let mode = Mode::Train { seed: inputs.dropout_seed, step: inputs.step };
    fwd.forward_masked(&inputs.batch.input, rows, mode, Some(&inputs.batch.view_mask))?;
    let x_n = fwd.output()?;
    let (terms, dx_n) = loss_forward_backward(
        loss,
        &inputs.batch,
        &x_n,
        &inputs.norm.mu_3d,
        &inputs.norm.sigma_3d,
    )?;
    if terms != result.losses {
        return Err(Error::Internal {
            what: format!("check case {name}"),
            msg: format!("the CPU reference is not deterministic: train_step gave {:?}, the same forward pass {terms:?}", result.losses),
        });
    }
    Ok(CaseOutcome {
        name: name.into(),
        loss: *loss,
        cpu: result,
        x_n,
        dx_n,
        gpu: None,
        checks: Vec::new(),
    })
}

/// Every case's reference results (what `--dump` writes), without a GPU.
pub fn reference(opts: &CheckOptions) -> Result<(CheckInputs, Vec<CaseOutcome>)> {
    let inputs = prepare(opts)?;
    let cases = cases(opts)
        .iter()
        .map(|(n, l)| reference_case(&inputs, n, l))
        .collect::<Result<Vec<_>>>()?;
    Ok((inputs, cases))
}

/// Runs each reference case's step on the GPU of `ctx` and compares.
pub fn compare_on_gpu(
    ctx: Arc<Context>,
    inputs: CheckInputs,
    mut cases: Vec<CaseOutcome>,
) -> Result<CheckReport> {
    let rows = inputs.batch.samples();
    let adapter = ctx.describe();
    for case in &mut cases {
        // A fresh backend per case: each case is one step from the same starting point.
        let mut gpu = GpuBackend::new(ctx.clone(), &inputs.spec, rows, inputs.init_seed)?;
        let result = run_step(&mut gpu, &inputs, &case.loss)?;
        case.checks =
            compare_step(&case.name, &inputs.spec, &inputs.params0, &inputs.hp, &result, &case.cpu);
        case.gpu = Some(result);
    }
    Ok(CheckReport { adapter, inputs, cases })
}

/// The whole check on `ctx`: [`reference`] then [`compare_on_gpu`].
pub fn run_check(ctx: Arc<Context>, opts: &CheckOptions) -> Result<CheckReport> {
    let (inputs, cases) = reference(opts)?;
    compare_on_gpu(ctx, inputs, cases)
}
