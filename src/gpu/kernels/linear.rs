//! `shaders/linear.wgsl`, the twin of `cpu/linear.rs`: the workgroup-tiled products of the linear
//! layers, Y = X W^T + b and its gradients, each reading its operands in the layout they have
//! (no transpose is made). `linear_backward_weight` and `linear_backward_bias` together are
//! `cpu::linear::linear_backward_params`. The products are built per tile and per operand
//! alignment ([`ProductVariant`]); the tiles are in [`super::linear_tile`].

use bytemuck::{Pod, Zeroable};

use super::linear_tile::LinearTile;
use super::{bindings, Dispatch, KernelId, KernelSpec, Kernels};
use crate::error::Result;
use crate::gpu::context::Context;
use crate::gpu::kernel::groups_1d;
use crate::gpu::shaders::Shader;

/// Workgroup size of `linear_backward_bias` (`override BIAS_WG`).
pub const BIAS_WG: u32 = 64;

/// The uniform of every entry point: WGSL `struct LinearDims`.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Pod, Zeroable)]
pub struct LinearDims {
    /// B
    pub rows: u32,
    pub in_dim: u32,
    pub out_dim: u32,
    pub _pad: u32,
}

impl LinearDims {
    pub fn new(rows: usize, in_dim: usize, out_dim: usize) -> LinearDims {
        LinearDims { rows: rows as u32, in_dim: in_dim as u32, out_dim: out_dim as u32, _pad: 0 }
    }
}

bindings! {
    /// `linear_forward`: Y (B, out) = X (B, in) W^T + b (out).
    LinearForward {
        dims: 0 Uniform,
        /// X, bound as whole vec4s
        lhs: 1 Read,
        /// W (out, in), bound as whole vec4s
        rhs: 2 Read,
        bias: 3 Read,
        /// Y
        result: 4 ReadWrite,
    }
}

bindings! {
    /// `linear_backward_input`: dX (B, in) = dY (B, out) W (out, in).
    LinearBackwardInput {
        dims: 0 Uniform,
        /// dY, bound as whole vec4s
        lhs: 1 Read,
        /// W, bound as whole vec4s
        rhs: 2 Read,
        /// dX
        result: 4 ReadWrite,
    }
}

bindings! {
    /// `linear_backward_weight`: dW (out, in) = dY^T (out, B) X (B, in).
    LinearBackwardWeight {
        dims: 0 Uniform,
        /// dY, bound as whole vec4s
        lhs: 1 Read,
        /// X, bound as whole vec4s
        rhs: 2 Read,
        /// dW
        result: 4 ReadWrite,
    }
}

bindings! {
    /// `linear_backward_bias`: db (out) = the sum over rows of dY (B, out).
    LinearBackwardBias {
        dims: 0 Uniform,
        /// dY, bound as whole vec4s
        lhs: 1 Read,
        /// db
        result: 4 ReadWrite,
    }
}

const fn spec(
    entry: &'static str,
    slots: &'static [(u32, crate::gpu::kernel::Binding)],
    overrides: &'static [(&'static str, u32)],
    product: bool,
) -> KernelSpec {
    KernelSpec { shader: Shader::Linear, entry, slots, overrides, product }
}
pub const FORWARD: KernelSpec = spec("linear_forward", LinearForward::SLOTS, &[], true);
pub const BACKWARD_INPUT: KernelSpec =
    spec("linear_backward_input", LinearBackwardInput::SLOTS, &[], true);
pub const BACKWARD_WEIGHT: KernelSpec =
    spec("linear_backward_weight", LinearBackwardWeight::SLOTS, &[], true);
/// The products of `linear_subgroup.wgsl`, for subgroup tiles: the same bindings.
pub const FORWARD_SUBGROUP: KernelSpec =
    KernelSpec { shader: Shader::LinearSubgroup, entry: "linear_forward_subgroup", ..FORWARD };
pub const BACKWARD_INPUT_SUBGROUP: KernelSpec = KernelSpec {
    shader: Shader::LinearSubgroup,
    entry: "linear_backward_input_subgroup",
    ..BACKWARD_INPUT
};
pub const BACKWARD_WEIGHT_SUBGROUP: KernelSpec = KernelSpec {
    shader: Shader::LinearSubgroup,
    entry: "linear_backward_weight_subgroup",
    ..BACKWARD_WEIGHT
};
pub const BACKWARD_BIAS: KernelSpec =
    spec("linear_backward_bias", LinearBackwardBias::SLOTS, &[("BIAS_WG", BIAS_WG)], false);

/// The three products of a linear layer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Product {
    /// Y = X W^T + b
    Forward,
    /// dX = dY W
    BackwardInput,
    /// dW = dY^T X
    BackwardWeight,
}

impl Product {
    pub const ALL: [Product; 3] =
        [Product::Forward, Product::BackwardInput, Product::BackwardWeight];

    pub fn kernel(self) -> KernelId {
        match self {
            Product::Forward => KernelId::LinearForward,
            Product::BackwardInput => KernelId::LinearBackwardInput,
            Product::BackwardWeight => KernelId::LinearBackwardWeight,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Product::Forward => "forward",
            Product::BackwardInput => "backward_input",
            Product::BackwardWeight => "backward_weight",
        }
    }

    /// The product's C (m, n) and inner size k for a layer's dims.
    pub fn mnk(self, d: LinearDims) -> (usize, usize, usize) {
        let (b, i, o) = (d.rows as usize, d.in_dim as usize, d.out_dim as usize);
        match self {
            Product::Forward => (b, o, i),
            Product::BackwardInput => (b, i, o),
            Product::BackwardWeight => (o, i, b),
        }
    }

    /// Whether A's and B's rows are whole vec4s: A's rows are X's or dY's (length and stride
    /// `in` or `out`), B's are W's or X's.
    pub fn vec4_operands(self, d: LinearDims) -> (bool, bool) {
        let (i, o) = (d.in_dim.is_multiple_of(4), d.out_dim.is_multiple_of(4));
        match self {
            Product::Forward => (i, i),
            Product::BackwardInput => (o, i),
            Product::BackwardWeight => (o, i),
        }
    }

    /// Multiply-adds of the product times two.
    pub fn flops(self, d: LinearDims) -> f64 {
        let (m, n, k) = self.mnk(d);
        2.0 * m as f64 * n as f64 * k as f64
    }

    /// The pipeline variant for a layer's dims with `tile`.
    pub fn variant(self, d: LinearDims, tile: LinearTile) -> ProductVariant {
        let (a_vec4, b_vec4) = self.vec4_operands(d);
        ProductVariant { tile, a_vec4, b_vec4 }
    }
}

/// What a product's pipeline is built for: the tile, and whether each operand is read as vec4s.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ProductVariant {
    pub tile: LinearTile,
    pub a_vec4: bool,
    pub b_vec4: bool,
}

/// The dispatch of `product` for a layer of dims `d` with `tile`: one workgroup per
/// `bm x bn` block of C. `resources` in the order of the product's bindings struct.
pub fn product_dispatch(
    k: &Kernels,
    ctx: &Context,
    product: Product,
    resources: &[wgpu::BindingResource<'_>],
    d: LinearDims,
    tile: LinearTile,
) -> Result<Dispatch> {
    let (m, n, _) = product.mnk(d);
    k.product_dispatch(
        ctx,
        product.kernel(),
        product.variant(d, tile),
        resources,
        tile.groups(m, n),
    )
}

pub fn linear_forward(
    k: &Kernels,
    ctx: &Context,
    b: LinearForward,
    d: LinearDims,
    tile: LinearTile,
) -> Result<Dispatch> {
    let b = LinearForward { lhs: b.lhs.vec4s(), rhs: b.rhs.vec4s(), ..b };
    product_dispatch(k, ctx, Product::Forward, &b.resources(), d, tile)
}

pub fn linear_backward_input(
    k: &Kernels,
    ctx: &Context,
    b: LinearBackwardInput,
    d: LinearDims,
    tile: LinearTile,
) -> Result<Dispatch> {
    let b = LinearBackwardInput { lhs: b.lhs.vec4s(), rhs: b.rhs.vec4s(), ..b };
    product_dispatch(k, ctx, Product::BackwardInput, &b.resources(), d, tile)
}

pub fn linear_backward_weight(
    k: &Kernels,
    ctx: &Context,
    b: LinearBackwardWeight,
    d: LinearDims,
    tile: LinearTile,
) -> Result<Dispatch> {
    let b = LinearBackwardWeight { lhs: b.lhs.vec4s(), rhs: b.rhs.vec4s(), ..b };
    product_dispatch(k, ctx, Product::BackwardWeight, &b.resources(), d, tile)
}

/// One invocation per output feature.
pub fn linear_backward_bias(
    k: &Kernels,
    ctx: &Context,
    b: LinearBackwardBias,
    d: LinearDims,
) -> Dispatch {
    let b = LinearBackwardBias { lhs: b.lhs.vec4s(), ..b };
    k.dispatch(
        ctx,
        KernelId::LinearBackwardBias,
        &b.resources(),
        groups_1d(d.out_dim as usize, BIAS_WG),
    )
}
