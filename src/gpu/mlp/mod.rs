//! The whole network on the GPU: its buffers, its kernels, and the cache of dispatch plans of the
//! training forward, the evaluation forward and the backward pass ([`plan`], which walks the
//! wiring of `model.rs`), one per batch size. Everything is made once: kernels at construction,
//! buffers for `max_rows` samples, a plan on the first batch of its size. A call writes its inputs
//! (`prepare_*`), records dispatches (`record_*`) and submits; nothing outside this module reaches
//! into the buffers.

mod memory;
mod plan;

pub use memory::MlpMemory;

use std::collections::HashMap;
use std::sync::Arc;

use bytemuck::Zeroable;

use crate::backend::{check_input, check_row_mask, AdamHyper, Mode};
use crate::error::Result;
use crate::gpu::buffers;
use crate::gpu::context::Context;
use crate::gpu::kernels::adam::{self, AdamStep, AdamUniform};
use crate::gpu::kernels::batchnorm::StepUniform;
use crate::gpu::kernels::linear::Product;
use crate::gpu::kernels::linear_tile::LinearTile;
use crate::gpu::kernels::{Bind, Dispatch, Kernels};
use crate::gpu::tiles::{TileChoice, TileSetting};
use crate::gpu::uploads::Uploads;
use crate::model::{check_len, Act, Grad, Layout, MlpSpec, ParamLayout};
use plan::Plan;

/// The network on the device.
///
/// # Shapes
/// params, grads, adam_m, adam_v (P = layout total); bn_state (S = state layout total);
/// input (R, in); row_mask (R) the training batch's real rows (1) and padding views (0);
/// per layer l with a batch norm: a[l], dz[l], da[l] (R, H), stats[l] (2, H);
/// z[l] (R, out_l) for every linear layer (z[last] = output (R, 3J));
/// hsum[k], dbranch[k] (R, H) per block; dh[k] (R, H) for k = 0..=blocks; dout (R, 3J);
/// zeros (max(H, 3J)); hsum_stand_in (4). R = max_rows.
pub struct GpuMlp {
    ctx: Arc<Context>,
    spec: MlpSpec,
    pl: ParamLayout,
    /// Where each batch norm's running statistics live in `bn_state`.
    state_layout: Layout,
    max_rows: usize,
    /// The tile of each linear layer's products, indexed by layer then [`Product`].
    tiles: Vec<[LinearTile; 3]>,
    /// How they were chosen.
    tile_choice: TileChoice,
    kernels: Kernels,
    params: wgpu::Buffer,
    grads: wgpu::Buffer,
    adam_m: wgpu::Buffer,
    adam_v: wgpu::Buffer,
    /// Batch-norm running statistics, [running mean; running variance] per layer.
    bn_state: wgpu::Buffer,
    input: wgpu::Buffer,
    row_mask: wgpu::Buffer,
    z: Vec<wgpu::Buffer>,
    a: Vec<wgpu::Buffer>,
    stats: Vec<wgpu::Buffer>,
    hsum: Vec<wgpu::Buffer>,
    dz: Vec<wgpu::Buffer>,
    da: Vec<wgpu::Buffer>,
    dbranch: Vec<wgpu::Buffer>,
    dh: Vec<wgpu::Buffer>,
    dout: wgpu::Buffer,
    /// Zeros standing in for the bias of linear layers that have none, and for the `skip` of the
    /// batch norms that end no residual block (their uniform's `residual = 0`: never read).
    zeros: wgpu::Buffer,
    /// Stands in for the `hsum` of those batch norms (never written).
    hsum_stand_in: wgpu::Buffer,
    step_uniform: wgpu::Buffer,
    adam_uniform: wgpu::Buffer,
    adam_dispatch: Dispatch,
    plans: HashMap<usize, Plan>,
    /// Training-mode batch norm normalises with the running statistics and keeps them (written
    /// into every plan's batch-norm uniforms: changing it drops the cached plans).
    frozen_bn: bool,
    /// Rows of the last forward pass (0: none yet).
    rows: usize,
    t: u32,
}

/// Dropping the network waits for the work it submitted. Mesa's lavapipe compiles a kernel's
/// machine code on its queue thread at the first dispatch; if the process exits while that thread
/// is still compiling (a step submitted and never read back, as a test that only checks an error
/// does), LLVM's exit-time destructors run under it and the process dies with SIGSEGV after every
/// test passed (about 1 run in 30 of such a test binary, before this wait).
impl Drop for GpuMlp {
    fn drop(&mut self) {
        let _ = self.ctx.device.poll(wgpu::PollType::wait_indefinitely());
    }
}

impl GpuMlp {
    /// The network for batches of up to `max_rows`, every kernel of the registry built, the
    /// products' tiles chosen by `tiles` for batches of `max_rows` (`gpu::tiles`).
    pub fn new(
        ctx: Arc<Context>,
        spec: &MlpSpec,
        max_rows: usize,
        tiles: TileSetting,
    ) -> Result<GpuMlp> {
        let pl = spec.param_layout();
        let kernels = Kernels::build(&ctx)?;
        let tile_choice = crate::gpu::tiles::choose(&ctx, &kernels, spec, max_rows, tiles)?;
        let tiles = tile_choice.tiles();
        let (h, r, p) = (spec.hidden, max_rows, pl.layout.total);
        let nb = spec.num_batchnorm();
        let c = &ctx;
        let many = |name: &str, count: usize, len: usize| -> Vec<wgpu::Buffer> {
            (0..count).map(|i| buffers::storage(c, &format!("{name}{i}"), len)).collect()
        };
        let z = pl
            .linears
            .iter()
            .enumerate()
            .map(|(l, lin)| buffers::storage(c, &format!("z{l}"), r * lin.out_dim))
            .collect();
        let adam_uniform = buffers::uniform(c, "adam", &AdamUniform::zeroed());
        let (params, grads) = (buffers::storage(c, "params", p), buffers::storage(c, "grads", p));
        let (adam_m, adam_v) = (buffers::storage(c, "adam_m", p), buffers::storage(c, "adam_v", p));
        let adam_bindings = AdamStep {
            hp: Bind::whole(&adam_uniform),
            params: Bind::whole(&params),
            grads: Bind::whole(&grads),
            m: Bind::whole(&adam_m),
            v: Bind::whole(&adam_v),
        };
        let adam_dispatch = adam::adam_step(&kernels, c, adam_bindings, p);
        let state_layout = spec.state_layout();
        let mlp = GpuMlp {
            spec: spec.clone(),
            max_rows,
            params,
            grads,
            adam_m,
            adam_v,
            bn_state: buffers::storage(c, "bn_state", state_layout.total),
            input: buffers::storage(c, "input", r * spec.in_dim()),
            row_mask: buffers::storage(c, "row_mask", r),
            z,
            a: many("a", nb, r * h),
            stats: many("stats", nb, 2 * h),
            hsum: many("hsum", spec.blocks, r * h),
            dz: many("dz", nb, r * h),
            da: many("da", nb, r * h),
            dbranch: many("dbranch", spec.blocks, r * h),
            dh: many("dh", spec.blocks + 1, r * h),
            dout: buffers::storage(c, "dout", r * spec.out_dim()),
            zeros: buffers::storage(c, "zeros", h.max(spec.out_dim())),
            hsum_stand_in: buffers::storage(c, "hsum stand-in", 4),
            step_uniform: buffers::uniform(c, "step", &StepUniform::zeroed()),
            adam_uniform,
            adam_dispatch,
            tiles,
            tile_choice,
            kernels,
            plans: HashMap::new(),
            frozen_bn: false,
            rows: 0,
            t: 0,
            pl,
            state_layout,
            ctx,
        };
        mlp.ctx.check("allocating the network's buffers")?;
        Ok(mlp)
    }

    pub fn ctx(&self) -> &Arc<Context> {
        &self.ctx
    }

    pub fn spec(&self) -> &MlpSpec {
        &self.spec
    }

    pub fn max_rows(&self) -> usize {
        self.max_rows
    }

    /// How the products' tiles were chosen, and which.
    pub fn tile_choice(&self) -> &TileChoice {
        &self.tile_choice
    }

    /// The tile of linear layer `l`'s `product`.
    pub fn tile(&self, l: usize, product: Product) -> LinearTile {
        self.tiles[l][product as usize]
    }

    /// The kernels the network's dispatches were made with (the losses' too).
    pub fn kernels(&self) -> &Kernels {
        &self.kernels
    }

    /// The output buffer (R, 3J): what the losses read.
    pub fn output_buffer(&self) -> &wgpu::Buffer {
        self.z.last().expect("a network has linear layers")
    }

    /// The output gradient buffer (R, 3J): what the losses write and the backward pass reads.
    pub fn dout_buffer(&self) -> &wgpu::Buffer {
        &self.dout
    }

    /// Sets whether training-mode batch norm is frozen ([`crate::backend::Backend::set_frozen_batchnorm`]);
    /// the plans made with the other setting are dropped.
    pub fn set_frozen_bn(&mut self, frozen: bool) {
        if frozen != self.frozen_bn {
            self.frozen_bn = frozen;
            self.plans.clear();
        }
    }

    pub fn set_params(&self, params: &[f32]) -> Result<()> {
        check_len("params", params.len(), self.pl.layout.total)?;
        buffers::upload(&self.ctx, &self.params, params);
        Ok(())
    }

    pub fn params(&self) -> Result<Vec<f32>> {
        buffers::read(&self.ctx, &self.params, self.pl.layout.total)
    }

    pub fn grads(&self) -> Result<Vec<f32>> {
        buffers::read(&self.ctx, &self.grads, self.pl.layout.total)
    }

    pub fn set_bn_state(&self, state: &[f32]) -> Result<()> {
        check_len("bn_state", state.len(), self.state_layout.total)?;
        buffers::upload(&self.ctx, &self.bn_state, state);
        Ok(())
    }

    pub fn bn_state(&self) -> Result<Vec<f32>> {
        buffers::read(&self.ctx, &self.bn_state, self.state_layout.total)
    }

    pub fn set_adam_state(&mut self, m: &[f32], v: &[f32], t: u32) -> Result<()> {
        let n = self.pl.layout.total;
        check_len("adam.m", m.len(), n)?;
        check_len("adam.v", v.len(), n)?;
        buffers::upload(&self.ctx, &self.adam_m, m);
        buffers::upload(&self.ctx, &self.adam_v, v);
        self.t = t;
        Ok(())
    }

    pub fn adam_state(&self) -> Result<(Vec<f32>, Vec<f32>, u32)> {
        let n = self.pl.layout.total;
        Ok((
            buffers::read(&self.ctx, &self.adam_m, n)?,
            buffers::read(&self.ctx, &self.adam_v, n)?,
            self.t,
        ))
    }

    /// The output of the last forward pass, (rows, 3J) (waits for the GPU).
    pub fn output(&self) -> Result<Vec<f32>> {
        buffers::read(&self.ctx, self.output_buffer(), self.rows * self.spec.out_dim())
    }

    /// Checks a forward pass's input (and row mask), makes the plan for `rows` if it is new, and
    /// writes the input, and in training the dropout seed and step and the row mask (`None`:
    /// every row real). Nothing is written when a check fails.
    pub fn prepare_forward(
        &mut self,
        input: &[f32],
        rows: usize,
        mode: Mode,
        row_mask: Option<&[f32]>,
    ) -> Result<()> {
        let mut up = Uploads::default();
        self.gather_forward(&mut up, input, rows, mode, row_mask)?;
        up.apply(&self.ctx);
        Ok(())
    }

    /// [`GpuMlp::prepare_forward`] into `up` instead of the queue.
    pub fn gather_forward(
        &mut self,
        up: &mut Uploads,
        input: &[f32],
        rows: usize,
        mode: Mode,
        row_mask: Option<&[f32]>,
    ) -> Result<()> {
        check_input(&self.spec, self.max_rows, input, rows)?;
        if let Some(m) = row_mask {
            check_row_mask(m, rows)?;
        }
        self.plan_for(rows)?;
        up.f32s(&self.input, 0, input);
        if let Mode::Train { seed, step } = mode {
            up.value(&self.step_uniform, &StepUniform { seed, step, _pad: [0; 2] });
            match row_mask {
                Some(m) => up.f32s(&self.row_mask, 0, m),
                None => up.f32s(&self.row_mask, 0, &vec![1.0; rows]),
            }
        }
        self.rows = rows;
        Ok(())
    }

    /// Checks and writes the output gradient (rows, 3J) of the last forward pass.
    pub fn prepare_backward(&self, dout: &[f32]) -> Result<()> {
        check_len("dout", dout.len(), self.rows * self.spec.out_dim())?;
        buffers::upload(&self.ctx, &self.dout, dout);
        Ok(())
    }

    /// Counts the Adam step and writes its hyper-parameters (step `t`, 1-based).
    pub fn prepare_adam(&mut self, hp: &AdamHyper) {
        let mut up = Uploads::default();
        self.gather_adam(&mut up, hp);
        up.apply(&self.ctx);
    }

    /// [`GpuMlp::prepare_adam`] into `up` instead of the queue.
    pub fn gather_adam(&mut self, up: &mut Uploads, hp: &AdamHyper) {
        self.t += 1;
        up.value(&self.adam_uniform, &AdamUniform::new(hp, self.t, self.pl.layout.total));
    }

    /// Records the forward pass of the last `prepare_forward` in `mode`.
    pub fn record_forward(&self, pass: &mut wgpu::ComputePass<'_>, mode: Mode) {
        let plan = &self.plans[&self.rows];
        match mode {
            Mode::Train { .. } => self.kernels.record(pass, &plan.train_forward),
            Mode::Eval => self.kernels.record(pass, &plan.eval_forward),
        }
    }

    /// Records the backward pass of the last training forward, reading `dout`.
    pub fn record_backward(&self, pass: &mut wgpu::ComputePass<'_>) {
        self.kernels.record(pass, &self.plans[&self.rows].backward);
    }

    /// Records one Adam step (its uniform written by `prepare_adam`).
    pub fn record_adam(&self, pass: &mut wgpu::ComputePass<'_>) {
        self.kernels.record(pass, [&self.adam_dispatch]);
    }

    /// The dispatches of the training forward, the backward and Adam for the last forward's rows.
    pub fn forward_dispatches(&self) -> &[Dispatch] {
        &self.plans[&self.rows].train_forward
    }

    pub fn backward_dispatches(&self) -> impl Iterator<Item = &Dispatch> {
        self.plans[&self.rows].backward.iter().chain(std::iter::once(&self.adam_dispatch))
    }

    /// Records with `f` into one compute pass of `enc`.
    pub fn record_pass(
        &self,
        enc: &mut wgpu::CommandEncoder,
        during: &str,
        f: impl FnOnce(&mut wgpu::ComputePass<'_>) -> Result<()>,
    ) -> Result<()> {
        let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some(during),
            timestamp_writes: None,
        });
        f(&mut pass)
    }

    /// Records with `f` into one compute pass of one encoder and submits it; nothing is
    /// submitted when `f` fails.
    pub fn submit(
        &self,
        during: &str,
        f: impl FnOnce(&mut wgpu::ComputePass<'_>) -> Result<()>,
    ) -> Result<()> {
        self.ctx.scoped(during, || {
            let mut enc = self
                .ctx
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some(during) });
            {
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some(during),
                    timestamp_writes: None,
                });
                f(&mut pass)?;
            }
            self.ctx.queue.submit([enc.finish()]);
            Ok(())
        })?
    }

    /// The buffer of a forward tensor of the wiring (`model::Act`).
    fn act(&self, act: Act) -> &wgpu::Buffer {
        match act {
            Act::Input => &self.input,
            Act::A(l) => &self.a[l],
            Act::BlockOut(k) => &self.hsum[k],
        }
    }

    /// The buffer of a gradient of the wiring (`model::Grad`).
    fn grad(&self, grad: Grad) -> &wgpu::Buffer {
        match grad {
            Grad::Out => &self.dout,
            Grad::Z(l) => &self.dz[l],
            Grad::A(l) => &self.da[l],
            Grad::Branch(k) => &self.dbranch[k],
            Grad::H(k) => &self.dh[k],
        }
    }
}
