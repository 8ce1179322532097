//! The whole network on the GPU: its buffers, its kernels, and the cache of dispatch plans of the
//! training forward, the evaluation forward and the backward pass (built by `gpu::plan`, which
//! walks the wiring of `model.rs`), one per batch size. Everything is made once: kernels at construction, buffers for `max_rows` samples, a
//! plan on the first batch of its size. A step writes its inputs, records dispatches and submits.

use std::collections::HashMap;
use std::sync::Arc;

use bytemuck::Zeroable;

use crate::backend::{AdamHyper, Mode};
use crate::error::Result;
use crate::gpu::buffers;
use crate::gpu::context::Context;
use crate::gpu::kernels::adam::{self, Adam, AdamUniform};
use crate::gpu::kernels::batchnorm::StepUniform;
use crate::gpu::kernels::linear::LinearTile;
use crate::gpu::kernels::{Bind, Dispatch, Kernels, Plan};
use crate::gpu::linear_path::LinearPath;
use crate::gpu::packed::PackedOperands;
use crate::model::{Act, Grad, Layout, MlpSpec, ParamLayout};

/// The network's device buffers.
///
/// # Shapes
/// params, grads, adam_m, adam_v (P = layout total); bn_running (S = running layout total);
/// input (R, in); row_mask (R) the training batch's real rows (1) and padding views (0);
/// per layer l with a batch norm: xhat[l], a[l], dz[l], da[l] (R, H),
/// stats[l] (2, H); z[l] (R, out_l) for every linear layer (z[last] = output (R, 3J));
/// hsum[k], dbranch[k] (R, H) per block; dh[k] (R, H) for k = 0..=blocks; dout (R, 3J).
/// R = max_rows.
pub struct GpuMlp {
    pub(crate) ctx: Arc<Context>,
    pub(crate) spec: MlpSpec,
    pub(crate) pl: ParamLayout,
    /// Where each batch norm's running statistics live in `bn_running`.
    pub(crate) running_layout: Layout,
    pub(crate) max_rows: usize,
    /// The register tile the linear kernels were built with.
    pub(crate) tile: LinearTile,
    /// Which kernels run the linear layers; `packed` holds the textured path's operands.
    pub(crate) path: LinearPath,
    pub(crate) packed: Option<PackedOperands>,
    pub(crate) kernels: Kernels,
    pub(crate) params: wgpu::Buffer,
    pub(crate) grads: wgpu::Buffer,
    pub(crate) adam_m: wgpu::Buffer,
    pub(crate) adam_v: wgpu::Buffer,
    /// Batch-norm running statistics, [running mean; running variance] per layer.
    pub(crate) bn_running: wgpu::Buffer,
    pub(crate) input: wgpu::Buffer,
    pub(crate) row_mask: wgpu::Buffer,
    pub(crate) z: Vec<wgpu::Buffer>,
    pub(crate) xhat: Vec<wgpu::Buffer>,
    pub(crate) a: Vec<wgpu::Buffer>,
    pub(crate) stats: Vec<wgpu::Buffer>,
    pub(crate) hsum: Vec<wgpu::Buffer>,
    pub(crate) dz: Vec<wgpu::Buffer>,
    pub(crate) da: Vec<wgpu::Buffer>,
    pub(crate) dbranch: Vec<wgpu::Buffer>,
    pub(crate) dh: Vec<wgpu::Buffer>,
    pub(crate) dout: wgpu::Buffer,
    /// W^T of the linear layer being run forward, (in, out) of the largest layer: the buffer
    /// path's forward product reads it so that neighbouring invocations read neighbouring floats
    /// (a 4-float stub on the textured path).
    pub(crate) wt: wgpu::Buffer,
    /// Zeros standing in for the bias of linear layers that have none, (H).
    pub(crate) zeros: wgpu::Buffer,
    pub(crate) step_uniform: wgpu::Buffer,
    adam_uniform: wgpu::Buffer,
    adam_dispatch: Dispatch,
    plans: HashMap<usize, Plan>,
    /// Training-mode batch norm normalises with the running statistics and keeps them (written
    /// into every plan's batch-norm uniforms: changing it drops the cached plans).
    pub(crate) frozen_bn: bool,
    /// Rows of the last forward pass.
    pub(crate) rows: usize,
    pub(crate) t: u32,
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
    /// The network for batches of up to `max_rows`, its linear layers on `path` (which the
    /// caller has checked with `LinearPath::check` or chosen with `LinearPath::choose`).
    pub fn new(ctx: Arc<Context>, spec: &MlpSpec, max_rows: usize, path: LinearPath) -> Result<GpuMlp> {
        let pl = spec.param_layout();
        let tile = match path {
            LinearPath::Buffer => LinearTile::for_network(&ctx.info, spec.hidden),
            // The textured products need only WG_X (one subgroup: 8 on lavapipe, where 8 to 128
            // measured alike at 1024 x 1024 x 128, BENCHMARKS.md).
            LinearPath::Textured => LinearTile { rows: 8, wg_x: ctx.info.subgroup_max_size.clamp(8, 64) },
        };
        let kernels = Kernels::build(&ctx, tile, path)?;
        let (h, r, p) = (spec.hidden, max_rows, pl.layout.total);
        let nb = spec.num_batchnorm();
        let c = &ctx;
        let many = |name: &str, count: usize, len: usize| -> Vec<wgpu::Buffer> {
            (0..count).map(|i| buffers::storage(c, &format!("{name}{i}"), len)).collect()
        };
        let z = pl.linears.iter().enumerate().map(|(l, lin)| buffers::storage(c, &format!("z{l}"), r * lin.out_dim)).collect();
        let adam_uniform = buffers::uniform(c, "adam", &AdamUniform::zeroed());
        let (params, grads) = (buffers::storage(c, "params", p), buffers::storage(c, "grads", p));
        let (adam_m, adam_v) = (buffers::storage(c, "adam_m", p), buffers::storage(c, "adam_v", p));
        let packed = (path == LinearPath::Textured).then(|| PackedOperands::new(c, &pl, r));
        let adam_bindings =
            Adam { hp: Bind::whole(&adam_uniform), params: Bind::whole(&params), grads: Bind::whole(&grads), m: Bind::whole(&adam_m), v: Bind::whole(&adam_v) };
        let adam_dispatch = adam::adam_step(&kernels, c, adam_bindings, p);
        // Only the buffer path's forward products read W^T.
        let wt_len = if path == LinearPath::Buffer { pl.linears.iter().map(|l| l.in_dim * l.out_dim).max().unwrap_or(1) } else { 1 };
        let running_layout = spec.state_layout();
        let mlp = GpuMlp {
            spec: spec.clone(),
            max_rows,
            params,
            grads,
            adam_m,
            adam_v,
            bn_running: buffers::storage(c, "bn_running", running_layout.total),
            input: buffers::storage(c, "input", r * spec.in_dim()),
            row_mask: buffers::storage(c, "row_mask", r),
            z,
            xhat: many("xhat", nb, r * h),
            a: many("a", nb, r * h),
            stats: many("stats", nb, 2 * h),
            hsum: many("hsum", spec.blocks, r * h),
            dz: many("dz", nb, r * h),
            da: many("da", nb, r * h),
            dbranch: many("dbranch", spec.blocks, r * h),
            dh: many("dh", spec.blocks + 1, r * h),
            dout: buffers::storage(c, "dout", r * spec.out_dim()),
            wt: buffers::storage(c, "wt", wt_len),
            zeros: buffers::storage(c, "zeros", h.max(spec.out_dim())),
            step_uniform: buffers::uniform(c, "step", &StepUniform::zeroed()),
            adam_uniform,
            adam_dispatch,
            tile,
            path,
            packed,
            kernels,
            plans: HashMap::new(),
            frozen_bn: false,
            rows: 0,
            t: 0,
            pl,
            running_layout,
            ctx,
        };
        mlp.ctx.check("allocating the network's buffers")?;
        Ok(mlp)
    }

    /// The output buffer, (R, 3J).
    pub(crate) fn output_buffer(&self) -> &wgpu::Buffer {
        self.z.last().expect("a network has linear layers")
    }

    /// The buffer of a forward tensor of the wiring (`model::Act`).
    pub(crate) fn act(&self, act: Act) -> &wgpu::Buffer {
        match act {
            Act::Input => &self.input,
            Act::A(l) => &self.a[l],
            Act::BlockOut(k) => &self.hsum[k],
        }
    }

    /// The buffer of a gradient of the wiring (`model::Grad`).
    pub(crate) fn grad(&self, grad: Grad) -> &wgpu::Buffer {
        match grad {
            Grad::Out => &self.dout,
            Grad::Z(l) => &self.dz[l],
            Grad::A(l) => &self.da[l],
            Grad::Branch(k) => &self.dbranch[k],
            Grad::H(k) => &self.dh[k],
        }
    }

    /// Sets [`GpuMlp::frozen_bn`]; the plans made with the other setting are dropped.
    pub fn set_frozen_bn(&mut self, frozen: bool) {
        if frozen != self.frozen_bn {
            self.frozen_bn = frozen;
            self.plans.clear();
        }
    }

    /// Whether the dispatch plan for `rows` is cached (`gpu::plan::build_plan` makes it).
    pub(crate) fn has_plan(&self, rows: usize) -> bool {
        self.plans.contains_key(&rows)
    }

    pub(crate) fn insert_plan(&mut self, rows: usize, plan: Plan) {
        self.plans.insert(rows, plan);
    }

    /// Writes the dropout seed and step for the next training forward and backward.
    pub(crate) fn write_step(&self, seed: u32, step: u32) {
        self.ctx.queue.write_buffer(&self.step_uniform, 0, bytemuck::bytes_of(&StepUniform { seed, step, _pad: [0; 2] }));
    }

    /// Writes the row mask (rows) of the next training forward and backward (`None`: every row
    /// real).
    pub(crate) fn write_row_mask(&self, rows: usize, row_mask: Option<&[f32]>) {
        match row_mask {
            Some(m) => buffers::upload(&self.ctx, &self.row_mask, m),
            None => buffers::upload(&self.ctx, &self.row_mask, &vec![1.0; rows]),
        }
    }

    /// Writes Adam's hyper-parameters for step `t` (1-based).
    pub(crate) fn write_adam(&self, hp: &AdamHyper, t: u32) {
        let u = AdamUniform::new(hp, t, self.pl.layout.total);
        self.ctx.queue.write_buffer(&self.adam_uniform, 0, bytemuck::bytes_of(&u));
    }

    /// Records the forward pass for `rows` (planned) in `mode`.
    pub(crate) fn record_forward(&self, pass: &mut wgpu::ComputePass<'_>, rows: usize, mode: Mode) {
        let plan = &self.plans[&rows];
        match mode {
            Mode::Train { .. } => self.kernels.record(pass, &plan.train_forward),
            Mode::Eval => self.kernels.record(pass, &plan.eval_forward),
        }
    }

    /// Records the backward pass for `rows` (planned), reading `dout`.
    pub(crate) fn record_backward(&self, pass: &mut wgpu::ComputePass<'_>, rows: usize) {
        self.kernels.record(pass, &self.plans[&rows].backward);
    }

    /// Records one Adam step (its uniform written with `write_adam`).
    pub(crate) fn record_adam(&self, pass: &mut wgpu::ComputePass<'_>) {
        self.kernels.record(pass, [&self.adam_dispatch]);
    }

    /// The dispatches of one training step for `rows` (planned) in order: training forward,
    /// backward, Adam. The benchmark times each kernel family alone from these.
    pub(crate) fn step_dispatches(&self, rows: usize) -> impl Iterator<Item = &Dispatch> {
        let plan = &self.plans[&rows];
        plan.train_forward.iter().chain(&plan.backward).chain(std::iter::once(&self.adam_dispatch))
    }

    /// Records with `f` into one compute pass of one encoder and submits it.
    pub(crate) fn submit(&self, during: &str, f: impl FnOnce(&mut wgpu::ComputePass<'_>)) -> Result<()> {
        self.ctx.scoped(during, || {
            let mut enc = self.ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some(during) });
            {
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some(during), timestamp_writes: None });
                f(&mut pass);
            }
            self.ctx.queue.submit([enc.finish()]);
        })
    }
}
