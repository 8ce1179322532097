//! `shaders/linear_tex.wgsl`, the textured path of the linear layers (`LinearPath::Textured`;
//! twin of `cpu/linear.rs`): `pack` writes an operand into an rgba32float texture, `product`
//! multiplies two packed operands, sharing rows across a subgroup.

use bytemuck::{Pod, Zeroable};

use super::{bindings, Dispatch, KernelSpec, Kernels, MlpKernel, Tiling};
use crate::gpu::context::Context;
use crate::gpu::shaders::Shader;

/// Workgroup width of `pack` (`override PACK_WG`): texel columns per workgroup.
pub const PACK_WG: u32 = 64;

/// Rows of C per invocation of `product`: fixed in the shader, whose eight unrolled subgroup
/// broadcasts each share one row.
pub const PRODUCT_ROWS: u32 = 8;

/// WGSL `struct PackDims`.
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
        [t_cols.div_ceil(4).div_ceil(PACK_WG), t_rows.div_ceil(4) * 4, 1]
    }
}

/// WGSL `struct ProductDims`.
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
        [self.n.div_ceil(4).div_ceil(wg_x), self.m.div_ceil(PRODUCT_ROWS), 1]
    }
}

bindings! {
    /// `pack`: T = S or S^T, packed four columns a texel.
    Pack {
        pack_dims: 0 Uniform,
        /// S
        src: 1 Read,
        /// T, packed
        packed: 2 StorageTexture,
        /// S again, as vec4s
        src4: 3 Read,
    }
}

bindings! {
    /// `product`: C = A B (+ bias per row), from packed A and B.
    Product {
        dims: 0 Uniform,
        a_tex: 1 Texture,
        b_tex: 2 Texture,
        bias: 3 Read,
        /// C, or C^T when `transpose`
        result: 4 ReadWrite,
        /// C again, as vec4s
        result4: 5 ReadWrite,
    }
}

pub const PACK: KernelSpec =
    KernelSpec { shader: Shader::LinearTex, entry: "pack", slots: Pack::SLOTS, overrides: &[("PACK_WG", PACK_WG)], tiling: Tiling::None };
pub const PRODUCT: KernelSpec =
    KernelSpec { shader: Shader::LinearTex, entry: "product", slots: Product::SLOTS, overrides: &[], tiling: Tiling::WgX };

/// `kernel` is `PackForward` or `PackBackward` (the same entry point, timed apart).
pub fn pack(k: &Kernels, ctx: &Context, kernel: MlpKernel, b: Pack, d: PackDims) -> Dispatch {
    k.dispatch(ctx, kernel, &b.resources(), d.groups())
}

/// `kernel` is `ProductForward` or `ProductBackward`; `wg_x` the `WG_X` it was built with.
pub fn product(k: &Kernels, ctx: &Context, kernel: MlpKernel, b: Product, d: ProductDims, wg_x: u32) -> Dispatch {
    k.dispatch(ctx, kernel, &b.resources(), d.groups(wg_x))
}
