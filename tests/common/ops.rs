//! Runs one kernel once on host data: the harness of the `<op>_<pass>_matches_cpu` tests. Slow by
//! design (buffers made per call); training never uses it. A test uploads its data ([`Data`],
//! [`Data::uniform`]), binds it by name through the kernel's bindings struct (`gpu::kernels`),
//! runs it ([`run_once`]) and reads back what the kernel wrote ([`Data::read`]).

use mvlift::gpu::buffers;
use mvlift::gpu::kernel::Kernel;
use mvlift::gpu::kernels::Bind;
use mvlift::gpu::Context;
use mvlift::Result;

/// One buffer of a kernel run: host data uploaded, or a uniform.
pub struct Data {
    buf: wgpu::Buffer,
    len: usize,
}

impl Data {
    /// A storage buffer holding `values`.
    pub fn new(ctx: &Context, values: &[f32]) -> Data {
        let buf = buffers::storage(ctx, "arg", values.len());
        buffers::upload(ctx, &buf, values);
        Data { buf, len: values.len() }
    }

    /// A uniform buffer holding `value`.
    pub fn uniform<T: bytemuck::Pod>(ctx: &Context, value: &T) -> Data {
        Data { buf: buffers::uniform(ctx, "uniform", value), len: 0 }
    }

    /// The whole buffer, for a field of a bindings struct.
    pub fn bind(&self) -> Bind<'_> {
        Bind::whole(&self.buf)
    }

    /// The floats the buffer holds now (as many as were uploaded).
    pub fn read(&self, ctx: &Context) -> Vec<f32> {
        buffers::read(ctx, &self.buf, self.len).expect("read back")
    }
}

/// Dispatches `kernel` once over `groups` with `resources` (a bindings struct's `resources()`)
/// and waits for it.
pub fn run_once(
    ctx: &Context,
    kernel: &Kernel,
    resources: &[wgpu::BindingResource<'_>],
    groups: [u32; 3],
) -> Result<()> {
    let bind_group = kernel.bind_resources(ctx, resources);
    ctx.scoped(&format!("running {}", kernel.name), || {
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            kernel.dispatch(&mut pass, &bind_group, groups);
        }
        ctx.queue.submit([enc.finish()]);
    })
}
