//! The GPU side of the losses: the batch's buffers and the two dispatches of `shaders/loss.wgsl`
//! (`loss_forward_backward`, `reduce_terms`; see `gpu::kernels::loss`), made once for a network's
//! output and output-gradient buffers. A training step calls [`LossKernels::write_batch`] (queue
//! writes only), then [`LossKernels::record`] into its compute pass between the forward and the
//! backward pass: the terms go to a 4-float buffer and `dL/dX_N` to the output gradient.
//! [`LossKernels::read_terms`] reads the terms back only when asked.

use bytemuck::Zeroable;

use crate::data::batching::batch::Batch;
use crate::error::{Error, Result};
use crate::gpu::buffers;
use crate::gpu::context::Context;
use crate::gpu::kernels::loss::{self, LossForwardBackward, LossParams, Packing, ReduceTerms};
use crate::gpu::kernels::{Bind, Dispatch, Kernels};
use crate::gpu::uploads::Uploads;
use crate::loss_config::{check_loss_inputs, LossConfig, LossTerms, Projection, Supervision};
use crate::loss_counts::{
    consistency_count, inv_count, reprojection_count, strong_count, term_gradients,
};

/// The losses' buffers and dispatches for batches of up to `max_frames x max_views`; only the
/// leading part that the current batch needs is used.
///
/// # Shapes (F frames, V views, S = F*V, J joints, P = S*J; packed as [`Packing`] says)
/// params: the `LossParams` uniform; out_stats (2, 3J); view_mask (F, V); rig (S*21 + F*3);
/// targets (7 P); partial (3, P); terms (4) = l_m, l_r, l, l_s. The caller's x_n and dx_n (S, 3J).
pub struct LossKernels {
    max_frames: usize,
    max_views: usize,
    joints: usize,
    params: LossParams,
    params_buf: wgpu::Buffer,
    out_stats: wgpu::Buffer,
    view_mask: wgpu::Buffer,
    rig: wgpu::Buffer,
    targets: wgpu::Buffer,
    partial: wgpu::Buffer,
    terms: wgpu::Buffer,
    dispatches: [Dispatch; 2],
}

impl LossKernels {
    /// The buffers for batches of up to `max_frames x max_views` of `joints` joints and the
    /// dispatches of `kernels` that read the network output `x_n` and write its gradient `dx_n`
    /// (both (S, 3J) floats for the largest batch). Errors name the size that is unusable.
    pub fn new(
        ctx: &Context,
        kernels: &Kernels,
        max_frames: usize,
        max_views: usize,
        joints: usize,
        x_n: &wgpu::Buffer,
        dx_n: &wgpu::Buffer,
    ) -> Result<Self> {
        if max_frames == 0 || max_views == 0 || joints == 0 {
            return Err(Error::size(
                "loss kernels",
                format!("max_frames, max_views and joints must be > 0, got {max_frames}, {max_views}, {joints}"),
            ));
        }
        let pack = Packing::new(max_frames, max_views, joints);
        let bytes = (pack.targets_len * 4) as u64;
        if bytes > ctx.limits.max_storage_buffer_binding_size {
            return Err(Error::size(
                "loss kernels",
                format!("{max_frames} frames x {max_views} views x {joints} joints need {bytes} bytes in one binding, the adapter allows {}",
                    ctx.limits.max_storage_buffer_binding_size),
            ));
        }
        let need = (max_frames * max_views * joints * 3 * 4) as u64;
        for (name, buf) in [("x_n", x_n), ("dx_n", dx_n)] {
            if buf.size() < need {
                return Err(Error::shape(
                    format!("loss input buffer `{name}` (bytes)"),
                    &[need as usize],
                    &[buf.size() as usize],
                ));
            }
        }
        let pairs = max_frames * max_views * joints;
        let st = |label: &str, n: usize| buffers::storage(ctx, label, n);
        let params_buf = buffers::uniform(ctx, "loss params", &LossParams::zeroed());
        let (out_stats, view_mask) =
            (st("loss out_stats", 6 * joints), st("loss view_mask", max_frames * max_views));
        let (rig, targets) = (st("loss rig", pack.rig_len), st("loss targets", pack.targets_len));
        let (partial, terms) = (st("loss partial", 3 * pairs), st("loss terms", 4));
        let fb = LossForwardBackward {
            params: Bind::whole(&params_buf),
            x_n: Bind::whole(x_n),
            out_stats: Bind::whole(&out_stats),
            view_mask: Bind::whole(&view_mask),
            rig: Bind::whole(&rig),
            targets: Bind::whole(&targets),
            dx_n: Bind::whole(dx_n),
            partial: Bind::whole(&partial),
        };
        let reduce = ReduceTerms {
            params: Bind::whole(&params_buf),
            partial_in: Bind::whole(&partial),
            terms: Bind::whole(&terms),
        };
        let dispatches = ctx.scoped("binding the loss kernels", || {
            [
                loss::loss_forward_backward(kernels, ctx, fb, max_frames, joints),
                loss::reduce_terms(kernels, ctx, reduce),
            ]
        })?;
        Ok(LossKernels {
            max_frames,
            max_views,
            joints,
            params: LossParams::zeroed(),
            params_buf,
            out_stats,
            view_mask,
            rig,
            targets,
            partial,
            terms,
            dispatches,
        })
    }

    /// `(max_frames, max_views)` this was built for.
    pub fn capacity(&self) -> (usize, usize) {
        (self.max_frames, self.max_views)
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
        let mut up = Uploads::default();
        self.gather_batch(&mut up, batch, mu, sigma, cfg)?;
        up.apply(ctx);
        Ok(())
    }

    /// [`LossKernels::write_batch`] into `up` instead of the queue (for a step recorded among
    /// others, `gpu::uploads`); nothing is gathered when a check fails.
    pub fn gather_batch(
        &mut self,
        up: &mut Uploads,
        batch: &Batch,
        mu: &[f32],
        sigma: &[f32],
        cfg: &LossConfig,
    ) -> Result<()> {
        check_loss_inputs(cfg, batch, batch.samples() * 3 * batch.joints, mu, sigma)?;
        if batch.frames > self.max_frames
            || batch.views > self.max_views
            || batch.joints != self.joints
        {
            return Err(Error::size(
                "loss batch",
                format!(
                    "F={} V={} J={} does not fit loss kernels built for F<={} V<={} J={}",
                    batch.frames,
                    batch.views,
                    batch.joints,
                    self.max_frames,
                    self.max_views,
                    self.joints
                ),
            ));
        }
        let pack = Packing::new(batch.frames, batch.views, batch.joints);
        let pairs = batch.samples() * batch.joints;
        let mut at = |buf: &wgpu::Buffer, offset: usize, data: &[f32]| up.f32s(buf, offset, data);
        at(&self.out_stats, 0, mu);
        at(&self.out_stats, pack.sigma, sigma);
        at(&self.view_mask, 0, &batch.view_mask);
        at(&self.rig, 0, &batch.rot);
        at(&self.rig, pack.trans, &batch.trans);
        at(&self.rig, pack.intr, &batch.intr);
        at(&self.rig, pack.root, &batch.root);
        at(&self.targets, 0, &batch.x2d);
        at(&self.targets, pack.vis, &batch.vis);
        if batch.target_w.is_empty() {
            // No 3D targets: zero weights make L_S = 0; the stale target3d is never read.
            at(&self.targets, pack.target_w, &vec![0.0; pairs]);
        } else {
            at(&self.targets, pack.target3d, &batch.target3d);
            at(&self.targets, pack.target_w, &batch.target_w);
        }
        // The counts and scales of the CPU reference (`loss_counts`), accumulated in f64 so that a
        // large batch's count is exact.
        let j = batch.joints;
        let inv = |n: f64| inv_count(n) as f32;
        let inv_n_m = inv(consistency_count(&batch.view_mask, j));
        let inv_n_r = inv(reprojection_count(&batch.view_mask, &batch.vis, j));
        let inv_n_s = if batch.target_w.is_empty() {
            0.0
        } else {
            inv(strong_count(&batch.view_mask, &batch.target_w, j))
        };
        let (dl_m, dl_r, dl_s) = term_gradients(cfg.supervision, cfg.lambda);
        let offset = |v: usize| v as u32;
        self.params = LossParams {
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
            length_scale: cfg.length_unit.per_mm() as f32,
            sigma_offset: offset(pack.sigma),
            trans_offset: offset(pack.trans),
            intr_offset: offset(pack.intr),
            root_offset: offset(pack.root),
            vis_offset: offset(pack.vis),
            target3d_offset: offset(pack.target3d),
            target_w_offset: offset(pack.target_w),
        };
        up.value(&self.params_buf, &self.params);
        Ok(())
    }

    /// Records the losses of the last `write_batch` into `pass`: the forward and backward
    /// (`dL/dX_N` into the output gradient, every element written) and the reduction of the terms.
    pub fn record(&self, kernels: &Kernels, pass: &mut wgpu::ComputePass<'_>) -> Result<()> {
        if self.params.frames == 0 {
            return Err(Error::call_order(
                "recording the losses",
                "write_batch first: there is no batch to take the loss of",
            ));
        }
        kernels.record(pass, &self.dispatches);
        Ok(())
    }

    /// The two dispatches (the benchmark times them as a family).
    pub fn dispatches(&self) -> &[Dispatch] {
        &self.dispatches
    }

    /// Reads `(l_m, l_r, l, l_s)` of the last submitted `record` (waits for the GPU).
    pub fn read_terms(&self, ctx: &Context) -> Result<LossTerms> {
        let t = buffers::read(ctx, &self.terms, 4)?;
        Ok(LossTerms { l_m: t[0], l_r: t[1], l: t[2], l_s: t[3] })
    }

    /// Bytes of device memory the losses hold (the caller's x_n and dx_n not counted).
    pub fn bytes(&self) -> u64 {
        [
            &self.params_buf,
            &self.out_stats,
            &self.view_mask,
            &self.rig,
            &self.targets,
            &self.partial,
            &self.terms,
        ]
        .iter()
        .map(|b| b.size())
        .sum()
    }
}
