//! The GPU side of the losses: the kernels of `shaders/geometry.wgsl` and `shaders/loss.wgsl`, their
//! buffers and bind groups, built once. A training step calls [`LossKernels::write_batch`] (queue
//! writes only), then [`LossKernels::encode`] into its own command encoder, which records the loss
//! forward, the deterministic reduction of the loss terms into a 4-float buffer, and the backward
//! down to `dL/dX_N`. [`LossKernels::read_terms`] reads the terms back only when asked.
//!
//! The maths, op by op, is the CPU twin's (`cpu::geometry`, `cpu::loss`); each kernel has the name
//! of its twin. `encode` runs it in two dispatches where the device allows 14 storage buffers per
//! stage: `frame_loss` (every op for one frame's joint) and `reduce_terms`; elsewhere, and in
//! [`LossKernels::encode_unfused`], it runs the op kernels one after the other (their backward
//! kernels accumulate (`+=`), so that path clears every gradient buffer first).

mod ops;

pub use ops::{LossOp, LossParams, FRAME_LOSS_STORAGE_BUFFERS, WG};

use std::sync::Mutex;

use bytemuck::Zeroable;

use crate::data::batch::Batch;
use crate::error::{Error, Result};
use crate::gpu::buffers::{self, whole};
use crate::gpu::context::Context;
use crate::gpu::kernel::{groups_1d, Binding, Kernel};
use crate::loss_config::{check_loss_inputs, LossConfig, LossTerms, Projection, Supervision};
use crate::loss_counts::{consistency_count, inv_count, reprojection_count, strong_count, term_gradients};
use ops::{spec, Grid, Res, ALL_OPS, FORWARD, STRONG_BACKWARD, WEAK_BACKWARD};

/// Every buffer the loss kernels own, sized for `max_frames x max_views` at construction; only the
/// leading part that the current batch needs is used.
///
/// # Shapes (F frames, V views, S = F*V, J joints)
pub struct LossBuffers {
    pub params: wgpu::Buffer,    // LossParams (uniform)
    pub mu: wgpu::Buffer,        // (3J)
    pub sigma: wgpu::Buffer,     // (3J)
    pub view_mask: wgpu::Buffer, // (F, V)
    pub x2d: wgpu::Buffer,       // (S, J, 2) px
    pub vis: wgpu::Buffer,       // (S, J)
    pub rot: wgpu::Buffer,       // (S, 3, 3)
    pub trans: wgpu::Buffer,     // (S, 3)
    pub intr: wgpu::Buffer,      // (S, 3, 3)
    pub root: wgpu::Buffer,      // (F, 3)
    pub target3d: wgpu::Buffer,  // (S, J, 3)
    pub target_w: wgpu::Buffer,  // (S, J)
    pub x: wgpu::Buffer,         // (S, J, 3) un-normalised prediction, camera frame
    pub w: wgpu::Buffer,         // (S, J, 3) world frame
    pub wbar: wgpu::Buffer,      // (F, J, 3) mean pose
    pub xbar: wgpu::Buffer,      // (S, J, 2) re-projection
    pub partial: wgpu::Buffer,   // (3, S*J) weighted terms of L_M, L_R, L_S
    pub terms: wgpu::Buffer,     // (4) l_m, l_r, l, l_s
    pub dx: wgpu::Buffer,        // (S, J, 3)
    pub dw: wgpu::Buffer,        // (S, J, 3)
    pub dwbar: wgpu::Buffer,     // (F, J, 3)
    pub dxbar: wgpu::Buffer,     // (S, J, 2)
}

/// A built op: its kernel and, unless it takes the caller's `x_n` / `dx_n`, its bind group.
struct BuiltOp {
    op: LossOp,
    grid: Grid,
    kernel: Kernel,
    group: Option<wgpu::BindGroup>,
}

/// How many `(x_n, dx_n)` pairs keep their bind groups.
const MAX_IO_PAIRS: usize = 4;

/// Bind groups of the two ops that take the caller's buffers, for one `(x_n, dx_n)` pair.
struct IoGroups {
    x_n: wgpu::Buffer,
    dx_n: wgpu::Buffer,
    unnormalize_forward: wgpu::BindGroup,
    unnormalize_backward: wgpu::BindGroup,
    /// Where `FrameLoss` is built.
    frame_loss: Option<wgpu::BindGroup>,
}

/// The loss pipelines, buffers and bind groups for batches of up to `max_frames x max_views`.
pub struct LossKernels {
    max_frames: usize,
    max_views: usize,
    joints: usize,
    bufs: LossBuffers,
    params: LossParams,
    ops: Vec<BuiltOp>,
    /// Made on first use of each `(x_n, dx_n)` pair, then reused (a step passes the same buffers).
    io_groups: Mutex<Vec<IoGroups>>,
}

impl LossKernels {
    /// Builds every pipeline and buffer. Errors name the size that is unusable or the GPU failure.
    pub fn new(ctx: &Context, max_frames: usize, max_views: usize, joints: usize) -> Result<Self> {
        if max_frames == 0 || max_views == 0 || joints == 0 {
            return Err(Error::size(
                "loss kernels",
                format!("max_frames, max_views and joints must be > 0, got {max_frames}, {max_views}, {joints}"),
            ));
        }
        let s = max_frames * max_views;
        let pairs = s * joints;
        let bytes = (3 * pairs * 4) as u64;
        if bytes > ctx.limits.max_storage_buffer_binding_size {
            return Err(Error::size(
                "loss kernels",
                format!("{max_frames} frames x {max_views} views x {joints} joints need {bytes} bytes in one binding, the adapter allows {}",
                    ctx.limits.max_storage_buffer_binding_size),
            ));
        }
        let st = |label: &str, n: usize| buffers::storage(ctx, label, n);
        let bufs = LossBuffers {
            params: buffers::uniform(ctx, "loss params", &LossParams::zeroed()),
            mu: st("loss mu", 3 * joints),
            sigma: st("loss sigma", 3 * joints),
            view_mask: st("loss view_mask", s),
            x2d: st("loss x2d", pairs * 2),
            vis: st("loss vis", pairs),
            rot: st("loss rot", s * 9),
            trans: st("loss trans", s * 3),
            intr: st("loss intr", s * 9),
            root: st("loss root", max_frames * 3),
            target3d: st("loss target3d", pairs * 3),
            target_w: st("loss target_w", pairs),
            x: st("loss x", pairs * 3),
            w: st("loss w", pairs * 3),
            wbar: st("loss wbar", max_frames * joints * 3),
            xbar: st("loss xbar", pairs * 2),
            partial: st("loss partial", pairs * 3),
            terms: st("loss terms", 4),
            dx: st("loss dx", pairs * 3),
            dw: st("loss dw", pairs * 3),
            dwbar: st("loss dwbar", max_frames * joints * 3),
            dxbar: st("loss dxbar", pairs * 2),
        };
        let mut ops = Vec::with_capacity(ALL_OPS.len());
        let fused = ctx.limits.max_storage_buffers_per_shader_stage >= ops::FRAME_LOSS_STORAGE_BUFFERS;
        for &op in ALL_OPS {
            if op == LossOp::FrameLoss && !fused {
                continue;
            }
            let (shader, entry, grid, slots) = spec(op);
            let layout: Vec<(u32, Binding)> = slots.iter().map(|&(b, kind, _)| (b, kind)).collect();
            let kernel = Kernel::with_slots(ctx, shader, entry, &layout, &[("WG", WG as f64)])?;
            let takes_io = slots.iter().any(|&(_, _, r)| matches!(r, Res::XN | Res::DxN));
            let group = if takes_io {
                None
            } else {
                let resources: Vec<wgpu::BufferBinding> = slots.iter().map(|&(_, _, r)| whole(bufs.get(r))).collect();
                Some(ctx.scoped(&format!("binding {entry}"), || kernel.bind(ctx, &resources))?)
            };
            ops.push(BuiltOp { op, grid, kernel, group });
        }
        Ok(LossKernels {
            max_frames,
            max_views,
            joints,
            bufs,
            params: LossParams::zeroed(),
            ops,
            io_groups: Mutex::new(Vec::new()),
        })
    }

    /// `(max_frames, max_views)` this was built for.
    pub fn capacity(&self) -> (usize, usize) {
        (self.max_frames, self.max_views)
    }

    /// The buffers, for tests that feed one op and read its output.
    pub fn buffers(&self) -> &LossBuffers {
        &self.bufs
    }

    /// The parameters written by the last `write_batch` / `write_params`.
    pub fn params(&self) -> LossParams {
        self.params
    }

    /// Replaces the uniform (tests use it to set a random upstream gradient).
    pub fn write_params(&mut self, ctx: &Context, params: LossParams) {
        self.params = params;
        ctx.queue.write_buffer(&self.bufs.params, 0, bytemuck::bytes_of(&params));
    }

    /// Queues the writes of a batch, the normalisation statistics and the loss settings; submits
    /// nothing. Checks every size first (the same checks as the CPU twin, plus the capacity).
    pub fn write_batch(
        &mut self,
        ctx: &Context,
        batch: &Batch,
        mu: &[f32],
        sigma: &[f32],
        cfg: &LossConfig,
    ) -> Result<()> {
        check_loss_inputs(cfg, batch, batch.samples() * 3 * batch.joints, mu, sigma)?;
        if batch.frames > self.max_frames || batch.views > self.max_views || batch.joints != self.joints {
            return Err(Error::size(
                "loss batch",
                format!(
                    "F={} V={} J={} does not fit loss kernels built for F<={} V<={} J={}",
                    batch.frames, batch.views, batch.joints, self.max_frames, self.max_views, self.joints
                ),
            ));
        }
        let b = &self.bufs;
        for (buf, data) in [
            (&b.mu, mu),
            (&b.sigma, sigma),
            (&b.view_mask, &batch.view_mask[..]),
            (&b.x2d, &batch.x2d[..]),
            (&b.vis, &batch.vis[..]),
            (&b.rot, &batch.rot[..]),
            (&b.trans, &batch.trans[..]),
            (&b.intr, &batch.intr[..]),
            (&b.root, &batch.root[..]),
        ] {
            buffers::upload(ctx, buf, data);
        }
        let pairs = batch.samples() * batch.joints;
        if batch.target_w.is_empty() {
            // No 3D targets: zero weights make L_S = 0; the stale target3d is never read.
            buffers::upload(ctx, &b.target_w, &vec![0.0; pairs]);
        } else {
            buffers::upload(ctx, &b.target3d, &batch.target3d);
            buffers::upload(ctx, &b.target_w, &batch.target_w);
        }
        // The counts and scales of the CPU reference (`loss_counts`), accumulated in f64 so that a
        // large batch's count is exact.
        let j = batch.joints;
        let inv = |n: f64| inv_count(n) as f32;
        let inv_n_m = inv(consistency_count(&batch.view_mask, j));
        let inv_n_r = inv(reprojection_count(&batch.view_mask, &batch.vis, j));
        let inv_n_s = if batch.target_w.is_empty() { 0.0 } else { inv(strong_count(&batch.view_mask, &batch.target_w, j)) };
        let (dl_m, dl_r, dl_s) = term_gradients(cfg.supervision, cfg.lambda);
        let params = LossParams {
            frames: batch.frames as u32,
            views: batch.views as u32,
            joints: batch.joints as u32,
            projection: match cfg.projection {
                Projection::Orthographic => 0,
                Projection::Perspective => 1,
            },
            delta: cfg.delta,
            min_depth: cfg.min_depth_mm,
            detach_mean: cfg.detach_mean as u32,
            supervision: match cfg.supervision {
                Supervision::Weak => 0,
                Supervision::Strong => 1,
            },
            lambda: cfg.lambda,
            inv_n_m,
            inv_n_r,
            inv_n_s,
            dl_m,
            dl_r,
            dl_s,
            count: 0,
            length_scale: cfg.length_unit.per_mm() as f32,
        };
        self.write_params(ctx, params);
        Ok(())
    }

    /// Records the loss forward, the reduction of the terms, and the backward writing `dL/dX_N`
    /// (S, 3J) into `dx_n`, for the batch of the last `write_batch`. `x_n` (S, 3J) needs STORAGE
    /// usage; `dx_n` STORAGE and COPY_DST (it is cleared first). `ctx` is used only the first time
    /// a `(x_n, dx_n)` pair is seen, to make its two bind groups; later steps reuse them.
    pub fn encode(
        &self,
        ctx: &Context,
        encoder: &mut wgpu::CommandEncoder,
        x_n: &wgpu::Buffer,
        dx_n: &wgpu::Buffer,
    ) -> Result<()> {
        if !self.is_fused() {
            return self.encode_unfused(ctx, encoder, x_n, dx_n);
        }
        self.check_batch()?;
        // `frame_loss` writes every term and every element of dX_N: nothing to clear.
        self.encode_ops(ctx, encoder, &[LossOp::FrameLoss, LossOp::ReduceTerms], x_n, dx_n)
    }

    /// The same step as the op kernels one after the other (what `encode` does where the fused
    /// kernel cannot be built; tests compare the two).
    pub fn encode_unfused(
        &self,
        ctx: &Context,
        encoder: &mut wgpu::CommandEncoder,
        x_n: &wgpu::Buffer,
        dx_n: &wgpu::Buffer,
    ) -> Result<()> {
        self.check_batch()?;
        let p = &self.params;
        let (s, j) = ((p.frames * p.views) as u64, p.joints as u64);
        let b = &self.bufs;
        // Backwards accumulate: start every gradient at 0.
        for (buf, floats) in
            [(&b.dxbar, s * j * 2), (&b.dwbar, p.frames as u64 * j * 3), (&b.dw, s * j * 3), (&b.dx, s * j * 3)]
        {
            encoder.clear_buffer(buf, 0, Some(floats.max(1) * 4));
        }
        self.check_io(x_n, dx_n)?;
        encoder.clear_buffer(dx_n, 0, Some((s * j * 3).max(1) * 4));
        let backward = match p.supervision {
            0 => WEAK_BACKWARD,
            _ => STRONG_BACKWARD,
        };
        let ops: Vec<LossOp> = FORWARD.iter().chain(backward).copied().collect();
        self.encode_ops(ctx, encoder, &ops, x_n, dx_n)
    }

    /// Records `ops` in order in one compute pass, without clearing anything.
    pub fn encode_ops(
        &self,
        ctx: &Context,
        encoder: &mut wgpu::CommandEncoder,
        ops: &[LossOp],
        x_n: &wgpu::Buffer,
        dx_n: &wgpu::Buffer,
    ) -> Result<()> {
        self.check_io(x_n, dx_n)?;
        let mut cache = self.io_groups.lock().unwrap_or_else(|e| e.into_inner());
        let io = match cache.iter().position(|g| &g.x_n == x_n && &g.dx_n == dx_n) {
            Some(k) => k,
            None => {
                let bind = |op: LossOp| {
                    let (_, _, _, slots) = spec(op);
                    let resources: Vec<wgpu::BufferBinding> = slots
                        .iter()
                        .map(|&(_, _, r)| match r {
                            Res::XN => whole(x_n),
                            Res::DxN => whole(dx_n),
                            r => whole(self.bufs.get(r)),
                        })
                        .collect();
                    self.built(op).kernel.bind(ctx, &resources)
                };
                // A step passes the same pair every time; a few pairs (train, eval) are normal. Past
                // that, drop the oldest so stale buffers are not kept alive by the cache.
                if cache.len() == MAX_IO_PAIRS {
                    cache.remove(0);
                }
                cache.push(IoGroups {
                    x_n: x_n.clone(),
                    dx_n: dx_n.clone(),
                    unnormalize_forward: bind(LossOp::UnnormalizeForward),
                    unnormalize_backward: bind(LossOp::UnnormalizeBackward),
                    frame_loss: self.is_fused().then(|| bind(LossOp::FrameLoss)),
                });
                cache.len() - 1
            }
        };
        let p = &self.params;
        let (f, s, j) = (p.frames as usize, (p.frames * p.views) as usize, p.joints as usize);
        let mut pass =
            encoder.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("loss"), timestamp_writes: None });
        for &op in ops {
            let built = self.built(op);
            let group = match op {
                LossOp::UnnormalizeForward => &cache[io].unnormalize_forward,
                LossOp::UnnormalizeBackward => &cache[io].unnormalize_backward,
                LossOp::FrameLoss => cache[io].frame_loss.as_ref().expect("FrameLoss is bound where it is built"),
                _ => built.group.as_ref().expect("every op but the two unnormalize ones is bound at construction"),
            };
            let groups = match built.grid {
                Grid::Coords => groups_1d(s * j * 3, WG),
                Grid::Pairs => groups_1d(s * j, WG),
                Grid::FrameJoints => groups_1d(f * j, WG),
                Grid::Single => [1, 1, 1],
            };
            built.kernel.dispatch(&mut pass, group, groups);
        }
        Ok(())
    }

    /// Reads `(l_m, l_r, l, l_s)` of the last submitted `encode` (waits for the GPU).
    pub fn read_terms(&self, ctx: &Context) -> Result<LossTerms> {
        let t = buffers::read(ctx, &self.bufs.terms, 4)?;
        Ok(LossTerms { l_m: t[0], l_r: t[1], l: t[2], l_s: t[3] })
    }

    fn built(&self, op: LossOp) -> &BuiltOp {
        self.ops.iter().find(|b| b.op == op).unwrap_or_else(|| panic!("{op:?} is not built on this device"))
    }

    /// Whether `encode` runs the fused `frame_loss` kernel (the device allows its 14 storage
    /// buffers per stage).
    pub fn is_fused(&self) -> bool {
        self.ops.iter().any(|b| b.op == LossOp::FrameLoss)
    }

    /// A batch must have been written.
    fn check_batch(&self) -> Result<()> {
        if self.params.frames == 0 {
            return Err(Error::size("loss kernels", "encode called before write_batch: there is no batch to take the loss of"));
        }
        Ok(())
    }

    /// The caller's buffers must hold the current batch's (S, 3J) floats.
    fn check_io(&self, x_n: &wgpu::Buffer, dx_n: &wgpu::Buffer) -> Result<()> {
        let need = (self.params.frames * self.params.views * self.params.joints * 3) as u64 * 4;
        for (name, buf) in [("x_n", x_n), ("dx_n", dx_n)] {
            if buf.size() < need {
                return Err(Error::shape(
                    format!("loss input buffer `{name}` (bytes)"),
                    &[need as usize],
                    &[buf.size() as usize],
                ));
            }
        }
        Ok(())
    }
}

impl LossBuffers {
    fn get(&self, r: Res) -> &wgpu::Buffer {
        match r {
            Res::Params => &self.params,
            Res::Mu => &self.mu,
            Res::Sigma => &self.sigma,
            Res::ViewMask => &self.view_mask,
            Res::X2d => &self.x2d,
            Res::Vis => &self.vis,
            Res::Rot => &self.rot,
            Res::Trans => &self.trans,
            Res::Intr => &self.intr,
            Res::Root => &self.root,
            Res::Target3d => &self.target3d,
            Res::TargetW => &self.target_w,
            Res::X => &self.x,
            Res::W => &self.w,
            Res::Wbar => &self.wbar,
            Res::Xbar => &self.xbar,
            Res::Partial => &self.partial,
            Res::Terms => &self.terms,
            Res::Dx => &self.dx,
            Res::Dw => &self.dw,
            Res::Dwbar => &self.dwbar,
            Res::Dxbar => &self.dxbar,
            Res::XN | Res::DxN => unreachable!("the caller's buffers are bound per (x_n, dx_n) pair"),
        }
    }
}

