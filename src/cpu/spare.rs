//! The CPU backend's step buffers, kept from one step to the next.

/// The buffers of the last step, handed out again by the next one. A step at the paper's size
/// uses some 50 of 0.5 MB: allocated afresh each step, they came back from the allocator as new
/// pages (it had returned the freed ones to the system), about 1000 page faults a step.
#[derive(Default)]
pub(crate) struct Spare(Vec<Vec<f32>>);

impl Spare {
    /// A buffer of `len` zeros, made from a spare one large enough when there is one.
    pub(crate) fn take(&mut self, len: usize) -> Vec<f32> {
        let mut buf = match self.0.iter().position(|b| b.capacity() >= len) {
            Some(i) => self.0.swap_remove(i),
            None => Vec::new(),
        };
        buf.clear();
        buf.resize(len, 0.0);
        buf
    }

    /// A copy of `values` in a spare buffer.
    pub(crate) fn copy(&mut self, values: &[f32]) -> Vec<f32> {
        let mut buf = self.take(values.len());
        buf.copy_from_slice(values);
        buf
    }

    pub(crate) fn give(&mut self, bufs: impl IntoIterator<Item = Vec<f32>>) {
        self.0.extend(bufs);
    }
}
