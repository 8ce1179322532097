//! Runs one kernel once on host data: the harness of the `<op>_<pass>_matches_cpu` tests. Slow by
//! design (buffers made per call); training never uses it.

use mvlift::gpu::buffers;
use mvlift::gpu::kernel::Kernel;
use mvlift::gpu::Context;
use mvlift::Result;

/// One argument of a kernel, in bind order (the field order of its `gpu::kernels` bindings struct). `ReadWrite` data is uploaded, and after the run it
/// holds what the kernel left there.
#[derive(Debug, Clone)]
pub enum Arg {
    Uniform(Vec<u8>),
    Read(Vec<f32>),
    ReadWrite(Vec<f32>),
}

impl Arg {
    pub fn uniform<T: bytemuck::Pod>(value: &T) -> Arg {
        Arg::Uniform(bytemuck::bytes_of(value).to_vec())
    }
    /// The data of a `ReadWrite` argument (panics on another kind: a test's programming error).
    pub fn data(&self) -> &[f32] {
        match self {
            Arg::ReadWrite(v) | Arg::Read(v) => v,
            Arg::Uniform(_) => panic!("a uniform has no f32 data"),
        }
    }
}

/// Dispatches `kernel` once over `groups` with `args` bound in order, then reads back every
/// `ReadWrite` argument.
pub fn run_once(ctx: &Context, kernel: &Kernel, args: &mut [Arg], groups: [u32; 3]) -> Result<()> {
    let bufs: Vec<wgpu::Buffer> = args
        .iter()
        .map(|a| match a {
            Arg::Uniform(bytes) => {
                let mut padded = bytes.clone();
                padded.resize(bytes.len().div_ceil(16).max(1) * 16, 0);
                let buf = ctx.device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("uniform"),
                    size: padded.len() as u64,
                    usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                });
                ctx.queue.write_buffer(&buf, 0, &padded);
                buf
            }
            Arg::Read(v) | Arg::ReadWrite(v) => {
                let buf = buffers::storage(ctx, "arg", v.len());
                buffers::upload(ctx, &buf, v);
                buf
            }
        })
        .collect();
    let res: Vec<wgpu::BufferBinding> = bufs.iter().map(buffers::whole).collect();
    let bind_group = kernel.bind(ctx, &res);
    ctx.scoped(&format!("running {}", kernel.name), || {
        let mut enc = ctx.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            kernel.dispatch(&mut pass, &bind_group, groups);
        }
        ctx.queue.submit([enc.finish()]);
    })?;
    for (a, buf) in args.iter_mut().zip(&bufs) {
        if let Arg::ReadWrite(v) = a {
            *v = buffers::read(ctx, buf, v.len())?;
        }
    }
    Ok(())
}
