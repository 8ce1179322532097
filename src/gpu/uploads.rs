//! The host data of one GPU call, gathered before it is written: applied at once as queue writes
//! (which take effect at the next submission), or staged for a call recorded into an encoder
//! that holds several training steps, where each step's data must reach its buffers between the
//! previous step's work and its own ([`StepStaging`]).

use crate::gpu::context::Context;

/// Writes into device buffers: (buffer, byte offset, bytes), in order.
#[derive(Default)]
pub struct Uploads {
    writes: Vec<(wgpu::Buffer, u64, Vec<u8>)>,
}

impl Uploads {
    /// `data` at f32 index `offset` of `buf`.
    pub fn f32s(&mut self, buf: &wgpu::Buffer, offset: usize, data: &[f32]) {
        if !data.is_empty() {
            self.bytes(buf, (offset * 4) as u64, bytemuck::cast_slice(data));
        }
    }

    /// `value` (a uniform) at the start of `buf`.
    pub fn value<T: bytemuck::Pod>(&mut self, buf: &wgpu::Buffer, value: &T) {
        self.bytes(buf, 0, bytemuck::bytes_of(value));
    }

    fn bytes(&mut self, buf: &wgpu::Buffer, offset: u64, data: &[u8]) {
        self.writes.push((buf.clone(), offset, data.to_vec()));
    }

    /// Bytes in all, each write rounded up to wgpu's copy alignment.
    pub fn len(&self) -> u64 {
        self.writes.iter().map(|(_, _, d)| aligned(d.len() as u64)).sum()
    }

    pub fn is_empty(&self) -> bool {
        self.writes.is_empty()
    }

    /// Queues every write (in effect at the next submission).
    pub fn apply(self, ctx: &Context) {
        for (buf, offset, data) in self.writes {
            ctx.queue.write_buffer(&buf, offset, &data);
        }
    }
}

fn aligned(n: u64) -> u64 {
    n.next_multiple_of(wgpu::COPY_BUFFER_ALIGNMENT)
}

/// A staging buffer for the data of the steps recorded in one encoder: each step's writes are
/// queued into its own region of it (so a later step's data does not overwrite an earlier one's
/// before that step ran) and copied into their buffers by commands recorded ahead of the step.
/// Made once, grown when a step needs more than the room left (the caller submits first).
pub struct StepStaging {
    buffer: Option<wgpu::Buffer>,
    capacity: u64,
    used: u64,
}

impl StepStaging {
    pub fn new() -> StepStaging {
        StepStaging { buffer: None, capacity: 0, used: 0 }
    }

    /// Whether `uploads` fit in the room left.
    pub fn fits(&self, uploads: &Uploads) -> bool {
        self.used + uploads.len() <= self.capacity
    }

    /// Room for `steps` steps of `uploads`' size, from empty (after a submission); a larger
    /// buffer is made only when the current one is too small.
    pub fn reset(&mut self, ctx: &Context, uploads: &Uploads, steps: usize) {
        self.used = 0;
        let need = uploads.len() * steps as u64;
        if need > self.capacity {
            self.buffer = Some(ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("step staging"),
                size: need.max(wgpu::COPY_BUFFER_ALIGNMENT),
                usage: wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }));
            self.capacity = need;
        }
    }

    /// Queues `uploads` into the next region and records their copies into `enc`.
    pub fn stage(&mut self, ctx: &Context, enc: &mut wgpu::CommandEncoder, uploads: Uploads) {
        let staging = self.buffer.as_ref().expect("reset before staging");
        for (buf, offset, data) in uploads.writes {
            let len = data.len() as u64;
            let mut padded = data;
            padded.resize(aligned(len) as usize, 0);
            ctx.queue.write_buffer(staging, self.used, &padded);
            enc.copy_buffer_to_buffer(staging, self.used, &buf, offset, len);
            self.used += padded.len() as u64;
        }
    }
}

impl Default for StepStaging {
    fn default() -> Self {
        Self::new()
    }
}
