//! Buffer helpers: storage buffers of f32, uniforms, uploads and read-backs.

use crate::error::{Error, Result};
use crate::gpu::context::Context;

/// A storage buffer of `len` f32 rounded up to whole vec4s (room for at least one: a binding is
/// never empty, and the linear kernels read their operands as vec4s), zero-initialised, that can
/// be written from the host and copied out.
pub fn storage(ctx: &Context, label: &str, len: usize) -> wgpu::Buffer {
    ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: (len.next_multiple_of(4).max(4) * 4) as u64,
        usage: wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_SRC
            | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

/// A uniform buffer holding `value`.
pub fn uniform<T: bytemuck::Pod>(ctx: &Context, label: &str, value: &T) -> wgpu::Buffer {
    let buf = ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: std::mem::size_of::<T>().max(16) as u64,
        usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    ctx.queue.write_buffer(&buf, 0, bytemuck::bytes_of(value));
    buf
}

/// Writes `data` at the start of `buf` (queued; takes effect at the next submission).
pub fn upload(ctx: &Context, buf: &wgpu::Buffer, data: &[f32]) {
    upload_at(ctx, buf, 0, data)
}

/// Writes `data` starting at f32 index `offset` of `buf`.
pub fn upload_at(ctx: &Context, buf: &wgpu::Buffer, offset: usize, data: &[f32]) {
    if !data.is_empty() {
        ctx.queue.write_buffer(buf, (offset * 4) as u64, bytemuck::cast_slice(data));
    }
}

/// The binding of `len` f32 starting at f32 index `offset` (which must be aligned to the device's
/// storage offset alignment: the parameter layout aligns every tensor to 64 floats).
pub fn range(buf: &wgpu::Buffer, offset: usize, len: usize) -> wgpu::BufferBinding<'_> {
    wgpu::BufferBinding {
        buffer: buf,
        offset: (offset * 4) as u64,
        size: std::num::NonZeroU64::new((len.max(1) * 4) as u64),
    }
}

/// The binding of a whole buffer.
pub fn whole(buf: &wgpu::Buffer) -> wgpu::BufferBinding<'_> {
    buf.as_entire_buffer_binding()
}

/// Reads the first `len` f32 of `buf` back to the host (waits for the GPU).
pub fn read(ctx: &Context, buf: &wgpu::Buffer, len: usize) -> Result<Vec<f32>> {
    read_at(ctx, buf, 0, len)
}

/// Reads `len` f32 starting at f32 index `offset` of `buf`.
pub fn read_at(ctx: &Context, buf: &wgpu::Buffer, offset: usize, len: usize) -> Result<Vec<f32>> {
    if len == 0 {
        return Ok(Vec::new());
    }
    let bytes = (len * 4) as u64;
    let staging = ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("readback"),
        size: bytes,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let during = format!("reading back {len} floats");
    ctx.scoped(&during, || {
        let mut enc = ctx
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("readback") });
        enc.copy_buffer_to_buffer(buf, (offset * 4) as u64, &staging, 0, bytes);
        ctx.queue.submit([enc.finish()]);
    })?;
    let slice = staging.slice(..);
    let (tx, rx) = std::sync::mpsc::channel();
    slice.map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    ctx.wait(&during)?;
    rx.recv()
        .map_err(|_| Error::Gpu { during: during.clone(), msg: "map callback never ran".into() })?
        .map_err(|e| Error::Gpu { during: during.clone(), msg: e.to_string() })?;
    let view = slice
        .get_mapped_range()
        .map_err(|e| Error::Gpu { during: during.clone(), msg: e.to_string() })?;
    let out = bytemuck::cast_slice::<u8, f32>(&view).to_vec();
    drop(view);
    staging.unmap();
    Ok(out)
}
