//! `shaders/linear.wgsl`, the twin of `cpu/linear.rs`: the register-tiled products of the linear
//! layers, Y = X W^T + b and its gradients, and the W^T the forward product reads. `linear_backward_weight` and `linear_backward_bias` together
//! are `cpu::linear::linear_backward_params`.

use bytemuck::{Pod, Zeroable};

use super::{bindings, Dispatch, KernelId, KernelSpec, Kernels};
use crate::gpu::context::Context;
use crate::gpu::kernel::groups_1d;
use crate::gpu::shaders::Shader;

/// Workgroup size of `linear_transpose` (`override TRANSPOSE_WG`).
pub const TRANSPOSE_WG: u32 = 256;
/// Workgroup size of `linear_backward_bias` (`override BIAS_WG`).
pub const BIAS_WG: u32 = 64;

/// The uniform of every entry point: WGSL `struct LinearDims`.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub struct LinearDims {
    /// B
    pub rows: u32,
    pub in_dim: u32,
    pub out_dim: u32,
    pub _pad: u32,
}

bindings! {
    /// `linear_forward`: Y (B, out) = X (B, in) W^T (in, out) + b (out).
    LinearForward {
        dims: 0 Uniform,
        /// X
        lhs: 1 Read,
        /// W^T
        rhs: 2 Read,
        bias: 3 Read,
        /// Y
        result: 4 ReadWrite,
    }
}

bindings! {
    /// `linear_transpose`: W^T (in, out) from W (out, in).
    LinearTranspose {
        dims: 0 Uniform,
        /// W
        lhs: 1 Read,
        /// W^T
        result: 4 ReadWrite,
    }
}

bindings! {
    /// `linear_backward_input`: dX (B, in) = dY (B, out) W (out, in).
    LinearBackwardInput {
        dims: 0 Uniform,
        /// dY
        lhs: 1 Read,
        /// W
        rhs: 2 Read,
        /// dX
        result: 4 ReadWrite,
    }
}

bindings! {
    /// `linear_backward_weight`: dW (out, in) = dY^T (out, B) X (B, in).
    LinearBackwardWeight {
        dims: 0 Uniform,
        /// dY
        lhs: 1 Read,
        /// X
        rhs: 2 Read,
        /// dW
        result: 4 ReadWrite,
    }
}

bindings! {
    /// `linear_backward_bias`: db (out) = the sum over rows of dY (B, out).
    LinearBackwardBias {
        dims: 0 Uniform,
        /// dY
        lhs: 1 Read,
        /// db
        result: 4 ReadWrite,
    }
}

const fn spec(
    entry: &'static str,
    slots: &'static [(u32, crate::gpu::kernel::Binding)],
    overrides: &'static [(&'static str, u32)],
    tiled: bool,
) -> KernelSpec {
    KernelSpec { shader: Shader::Linear, entry, slots, overrides, tiled }
}
pub const FORWARD: KernelSpec = spec("linear_forward", LinearForward::SLOTS, &[], true);
pub const TRANSPOSE: KernelSpec =
    spec("linear_transpose", LinearTranspose::SLOTS, &[("TRANSPOSE_WG", TRANSPOSE_WG)], false);
pub const BACKWARD_INPUT: KernelSpec =
    spec("linear_backward_input", LinearBackwardInput::SLOTS, &[], true);
pub const BACKWARD_WEIGHT: KernelSpec =
    spec("linear_backward_weight", LinearBackwardWeight::SLOTS, &[], true);
pub const BACKWARD_BIAS: KernelSpec =
    spec("linear_backward_bias", LinearBackwardBias::SLOTS, &[("BIAS_WG", BIAS_WG)], false);

/// One tile per invocation over Y (rows, out).
pub fn linear_forward(
    k: &Kernels,
    ctx: &Context,
    b: LinearForward,
    d: LinearDims,
    tile: LinearTile,
) -> Dispatch {
    k.dispatch(
        ctx,
        KernelId::LinearForward,
        &b.resources(),
        tile.groups(d.rows as usize, d.out_dim as usize),
    )
}

/// One invocation per element of W^T.
pub fn linear_transpose(k: &Kernels, ctx: &Context, b: LinearTranspose, d: LinearDims) -> Dispatch {
    k.dispatch(
        ctx,
        KernelId::LinearTranspose,
        &b.resources(),
        groups_1d((d.in_dim * d.out_dim) as usize, TRANSPOSE_WG),
    )
}

/// One tile per invocation over dX (rows, in).
pub fn linear_backward_input(
    k: &Kernels,
    ctx: &Context,
    b: LinearBackwardInput,
    d: LinearDims,
    tile: LinearTile,
) -> Dispatch {
    k.dispatch(
        ctx,
        KernelId::LinearBackwardInput,
        &b.resources(),
        tile.groups(d.rows as usize, d.in_dim as usize),
    )
}

/// One tile per invocation over dW (out, in).
pub fn linear_backward_weight(
    k: &Kernels,
    ctx: &Context,
    b: LinearBackwardWeight,
    d: LinearDims,
    tile: LinearTile,
) -> Dispatch {
    k.dispatch(
        ctx,
        KernelId::LinearBackwardWeight,
        &b.resources(),
        tile.groups(d.out_dim as usize, d.in_dim as usize),
    )
}

/// One invocation per output feature.
pub fn linear_backward_bias(
    k: &Kernels,
    ctx: &Context,
    b: LinearBackwardBias,
    d: LinearDims,
) -> Dispatch {
    k.dispatch(
        ctx,
        KernelId::LinearBackwardBias,
        &b.resources(),
        groups_1d(d.out_dim as usize, BIAS_WG),
    )
}

/// The register tile of the linear-layer products: each invocation computes `rows` x 4 outputs,
/// a workgroup is `wg_x` invocations side by side along the columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LinearTile {
    /// `TM`, 1 to 8.
    pub rows: u32,
    /// `WG_X`, at most 256.
    pub wg_x: u32,
}

impl LinearTile {
    /// Columns of C per invocation (one vec4), fixed in the shader.
    pub const COLS: u32 = 4;

    /// The tile for an adapter. On a CPU adapter (lavapipe, where each invocation is one SIMD
    /// lane and every float of the tile takes a vector register) 4 rows: 8 rows (32 accumulators)
    /// spill there. Single runs on 2 shared cores gave 2.1-3.8 GFLOP/s for 4 rows, 1.3-1.5 for 8
    /// and 1.1 for 2, but the machine's noise is as large (BENCHMARKS.md). Other adapters get 8
    /// rows x 64 invocations (32 accumulators, within a GPU's register file); not yet measured.
    pub fn for_adapter(info: &wgpu::AdapterInfo) -> LinearTile {
        match info.device_type {
            wgpu::DeviceType::Cpu => LinearTile { rows: 4, wg_x: 64 },
            _ => LinearTile { rows: 8, wg_x: 64 },
        }
    }

    /// The adapter's tile, with the workgroup narrowed for a network of width `hidden` so that
    /// a workgroup's columns (4 x `wg_x`) do not exceed the width by more than a factor of two:
    /// at width 128 a 64-wide workgroup would leave half its invocations idle.
    pub fn for_network(info: &wgpu::AdapterInfo, hidden: usize) -> LinearTile {
        let tile = Self::for_adapter(info);
        let chunks = hidden.div_ceil(Self::COLS as usize).next_power_of_two().max(8) as u32;
        LinearTile { wg_x: tile.wg_x.min(chunks), ..tile }
    }

    /// The override constants of the shader.
    pub fn constants(self) -> Vec<(&'static str, f64)> {
        vec![("TM", self.rows as f64), ("WG_X", self.wg_x as f64)]
    }

    /// Workgroups giving each invocation one tile of a `rows x cols` output (each dimension kept
    /// under the dispatch limit; the shader's grid-stride loops cover any remainder).
    pub fn groups(self, rows: usize, cols: usize) -> [u32; 3] {
        const MAX: usize = 65535;
        let x = cols.div_ceil((Self::COLS * self.wg_x) as usize).min(MAX);
        let y = rows.div_ceil(self.rows as usize).min(MAX);
        [x as u32, y as u32, 1]
    }
}
