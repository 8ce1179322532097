//! The elementwise Huber kernels of `shaders/loss.wgsl`, for testing the WGSL `huber` and
//! `huber_derivative` that the loss kernels inline.

use bytemuck::Zeroable;

use mvlift::gpu::buffers::{self, whole};
use mvlift::gpu::kernel::{groups_1d, Binding, Kernel};
use mvlift::gpu::loss::{LossParams, WG};
use mvlift::gpu::shaders::Shader;
use mvlift::gpu::Context;
use mvlift::Result;

use Binding::{Read as R, ReadWrite as RW, Uniform as U};

/// The elementwise Huber kernels (`huber_forward`, `huber_backward`) over `n` values, with their
/// own buffers; the loss kernels inline the same WGSL functions.
///
/// # Shapes
/// `r`, `dy`, `y`, `dr`: (n)
pub struct HuberKernels {
    pub params: wgpu::Buffer,
    pub r: wgpu::Buffer,
    pub dy: wgpu::Buffer,
    pub y: wgpu::Buffer,
    pub dr: wgpu::Buffer,
    n: usize,
    forward: (Kernel, wgpu::BindGroup),
    backward: (Kernel, wgpu::BindGroup),
}

impl HuberKernels {
    pub fn new(ctx: &Context, n: usize, delta: f32) -> Result<Self> {
        let params = LossParams { delta, count: n as u32, ..LossParams::zeroed() };
        let params_buf = buffers::uniform(ctx, "huber params", &params);
        let (r, dy, y, dr) = (
            buffers::storage(ctx, "huber r", n),
            buffers::storage(ctx, "huber dy", n),
            buffers::storage(ctx, "huber y", n),
            buffers::storage(ctx, "huber dr", n),
        );
        let fk = Kernel::with_slots(ctx, Shader::Loss, "huber_forward", &[(0, U), (17, R), (19, RW)], &[("WG", WG as f64)])?;
        let bk = Kernel::with_slots(ctx, Shader::Loss, "huber_backward", &[(0, U), (17, R), (18, R), (20, RW)], &[("WG", WG as f64)])?;
        let fg = ctx.scoped("binding huber_forward", || fk.bind(ctx, &[whole(&params_buf), whole(&r), whole(&y)]))?;
        let bg = ctx.scoped("binding huber_backward", || {
            bk.bind(ctx, &[whole(&params_buf), whole(&r), whole(&dy), whole(&dr)])
        })?;
        Ok(HuberKernels { params: params_buf, r, dy, y, dr, n, forward: (fk, fg), backward: (bk, bg) })
    }

    /// Records `y = H(r)` and then `dr += dy H'(r)`.
    pub fn encode(&self, encoder: &mut wgpu::CommandEncoder) {
        let mut pass =
            encoder.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("huber"), timestamp_writes: None });
        self.forward.0.dispatch(&mut pass, &self.forward.1, groups_1d(self.n, WG));
        self.backward.0.dispatch(&mut pass, &self.backward.1, groups_1d(self.n, WG));
    }
}

