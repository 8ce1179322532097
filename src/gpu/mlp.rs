//! The whole network on the GPU: buffers, kernels and the dispatch plans of the training forward,
//! the evaluation forward, the backward pass and Adam. Everything is made once: kernels at
//! construction, buffers for `max_rows` samples, and one plan (bind groups, uniforms, workgroup
//! counts) per batch size, cached. A step writes its inputs, records dispatches and submits.

use std::collections::HashMap;
use std::sync::Arc;

use bytemuck::{Pod, Zeroable};

use crate::gpu::linear_path::LinearPath;
use crate::gpu::mlp_kernels::{
    AdamUniform, BnDims, CountParams, DropoutUniform, KernelFamily, LinearDims, LinearTile, PackDims, ProductDims, StepUniform,
};

use crate::backend::{AdamHyper, Mode};
use crate::error::Result;
use crate::gpu::buffers::{self, range, whole};
use crate::gpu::context::Context;
use crate::gpu::kernel::{groups_1d, Kernel};
use crate::gpu::mlp_kernels::MlpKernel as K;
use crate::model::{dropout_scale, dropout_threshold, Layout, MlpSpec, ParamLayout, BN_EPS, BN_MOMENTUM};

/// Every kernel the path uses, indexed by `MlpKernel` discriminant (`None`: not used here, or
/// binding more storage buffers than the device allows: the plan then uses the unfused kernels).
fn build_kernels(ctx: &Context, tile: LinearTile, path: LinearPath) -> Result<Vec<Option<Kernel>>> {
    let fits = |k: K| k.storage_buffers() <= ctx.limits.max_storage_buffers_per_shader_stage;
    K::ALL
        .iter()
        .map(|&k| if (k.textured() && path != LinearPath::Textured) || !fits(k) { Ok(None) } else { k.build_tiled(ctx, tile).map(Some) })
        .collect()
}

/// A packed operand of the textured linear products (see `shaders/linear_tex.wgsl`).
pub(crate) struct Packed {
    texture: wgpu::Texture,
    view: wgpu::TextureView,
}

impl Packed {
    /// Room for a packed matrix of up to `rows x cols`: ceil(cols / 4) x pad4(rows) texels.
    fn new(ctx: &Context, label: &str, rows: usize, cols: usize) -> Packed {
        let texture = ctx.device.create_texture(&wgpu::TextureDescriptor {
            label: Some(label),
            size: wgpu::Extent3d { width: cols.div_ceil(4) as u32, height: (rows.div_ceil(4) * 4) as u32, depth_or_array_layers: 1 },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: wgpu::TextureFormat::Rgba32Float,
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::STORAGE_BINDING,
            view_formats: &[],
        });
        let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
        Packed { texture, view }
    }

    fn bytes(&self) -> u64 {
        let s = self.texture.size();
        s.width as u64 * s.height as u64 * 16
    }
}

/// The packed operands of the textured path: per linear layer W (out, in) and X^T (in, R), made
/// in the forward pass and read again in the backward pass, and one dZ (R, out) scratch.
pub(crate) struct PackedOperands {
    w: Vec<Packed>,
    xt: Vec<Packed>,
    dz: Packed,
}

/// One recorded dispatch: kernel, bind group, workgroup counts.
pub(crate) struct Dispatch {
    kernel: K,
    bind_group: wgpu::BindGroup,
    groups: [u32; 3],
}

/// Every dispatch for one batch size; the uniforms are kept alive with their bind groups.
struct Plan {
    train_forward: Vec<Dispatch>,
    eval_forward: Vec<Dispatch>,
    backward: Vec<Dispatch>,
    _uniforms: Vec<wgpu::Buffer>,
}

/// The network's device buffers.
///
/// # Shapes
/// params, grads, adam_m, adam_v (P = layout total); state (S = state layout total);
/// input (R, in); per layer l with a batch norm: xhat[l], a[l], dz[l], da[l] (R, H),
/// stats[l] (2, H); z[l] (R, out_l) for every linear layer (z[last] = output (R, 3J));
/// hsum[k], dbranch[k] (R, H) per block; dh[k] (R, H) for k = 0..=blocks; dout (R, 3J).
/// R = max_rows.
pub struct GpuMlp {
    pub(crate) ctx: Arc<Context>,
    pub(crate) spec: MlpSpec,
    pub(crate) pl: ParamLayout,
    pub(crate) sl: Layout,
    pub(crate) max_rows: usize,
    /// The register tile the linear kernels were built with.
    tile: LinearTile,
    /// Which kernels run the linear layers; `packed` holds the textured path's operands.
    pub(crate) path: LinearPath,
    packed: Option<PackedOperands>,
    kernels: Vec<Option<Kernel>>,
    pub(crate) params: wgpu::Buffer,
    pub(crate) grads: wgpu::Buffer,
    pub(crate) adam_m: wgpu::Buffer,
    pub(crate) adam_v: wgpu::Buffer,
    pub(crate) state: wgpu::Buffer,
    pub(crate) input: wgpu::Buffer,
    z: Vec<wgpu::Buffer>,
    xhat: Vec<wgpu::Buffer>,
    a: Vec<wgpu::Buffer>,
    stats: Vec<wgpu::Buffer>,
    hsum: Vec<wgpu::Buffer>,
    dz: Vec<wgpu::Buffer>,
    da: Vec<wgpu::Buffer>,
    dbranch: Vec<wgpu::Buffer>,
    dh: Vec<wgpu::Buffer>,
    pub(crate) dout: wgpu::Buffer,
    /// W^T of the linear layer being run forward, (in, out) of the largest layer: the buffer
    /// path's forward product reads it so that neighbouring invocations read neighbouring floats
    /// (a 4-float stub on the textured path).
    wt: wgpu::Buffer,
    /// Zeros standing in for the bias of linear layers that have none, (H).
    zeros: wgpu::Buffer,
    step_uniform: wgpu::Buffer,
    adam_uniform: wgpu::Buffer,
    adam_dispatch: Dispatch,
    plans: HashMap<usize, Plan>,
    /// Rows of the last forward pass.
    pub(crate) rows: usize,
    pub(crate) t: u32,
}

impl GpuMlp {
    /// The network for batches of up to `max_rows`, its linear layers on `path` (which the
    /// caller has checked with `LinearPath::check` or chosen with `LinearPath::choose`).
    pub fn new(ctx: Arc<Context>, spec: &MlpSpec, max_rows: usize, path: LinearPath) -> Result<GpuMlp> {
        let pl = spec.param_layout();
        let sl = spec.state_layout();
        let tile = match path {
            LinearPath::Buffer => LinearTile::for_network(&ctx.info, spec.hidden),
            // The textured products need only WG_X (one subgroup: 8 on lavapipe, where 8 to 128
            // measured alike at 1024 x 1024 x 128, BENCHMARKS.md).
            LinearPath::Textured => LinearTile { rows: 8, wg_x: ctx.info.subgroup_max_size.clamp(8, 64) },
        };
        let kernels = build_kernels(&ctx, tile, path)?;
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
        let packed = (path == LinearPath::Textured).then(|| PackedOperands {
            w: pl.linears.iter().enumerate().map(|(l, lin)| Packed::new(c, &format!("packed W{l}"), lin.out_dim, lin.in_dim)).collect(),
            xt: pl.linears.iter().enumerate().map(|(l, lin)| Packed::new(c, &format!("packed X^T{l}"), lin.in_dim, r)).collect(),
            dz: Packed::new(c, "packed dZ", r, pl.linears.iter().map(|l| l.out_dim).max().unwrap_or(1)),
        });
        let adam_dispatch = Dispatch {
            kernel: K::Adam,
            bind_group: kernels[K::Adam as usize].as_ref().expect("Adam is on every path").bind(c, &[whole(&adam_uniform), whole(&params), whole(&grads), whole(&adam_m), whole(&adam_v)]),
            groups: groups_1d(p / 4, 256),
        };
        let mlp = GpuMlp {
            spec: spec.clone(),
            max_rows,
            params,
            grads,
            adam_m,
            adam_v,
            state: buffers::storage(c, "bn_state", sl.total),
            input: buffers::storage(c, "input", r * spec.in_dim()),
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
            // Only the buffer path's forward products read W^T.
            wt: buffers::storage(c, "wt", if path == LinearPath::Buffer { pl.linears.iter().map(|l| l.in_dim * l.out_dim).max().unwrap_or(1) } else { 1 }),
            zeros: buffers::storage(c, "zeros", h.max(spec.out_dim())),
            step_uniform: buffers::uniform(c, "step", &StepUniform::zeroed()),
            adam_uniform,
            adam_dispatch,
            tile,
            path,
            packed,
            kernels,
            plans: HashMap::new(),
            rows: 0,
            t: 0,
            pl,
            sl,
            ctx,
        };
        mlp.ctx.check("allocating the network's buffers")?;
        Ok(mlp)
    }

    /// The output buffer, (R, 3J).
    pub(crate) fn output_buffer(&self) -> &wgpu::Buffer {
        self.z.last().expect("a network has linear layers")
    }

    /// The input buffer of linear layer `l` (see `cpu::mlp` for the same rule).
    fn linear_input(&self, l: usize) -> &wgpu::Buffer {
        let h = |k: usize| if k == 0 { &self.a[0] } else { &self.hsum[k - 1] };
        if l == 0 {
            &self.input
        } else if l + 1 == self.spec.num_linear() {
            h(self.spec.blocks)
        } else if l % 2 == 1 {
            h((l - 1) / 2)
        } else {
            &self.a[l - 1]
        }
    }

    fn build_plan(&self, rows: usize) -> Plan {
        let mut b = PlanBuilder { mlp: self, rows, uniforms: Vec::new(), dropout_uniforms: Vec::new(), pending: Vec::new() };
        b.forward(true);
        let train_forward = b.realise();
        b.forward(false);
        let eval_forward = b.realise();
        b.backward();
        let backward = b.realise();
        Plan { train_forward, eval_forward, backward, _uniforms: b.uniforms }
    }

    /// Makes sure a plan for `rows` exists.
    pub(crate) fn prepare(&mut self, rows: usize) -> Result<()> {
        if !self.plans.contains_key(&rows) {
            let plan = self.ctx.scoped(&format!("building the dispatch plan for {rows} rows"), || self.build_plan(rows))?;
            self.plans.insert(rows, plan);
        }
        Ok(())
    }

    /// Writes the dropout seed and step for the next training forward and backward.
    pub(crate) fn write_step(&self, seed: u32, step: u32) {
        self.ctx.queue.write_buffer(&self.step_uniform, 0, bytemuck::bytes_of(&StepUniform { seed, step, _pad: [0; 2] }));
    }

    /// Writes Adam's hyper-parameters for step `t` (1-based).
    pub(crate) fn write_adam(&self, hp: &AdamHyper, t: u32) {
        let u = AdamUniform::new(hp, t, self.pl.layout.total);
        self.ctx.queue.write_buffer(&self.adam_uniform, 0, bytemuck::bytes_of(&u));
    }

    fn has(&self, k: K) -> bool {
        self.kernels[k as usize].is_some()
    }

    fn kernel(&self, k: K) -> &Kernel {
        self.kernels[k as usize].as_ref().unwrap_or_else(|| panic!("kernel {k:?} is not built on the {} path", self.path.name()))
    }

    fn record(&self, pass: &mut wgpu::ComputePass<'_>, dispatches: &[Dispatch]) {
        for d in dispatches {
            self.kernel(d.kernel).dispatch(pass, &d.bind_group, d.groups);
        }
    }

    /// Records the forward pass for `rows` (prepared) in `mode`.
    pub(crate) fn record_forward(&self, pass: &mut wgpu::ComputePass<'_>, rows: usize, mode: Mode) {
        let plan = &self.plans[&rows];
        match mode {
            Mode::Train { .. } => self.record(pass, &plan.train_forward),
            Mode::Eval => self.record(pass, &plan.eval_forward),
        }
    }

    /// Records the backward pass for `rows` (prepared), reading `dout`.
    pub(crate) fn record_backward(&self, pass: &mut wgpu::ComputePass<'_>, rows: usize) {
        self.record(pass, &self.plans[&rows].backward);
    }

    /// Records one Adam step (its uniform written with `write_adam`).
    pub(crate) fn record_adam(&self, pass: &mut wgpu::ComputePass<'_>) {
        self.record(pass, std::slice::from_ref(&self.adam_dispatch));
    }

    /// Records, for `rows` (prepared), only the training-step dispatches (training forward,
    /// backward, Adam) of `family`, in step order; returns how many. The benchmark times each
    /// family alone this way, on the data the last step left in the buffers.
    pub(crate) fn record_family(&self, pass: &mut wgpu::ComputePass<'_>, rows: usize, family: KernelFamily) -> usize {
        let plan = &self.plans[&rows];
        let step = plan.train_forward.iter().chain(&plan.backward).chain(std::iter::once(&self.adam_dispatch));
        let mine: Vec<&Dispatch> = step.filter(|d| d.kernel.family() == family).collect();
        for d in &mine {
            self.kernel(d.kernel).dispatch(pass, &d.bind_group, d.groups);
        }
        mine.len()
    }

    /// Bytes of device memory this network holds, by role.
    pub fn memory(&self) -> MlpMemory {
        let sum = |bufs: &[&wgpu::Buffer]| bufs.iter().map(|b| b.size()).sum::<u64>();
        let all = |v: &[wgpu::Buffer]| v.iter().map(|b| b.size()).sum::<u64>();
        let packed = self.packed.as_ref().map_or(0, |p| p.w.iter().chain(&p.xt).chain(std::iter::once(&p.dz)).map(Packed::bytes).sum());
        let activations = packed
            + sum(&[&self.input, &self.dout, &self.zeros, &self.wt])
            + [&self.z, &self.xhat, &self.a, &self.stats, &self.hsum, &self.dz, &self.da, &self.dbranch, &self.dh]
                .iter()
                .map(|v| all(v))
                .sum::<u64>();
        MlpMemory {
            parameters: self.params.size(),
            gradients: self.grads.size(),
            optimiser: self.adam_m.size() + self.adam_v.size(),
            bn_state: self.state.size(),
            activations,
        }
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

/// Device memory of a [`GpuMlp`] in bytes: parameters (P), gradients (P), Adam's m and v (2P),
/// batch-norm running statistics, and every activation and activation-gradient buffer sized for
/// `max_rows`, with the W^T scratch of the forward products or the packed operand textures of
/// the textured path (uniforms not counted: a few KiB).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MlpMemory {
    pub parameters: u64,
    pub gradients: u64,
    pub optimiser: u64,
    pub bn_state: u64,
    pub activations: u64,
}

/// A buffer a dispatch binds: one of the network's, or the shared dropout step uniform.
#[derive(Clone, Copy)]
enum Buf<'a> {
    Storage(&'a wgpu::Buffer),
    Step,
    /// One of the plan's own uniforms, by index (a dispatch's first uniform is implicit).
    Uniform(usize),
    /// A packed operand, read (`texture_2d`) or written (storage texture).
    Texture(&'a wgpu::TextureView),
}

/// `len` floats from `offset` of a buffer; `len = 0` binds the whole buffer.
#[derive(Clone, Copy)]
struct Bind<'a> {
    buf: Buf<'a>,
    offset: usize,
    len: usize,
}

struct Pending<'a> {
    kernel: K,
    uniform: usize,
    bindings: Vec<Bind<'a>>,
    groups: [u32; 3],
}

/// Builds the dispatches of one batch size: each gets its own small uniform, made here once.
struct PlanBuilder<'a> {
    mlp: &'a GpuMlp,
    rows: usize,
    uniforms: Vec<wgpu::Buffer>,
    /// (layer, index into `uniforms`) of the dropout uniforms made so far.
    dropout_uniforms: Vec<(usize, usize)>,
    pending: Vec<Pending<'a>>,
}

impl<'a> PlanBuilder<'a> {
    fn push<T: Pod>(&mut self, kernel: K, uniform: &T, bindings: Vec<Bind<'a>>, groups: [u32; 3]) {
        let u = buffers::uniform(&self.mlp.ctx, "plan uniform", uniform);
        self.uniforms.push(u);
        self.pending.push(Pending { kernel, uniform: self.uniforms.len() - 1, bindings, groups });
    }

    /// The first `rows x cols` floats of `buf`.
    fn rows(&self, buf: &'a wgpu::Buffer, cols: usize) -> Bind<'a> {
        Bind { buf: Buf::Storage(buf), offset: 0, len: self.rows * cols }
    }

    fn whole(buf: &'a wgpu::Buffer) -> Bind<'a> {
        Bind { buf: Buf::Storage(buf), offset: 0, len: 0 }
    }

    fn texture(p: &'a Packed) -> Bind<'a> {
        Bind { buf: Buf::Texture(&p.view), offset: 0, len: 0 }
    }

    /// `b` again, at least four floats long: the `array<vec4<f32>>` alias of a binding (every
    /// storage buffer has room for four floats; the shader uses the alias only when the bound
    /// matrix is whole vec4s, so at least four floats long).
    fn as_vec4(b: Bind<'a>) -> Bind<'a> {
        Bind { len: if b.len == 0 { 0 } else { b.len.max(4) }, ..b }
    }

    /// `len` zeros: the bias binding of products that add none.
    fn zeros(&self, len: usize) -> Bind<'a> {
        Bind { buf: Buf::Storage(&self.mlp.zeros), offset: 0, len }
    }

    /// Parameter tensor `i` of a buffer in the parameter layout (params or grads).
    fn param(&self, buf: &'a wgpu::Buffer, i: usize) -> Bind<'a> {
        let t = &self.mlp.pl.layout.tensors[i];
        Bind { buf: Buf::Storage(buf), offset: t.offset, len: t.len() }
    }

    fn tile(&self) -> LinearTile {
        self.mlp.tile
    }

    fn lin_dims(&self, l: usize) -> LinearDims {
        let lin = self.mlp.pl.linears[l];
        LinearDims { rows: self.rows as u32, in_dim: lin.in_dim as u32, out_dim: lin.out_dim as u32, _pad: 0 }
    }

    fn bn_dims(&self) -> BnDims {
        BnDims { rows: self.rows as u32, features: self.mlp.spec.hidden as u32, eps: BN_EPS, momentum: BN_MOMENTUM }
    }

    /// The dropout uniform of layer `l` in training as a binding of its own, made once per plan
    /// (the forward and the backward pass share it).
    fn dropout(&mut self, l: usize) -> Bind<'a> {
        let index = match self.dropout_uniforms.iter().find(|&&(layer, _)| layer == l) {
            Some(&(_, i)) => i,
            None => {
                let p = self.mlp.spec.dropout;
                let u = DropoutUniform { layer: l as u32, threshold: dropout_threshold(p), train: 1, scale: dropout_scale(p) };
                self.uniforms.push(buffers::uniform(&self.mlp.ctx, "plan dropout uniform", &u));
                self.dropout_uniforms.push((l, self.uniforms.len() - 1));
                self.uniforms.len() - 1
            }
        };
        Bind { buf: Buf::Uniform(index), offset: 0, len: 0 }
    }

    fn count(&self) -> CountParams {
        CountParams { n: (self.rows * self.mlp.spec.hidden) as u32, _pad: [0; 3] }
    }

    fn forward(&mut self, train: bool) {
        let m = self.mlp;
        for l in 0..m.spec.num_linear() {
            self.linear_forward(l);
            if l < m.spec.num_batchnorm() {
                self.bn_act_forward(l, train);
            }
        }
    }

    /// Linear layer `l`: z[l] from its input.
    fn linear_forward(&mut self, l: usize) {
        let m = self.mlp;
        let (lin, rows) = (m.pl.linears[l], self.rows);
        let bias = match lin.bias {
            Some(b) => self.param(&m.params, b),
            None => self.zeros(lin.out_dim),
        };
        if let Some(p) = &m.packed {
            // Z^T (out, R) = W X^T, stored transposed into Z (R, out), plus the bias.
            let (w, xt) = (&p.w[l], &p.xt[l]);
            let pack = PackDims::new(lin.out_dim, lin.in_dim, false);
            let src = self.param(&m.params, lin.weight);
            self.push(K::TexPackForward, &pack, vec![src, Self::texture(w), Self::as_vec4(src)], pack.groups());
            let pack = PackDims::new(rows, lin.in_dim, true);
            let src = self.rows(m.linear_input(l), lin.in_dim);
            self.push(K::TexPackForward, &pack, vec![src, Self::texture(xt), Self::as_vec4(src)], pack.groups());
            let dims = ProductDims::new(lin.out_dim, rows, lin.in_dim, true, lin.bias.is_some());
            let out = self.rows(&m.z[l], lin.out_dim);
            let bind = vec![Self::texture(w), Self::texture(xt), bias, out, Self::as_vec4(out)];
            self.push(K::TexProductForward, &dims, bind, dims.groups(self.tile().wg_x));
        } else {
            let wt = Bind { buf: Buf::Storage(&m.wt), offset: 0, len: lin.in_dim * lin.out_dim };
            let bind = vec![self.param(&m.params, lin.weight), wt];
            self.push(K::LinearTranspose, &self.lin_dims(l), bind, groups_1d(lin.in_dim * lin.out_dim, 256));
            let bind = vec![self.rows(m.linear_input(l), lin.in_dim), wt, bias, self.rows(&m.z[l], lin.out_dim)];
            self.push(K::LinearForward, &self.lin_dims(l), bind, self.tile().groups(rows, lin.out_dim));
        }
    }

    /// Batch norm, ReLU and dropout of layer `l` in one pass, z[l] -> a[l]; at the end of block
    /// k also h_{k+1} = a[l] + h_k, in the same kernel where the device allows.
    fn bn_act_forward(&mut self, l: usize, train: bool) {
        let m = self.mlp;
        let hd = m.spec.hidden;
        let bn = m.pl.batchnorms[l];
        let state = Bind { buf: Buf::Storage(&m.state), offset: m.sl.tensors[l].offset, len: m.sl.tensors[l].len() };
        let (z, gamma, beta, a) = (self.rows(&m.z[l], hd), self.param(&m.params, bn.gamma), self.param(&m.params, bn.beta), self.rows(&m.a[l], hd));
        let mut bind = if train {
            let step = Bind { buf: Buf::Step, offset: 0, len: 0 };
            vec![self.dropout(l), step, z, gamma, beta, self.rows(&m.xhat[l], hd), Self::whole(&m.stats[l]), state, a]
        } else {
            vec![z, gamma, beta, a, state]
        };
        let (plain, fused) = if train { (K::BnActTrain, K::BnActResidualTrain) } else { (K::BnActEval, K::BnActResidualEval) };
        let block_end = (l >= 2 && l % 2 == 0).then(|| {
            let k = (l - 2) / 2;
            (if k == 0 { &m.a[0] } else { &m.hsum[k - 1] }, &m.hsum[k])
        });
        match block_end {
            Some((skip, sum)) if m.has(fused) => {
                bind.extend([self.rows(skip, hd), self.rows(sum, hd)]);
                self.push(fused, &self.bn_dims(), bind, groups_1d(hd, 64));
            }
            Some((skip, sum)) => {
                self.push(plain, &self.bn_dims(), bind, groups_1d(hd, 64));
                let bind = vec![self.rows(&m.a[l], hd), self.rows(skip, hd), self.rows(sum, hd)];
                self.push(K::ResidualForward, &self.count(), bind, groups_1d(self.rows * hd, 256));
            }
            None => self.push(plain, &self.bn_dims(), bind, groups_1d(hd, 64)),
        }
    }

    /// Linear layer `l`: weight and bias gradients from `dz`, and the input gradient into `dx`.
    fn linear_back(&mut self, l: usize, dz: &'a wgpu::Buffer, dx: Option<&'a wgpu::Buffer>) {
        let m = self.mlp;
        let lin = m.pl.linears[l];
        let dims = self.lin_dims(l);
        if let Some(p) = &m.packed {
            self.linear_back_textured(l, p, dz, dx);
        } else {
            let bind = vec![self.rows(dz, lin.out_dim), self.rows(m.linear_input(l), lin.in_dim), self.param(&m.grads, lin.weight)];
            self.push(K::LinearBackwardWeight, &dims, bind, self.tile().groups(lin.out_dim, lin.in_dim));
            if let Some(dx) = dx {
                let bind = vec![self.rows(dz, lin.out_dim), self.param(&m.params, lin.weight), self.rows(dx, lin.in_dim)];
                self.push(K::LinearBackwardInput, &dims, bind, self.tile().groups(self.rows, lin.in_dim));
            }
        }
        if let Some(b) = lin.bias {
            let bind = vec![self.rows(dz, lin.out_dim), self.param(&m.grads, b)];
            self.push(K::LinearBackwardBias, &dims, bind, groups_1d(lin.out_dim, 64));
        }
    }

    /// The textured products of layer `l`'s backward pass, on the W and X^T its forward packed:
    /// dW^T (in, out) = X^T dZ stored transposed into dW, and dX (R, in) = dZ W.
    fn linear_back_textured(&mut self, l: usize, p: &'a PackedOperands, dz: &'a wgpu::Buffer, dx: Option<&'a wgpu::Buffer>) {
        let m = self.mlp;
        let (lin, rows, wg_x) = (m.pl.linears[l], self.rows, self.tile().wg_x);
        let pack = PackDims::new(rows, lin.out_dim, false);
        let src = self.rows(dz, lin.out_dim);
        self.push(K::TexPackBackward, &pack, vec![src, Self::texture(&p.dz), Self::as_vec4(src)], pack.groups());
        let dims = ProductDims::new(lin.in_dim, lin.out_dim, rows, true, false);
        let out = self.param(&m.grads, lin.weight);
        let bind = vec![Self::texture(&p.xt[l]), Self::texture(&p.dz), self.zeros(1), out, Self::as_vec4(out)];
        self.push(K::TexProductBackward, &dims, bind, dims.groups(wg_x));
        if let Some(dx) = dx {
            let dims = ProductDims::new(rows, lin.in_dim, lin.out_dim, false, false);
            let out = self.rows(dx, lin.in_dim);
            let bind = vec![Self::texture(&p.dz), Self::texture(&p.w[l]), self.zeros(1), out, Self::as_vec4(out)];
            self.push(K::TexProductBackward, &dims, bind, dims.groups(wg_x));
        }
    }

    /// ReLU + dropout then batch norm of layer `l`, one fused pass: from the gradient of a[l]
    /// (`da`) to dz[l] (the ReLU and dropout mask read from a[l] itself).
    fn act_bn_back(&mut self, l: usize, da: &'a wgpu::Buffer) {
        let m = self.mlp;
        let hd = m.spec.hidden;
        let bn = m.pl.batchnorms[l];
        let bind = vec![
            self.dropout(l),
            self.param(&m.params, bn.gamma),
            self.rows(da, hd),
            self.rows(&m.a[l], hd),
            self.rows(&m.xhat[l], hd),
            Self::whole(&m.stats[l]),
            self.rows(&m.dz[l], hd),
            self.param(&m.grads, bn.gamma),
            self.param(&m.grads, bn.beta),
        ];
        self.push(K::BnActBackward, &self.bn_dims(), bind, groups_1d(hd, 64));
    }

    fn backward(&mut self) {
        let m = self.mlp;
        let (hd, blocks) = (m.spec.hidden, m.spec.blocks);
        self.linear_back(m.spec.num_linear() - 1, &m.dout, Some(&m.dh[blocks]));
        for k in (0..blocks).rev() {
            let (l1, l2) = (1 + 2 * k, 2 + 2 * k);
            self.act_bn_back(l2, &m.dh[k + 1]);
            self.linear_back(l2, &m.dz[l2], Some(&m.da[l1]));
            self.act_bn_back(l1, &m.da[l1]);
            self.linear_back(l1, &m.dz[l1], Some(&m.dbranch[k]));
            let bind = vec![self.rows(&m.dbranch[k], hd), self.rows(&m.dh[k + 1], hd), self.rows(&m.dh[k], hd)];
            self.push(K::ResidualBackward, &self.count(), bind, groups_1d(self.rows * hd, 256));
        }
        self.act_bn_back(0, &m.dh[0]);
        self.linear_back(0, &m.dz[0], None);
    }

    /// Turns the pending dispatches into bind groups.
    fn realise(&mut self) -> Vec<Dispatch> {
        let m = self.mlp;
        std::mem::take(&mut self.pending)
            .into_iter()
            .map(|p| {
                let mut res = vec![wgpu::BindingResource::Buffer(whole(&self.uniforms[p.uniform]))];
                for b in &p.bindings {
                    let buf = match b.buf {
                        Buf::Storage(buf) => buf,
                        Buf::Step => &m.step_uniform,
                        Buf::Uniform(i) => &self.uniforms[i],
                        Buf::Texture(view) => {
                            res.push(wgpu::BindingResource::TextureView(view));
                            continue;
                        }
                    };
                    res.push(wgpu::BindingResource::Buffer(if b.len == 0 { whole(buf) } else { range(buf, b.offset, b.len) }));
                }
                Dispatch { kernel: p.kernel, bind_group: m.kernel(p.kernel).bind_resources(&m.ctx, &res), groups: p.groups }
            })
            .collect()
    }
}
