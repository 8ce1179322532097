//! The network's kernels: which shader entry point each op and pass is, and how it binds its
//! buffers. The network (`gpu::mlp`) and the one-off runner of the tests (`gpu::ops`) both build
//! kernels from this one table.

use bytemuck::{Pod, Zeroable};

use crate::error::Result;
use crate::gpu::context::Context;
use crate::gpu::kernel::{Binding, Kernel};
use crate::gpu::shaders::Shader;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MlpKernel {
    LinearForward,
    LinearTranspose,
    LinearBackwardInput,
    LinearBackwardWeight,
    LinearBackwardBias,
    /// Batch norm fused with ReLU and dropout (`batchnorm.wgsl`).
    BnActTrain,
    BnActEval,
    BnActBackward,
    /// The same forward at the end of a residual block, also writing h_{k+1} = a + h_k.
    BnActResidualTrain,
    BnActResidualEval,
    ResidualForward,
    ResidualBackward,
    Adam,
    /// `linear_tex.wgsl` (textured linear path only): packing of W and X^T in the forward pass,
    /// of dZ in the backward pass, and the products of each pass.
    TexPackForward,
    TexPackBackward,
    TexProductForward,
    TexProductBackward,
}

use Binding::{Read as R, ReadWrite as W, StorageTexture as ST, Texture as T, Uniform as U};

impl MlpKernel {
    /// In discriminant order, so `ALL[k as usize] == k`.
    pub const ALL: &'static [MlpKernel] = &[
        MlpKernel::LinearForward,
        MlpKernel::LinearTranspose,
        MlpKernel::LinearBackwardInput,
        MlpKernel::LinearBackwardWeight,
        MlpKernel::LinearBackwardBias,
        MlpKernel::BnActTrain,
        MlpKernel::BnActEval,
        MlpKernel::BnActBackward,
        MlpKernel::BnActResidualTrain,
        MlpKernel::BnActResidualEval,
        MlpKernel::ResidualForward,
        MlpKernel::ResidualBackward,
        MlpKernel::Adam,
        MlpKernel::TexPackForward,
        MlpKernel::TexPackBackward,
        MlpKernel::TexProductForward,
        MlpKernel::TexProductBackward,
    ];

    /// Shader, entry point, and (binding number, use) of each binding in bind order.
    pub fn spec(self) -> (Shader, &'static str, &'static [(u32, Binding)]) {
        match self {
            // uniform dims, lhs = X, rhs = W^T, bias, result
            MlpKernel::LinearForward => (Shader::Linear, "linear_forward", &[(0, U), (1, R), (2, R), (3, R), (4, W)]),
            // uniform dims, lhs = W, result = W^T
            MlpKernel::LinearTranspose => (Shader::Linear, "linear_transpose", &[(0, U), (1, R), (4, W)]),
            MlpKernel::LinearBackwardInput => (Shader::Linear, "linear_backward_input", &[(0, U), (1, R), (2, R), (4, W)]),
            MlpKernel::LinearBackwardWeight => (Shader::Linear, "linear_backward_weight", &[(0, U), (1, R), (2, R), (4, W)]),
            MlpKernel::LinearBackwardBias => (Shader::Linear, "linear_backward_bias", &[(0, U), (1, R), (4, W)]),
            // dims, dropout, step, z, gamma, beta, xhat, stats, running, a
            MlpKernel::BnActTrain => (
                Shader::BatchNorm,
                "bn_act_forward_train",
                &[(0, U), (1, U), (2, U), (3, R), (4, R), (5, R), (6, W), (7, W), (8, W), (9, W)],
            ),
            // dims, z, gamma, beta, a, running
            MlpKernel::BnActEval => (Shader::BatchNorm, "bn_act_forward_eval", &[(0, U), (3, R), (4, R), (5, R), (9, W), (10, R)]),
            // dims, dropout, step, z, gamma, beta, xhat, stats, running, a, skip, hsum (9 storage)
            MlpKernel::BnActResidualTrain => (
                Shader::BatchNorm,
                "bn_act_residual_forward_train",
                &[(0, U), (1, U), (2, U), (3, R), (4, R), (5, R), (6, W), (7, W), (8, W), (9, W), (18, R), (19, W)],
            ),
            // dims, z, gamma, beta, a, running, skip, hsum
            MlpKernel::BnActResidualEval => (
                Shader::BatchNorm,
                "bn_act_residual_forward_eval",
                &[(0, U), (3, R), (4, R), (5, R), (9, W), (10, R), (18, R), (19, W)],
            ),
            // dims, dropout, gamma, da, a, xhat, stats, dz, dgamma, dbeta
            MlpKernel::BnActBackward => (
                Shader::BatchNorm,
                "bn_act_backward",
                &[(0, U), (1, U), (4, R), (11, R), (12, R), (13, R), (14, R), (15, W), (16, W), (17, W)],
            ),
            // count, a, b, out
            MlpKernel::ResidualForward => (Shader::Residual, "residual_forward", &[(0, U), (1, R), (2, R), (3, W)]),
            MlpKernel::ResidualBackward => (Shader::Residual, "residual_backward", &[(0, U), (1, R), (2, R), (3, W)]),
            // hyper, params, grads, m, v
            MlpKernel::Adam => (Shader::Adam, "adam_step", &[(0, U), (1, W), (2, R), (3, W), (4, W)]),
            // pack dims, source S, packed texture of S or S^T, S again (as vec4s)
            MlpKernel::TexPackForward | MlpKernel::TexPackBackward => (Shader::LinearTex, "pack", &[(0, U), (1, R), (2, ST), (3, R)]),
            // product dims, packed A, packed B, bias, result, result again (as vec4s)
            MlpKernel::TexProductForward | MlpKernel::TexProductBackward => {
                (Shader::LinearTex, "product", &[(0, U), (1, T), (2, T), (3, R), (4, W), (5, W)])
            }
        }
    }

    /// Whether the kernel is one of the textured linear path's (built only where it runs).
    pub fn textured(self) -> bool {
        self.spec().0 == Shader::LinearTex
    }

    /// Storage buffers the kernel binds (a device with fewer per stage cannot build it).
    pub fn storage_buffers(self) -> u32 {
        self.spec().2.iter().filter(|(_, b)| matches!(b, Binding::Read | Binding::ReadWrite)).count() as u32
    }

    /// The family this kernel is timed under in the benchmark.
    pub fn family(self) -> KernelFamily {
        match self {
            MlpKernel::LinearForward | MlpKernel::LinearTranspose | MlpKernel::TexPackForward | MlpKernel::TexProductForward => {
                KernelFamily::LinearForward
            }
            MlpKernel::LinearBackwardInput
            | MlpKernel::LinearBackwardWeight
            | MlpKernel::LinearBackwardBias
            | MlpKernel::TexPackBackward
            | MlpKernel::TexProductBackward => KernelFamily::LinearBackward,
            MlpKernel::BnActTrain
            | MlpKernel::BnActEval
            | MlpKernel::BnActBackward
            | MlpKernel::BnActResidualTrain
            | MlpKernel::BnActResidualEval => KernelFamily::BatchNormActivation,
            MlpKernel::ResidualForward | MlpKernel::ResidualBackward => KernelFamily::Residual,
            MlpKernel::Adam => KernelFamily::Adam,
        }
    }

    /// Builds the kernel; the linear products get the tile of the context's adapter.
    pub fn build(self, ctx: &Context) -> Result<Kernel> {
        self.build_tiled(ctx, LinearTile::for_adapter(&ctx.info))
    }

    /// Builds the kernel with `tile` for the linear products.
    pub fn build_tiled(self, ctx: &Context, tile: LinearTile) -> Result<Kernel> {
        let (shader, entry, slots) = self.spec();
        let constants = match self {
            MlpKernel::LinearForward | MlpKernel::LinearBackwardInput | MlpKernel::LinearBackwardWeight => tile.constants(),
            MlpKernel::TexProductForward | MlpKernel::TexProductBackward => vec![("WG_X", tile.wg_x as f64)],
            _ => Vec::new(),
        };
        Kernel::with_slots(ctx, shader, entry, slots, &constants)
    }
}

/// The register tile of the linear-layer products (`shaders/linear.wgsl`): each invocation
/// computes `rows` x 4 outputs, a workgroup is `wg_x` invocations side by side along the columns.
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

/// The network's kernel families, as the benchmark reports them (the losses are a sixth family,
/// timed through `gpu::loss`). Batch norm, ReLU and dropout are one family: one fused kernel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KernelFamily {
    LinearForward,
    LinearBackward,
    BatchNormActivation,
    Residual,
    Adam,
}

impl KernelFamily {
    pub const ALL: &'static [KernelFamily] = &[
        KernelFamily::LinearForward,
        KernelFamily::LinearBackward,
        KernelFamily::BatchNormActivation,
        KernelFamily::Residual,
        KernelFamily::Adam,
    ];

    /// The name used in benchmark reports.
    pub fn name(self) -> &'static str {
        match self {
            KernelFamily::LinearForward => "linear_forward",
            KernelFamily::LinearBackward => "linear_backward",
            KernelFamily::BatchNormActivation => "batch_norm_relu_dropout",
            KernelFamily::Residual => "residual",
            KernelFamily::Adam => "adam",
        }
    }
}

// The uniforms of the kernels above, laid out as the WGSL structs of the same names.

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub struct LinearDims {
    pub rows: u32,
    pub in_dim: u32,
    pub out_dim: u32,
    pub _pad: u32,
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub struct PackDims {
    pub rows: u32,
    pub cols: u32,
    pub transpose: u32,
    pub _pad: u32,
}

impl PackDims {
    /// Packing of S (`rows`, `cols`), or of S^T when `transpose`.
    pub fn new(rows: usize, cols: usize, transpose: bool) -> Self {
        PackDims { rows: rows as u32, cols: cols as u32, transpose: transpose as u32, _pad: 0 }
    }

    /// Workgroups of `pack`: one invocation per texel of the packed extent of T.
    pub fn groups(self) -> [u32; 3] {
        let (t_rows, t_cols) = if self.transpose != 0 { (self.cols, self.rows) } else { (self.rows, self.cols) };
        [t_cols.div_ceil(4).div_ceil(64), t_rows.div_ceil(4) * 4, 1]
    }
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub struct ProductDims {
    pub m: u32,
    pub n: u32,
    pub k4: u32,
    pub transpose: u32,
    pub bias: u32,
    pub _pad: [u32; 3],
}

impl ProductDims {
    /// C (`m`, `n`) = A (`m`, `k`) B (`k`, `n`), stored transposed when `transpose`.
    pub fn new(m: usize, n: usize, k: usize, transpose: bool, bias: bool) -> Self {
        ProductDims { m: m as u32, n: n as u32, k4: k.div_ceil(4) as u32, transpose: transpose as u32, bias: bias as u32, _pad: [0; 3] }
    }

    /// Workgroups of `product` with `wg_x` invocations: 8 rows x 4 columns per invocation.
    pub fn groups(self, wg_x: u32) -> [u32; 3] {
        [self.n.div_ceil(4).div_ceil(wg_x), self.m.div_ceil(8), 1]
    }
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub struct BnDims {
    pub rows: u32,
    pub features: u32,
    pub eps: f32,
    pub momentum: f32,
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub struct DropoutUniform {
    pub layer: u32,
    pub threshold: u32,
    pub train: u32,
    pub scale: f32,
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub struct StepUniform {
    pub seed: u32,
    pub step: u32,
    pub _pad: [u32; 2],
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub struct CountParams {
    pub n: u32,
    pub _pad: [u32; 3],
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
pub struct AdamUniform {
    pub n: u32,
    pub _pad: [u32; 3],
    pub lr: f32,
    pub beta1: f32,
    pub beta2: f32,
    pub eps: f32,
    pub weight_decay: f32,
    pub bc1: f32,
    pub bc2: f32,
    pub _pad1: f32,
}

impl AdamUniform {
    /// The uniform of Adam step `t` (1-based) over `n` parameters, a multiple of 4 (the kernel
    /// updates vec4s; dispatch `n / 4` invocations).
    pub fn new(hp: &crate::backend::AdamHyper, t: u32, n: usize) -> Self {
        assert!(n.is_multiple_of(4), "Adam runs over vec4s: {n} parameters is not a multiple of 4");
        let (bc1, bc2) = hp.bias_corrections(t);
        AdamUniform {
            n: n as u32,
            _pad: [0; 3],
            lr: hp.lr,
            beta1: hp.beta1,
            beta2: hp.beta2,
            eps: hp.eps,
            weight_decay: hp.weight_decay,
            bc1,
            bc2,
            _pad1: 0.0,
        }
    }
}

