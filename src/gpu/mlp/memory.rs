//! What a [`GpuMlp`] holds on the device, by role (the benchmark reports it).

use super::GpuMlp;

/// Device memory of a [`GpuMlp`] in bytes: parameters (P), gradients (P), Adam's m and v (2P),
/// batch-norm running statistics, and every activation and activation-gradient buffer sized for
/// `max_rows`, with the W^T scratch of the forward products (uniforms not counted: a few KiB).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MlpMemory {
    pub parameters: u64,
    pub gradients: u64,
    pub optimiser: u64,
    pub bn_state: u64,
    pub activations: u64,
}

impl GpuMlp {
    /// Bytes of device memory this network holds, by role.
    pub fn memory(&self) -> MlpMemory {
        let sum = |bufs: &[&wgpu::Buffer]| bufs.iter().map(|b| b.size()).sum::<u64>();
        let all = |v: &[wgpu::Buffer]| v.iter().map(|b| b.size()).sum::<u64>();
        let activations = sum(&[&self.input, &self.dout, &self.zeros, &self.hsum_stand_in])
            + [
                &self.z,
                &self.a,
                &self.stats,
                &self.hsum,
                &self.dz,
                &self.da,
                &self.dbranch,
                &self.dh,
            ]
            .iter()
            .map(|v| all(v))
            .sum::<u64>();
        MlpMemory {
            parameters: self.params.size(),
            gradients: self.grads.size(),
            optimiser: self.adam_m.size() + self.adam_v.size(),
            bn_state: self.bn_state.size(),
            activations,
        }
    }
}
