//! The network's kernels, one file per op family, each named like its CPU twin (`cpu/<op>.rs`)
//! and its shader (`shaders/<op>.wgsl`): its entry points, its bindings as a struct with one named
//! field per WGSL binding (declared with [`bindings!`], which also yields the bind-group layout,
//! so the slot numbers are written once, beside the field names), its uniform struct (named and
//! laid out as the WGSL struct), its workgroup size (one Rust constant passed to the shader as a
//! pipeline-overridable constant) and the function that makes its dispatch.
//!
//! This file holds what they share: the binding type, the kernel table and the dispatches.

pub mod adam;
pub mod batchnorm;
pub mod linear;
pub mod linear_tex;
pub mod residual;

use crate::error::Result;
use crate::gpu::buffers::{range, whole};
use crate::gpu::context::Context;
use crate::gpu::kernel::{Binding, Kernel};
use crate::gpu::linear_path::LinearPath;
use crate::gpu::shaders::Shader;
use linear::LinearTile;

/// What one binding of a dispatch holds.
#[derive(Clone, Copy)]
pub enum Bind<'a> {
    /// `len` floats from float `offset` of a buffer; `len = 0` binds the whole buffer.
    Buffer { buf: &'a wgpu::Buffer, offset: usize, len: usize },
    /// A packed operand, read (`texture_2d`) or written (storage texture).
    Texture(&'a wgpu::TextureView),
}

impl<'a> Bind<'a> {
    /// The whole buffer (uniforms, and storage bound without a range).
    pub fn whole(buf: &'a wgpu::Buffer) -> Self {
        Bind::Buffer { buf, offset: 0, len: 0 }
    }

    /// The first `len` floats of `buf`.
    pub fn first(buf: &'a wgpu::Buffer, len: usize) -> Self {
        Bind::Buffer { buf, offset: 0, len }
    }

    /// `len` floats from float `offset` (a multiple of the layout's alignment).
    pub fn range(buf: &'a wgpu::Buffer, offset: usize, len: usize) -> Self {
        Bind::Buffer { buf, offset, len }
    }

    /// The same binding at least four floats long: the `array<vec4<f32>>` alias of a binding
    /// (every storage buffer has room for four floats; the shader uses the alias only when the
    /// bound matrix is whole vec4s, so at least four floats long).
    pub fn as_vec4(self) -> Self {
        match self {
            Bind::Buffer { buf, offset, len } => Bind::Buffer { buf, offset, len: if len == 0 { 0 } else { len.max(4) } },
            t => t,
        }
    }

    pub fn resource(self) -> wgpu::BindingResource<'a> {
        match self {
            Bind::Buffer { buf, len: 0, .. } => wgpu::BindingResource::Buffer(whole(buf)),
            Bind::Buffer { buf, offset, len } => wgpu::BindingResource::Buffer(range(buf, offset, len)),
            Bind::Texture(view) => wgpu::BindingResource::TextureView(view),
        }
    }
}

/// Declares the bindings of one entry point as a struct of named [`Bind`] fields, each with its
/// WGSL `@binding` number and use; `SLOTS` (the layout) and `resources()` follow field order.
macro_rules! bindings {
    ($(#[$doc:meta])* $name:ident { $($(#[$fdoc:meta])* $field:ident: $slot:literal $kind:ident),* $(,)? }) => {
        $(#[$doc])*
        pub struct $name<'a> {
            $($(#[$fdoc])* pub $field: $crate::gpu::kernels::Bind<'a>,)*
        }

        impl<'a> $name<'a> {
            /// (WGSL binding number, use) of each field, in field order.
            pub const SLOTS: &'static [(u32, $crate::gpu::kernel::Binding)] = &[$(($slot, $crate::gpu::kernel::Binding::$kind)),*];

            /// The fields' resources, in field order.
            pub fn resources(&self) -> Vec<wgpu::BindingResource<'a>> {
                vec![$(self.$field.resource()),*]
            }
        }
    };
}
pub(crate) use bindings;

/// Which override constants a kernel takes beyond its fixed ones.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tiling {
    None,
    /// `TM` and `WG_X` of the register-tiled products (`linear.wgsl`).
    Tile,
    /// `WG_X` of the textured products (`linear_tex.wgsl`).
    WgX,
}

/// One entry point: its shader, name, bind-group layout and override constants.
pub struct KernelSpec {
    pub shader: Shader,
    pub entry: &'static str,
    pub slots: &'static [(u32, Binding)],
    /// Fixed override constants, e.g. `("WG", 64)`: the workgroup size the dispatch assumes.
    pub overrides: &'static [(&'static str, u32)],
    pub tiling: Tiling,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MlpKernel {
    LinearForward,
    LinearTranspose,
    LinearBackwardInput,
    LinearBackwardWeight,
    LinearBackwardBias,
    /// Batch norm fused with ReLU and dropout (`batchnorm.wgsl`).
    BatchnormForwardTrain,
    BatchnormForwardEval,
    BatchnormBackward,
    /// The same forward at the end of a residual block, also writing h_{k+1} = a + h_k.
    BatchnormResidualForwardTrain,
    BatchnormResidualForwardEval,
    ResidualForward,
    ResidualBackward,
    AdamStep,
    /// `linear_tex.wgsl` (textured linear path only): packing of W and X^T in the forward pass,
    /// of dZ in the backward pass, and the products of each pass.
    PackForward,
    PackBackward,
    ProductForward,
    ProductBackward,
}

impl MlpKernel {
    /// In discriminant order, so `ALL[k as usize] == k`.
    pub const ALL: &'static [MlpKernel] = &[
        MlpKernel::LinearForward,
        MlpKernel::LinearTranspose,
        MlpKernel::LinearBackwardInput,
        MlpKernel::LinearBackwardWeight,
        MlpKernel::LinearBackwardBias,
        MlpKernel::BatchnormForwardTrain,
        MlpKernel::BatchnormForwardEval,
        MlpKernel::BatchnormBackward,
        MlpKernel::BatchnormResidualForwardTrain,
        MlpKernel::BatchnormResidualForwardEval,
        MlpKernel::ResidualForward,
        MlpKernel::ResidualBackward,
        MlpKernel::AdamStep,
        MlpKernel::PackForward,
        MlpKernel::PackBackward,
        MlpKernel::ProductForward,
        MlpKernel::ProductBackward,
    ];

    /// The entry point, as its op family's file declares it.
    pub fn spec(self) -> &'static KernelSpec {
        match self {
            MlpKernel::LinearForward => &linear::FORWARD,
            MlpKernel::LinearTranspose => &linear::TRANSPOSE,
            MlpKernel::LinearBackwardInput => &linear::BACKWARD_INPUT,
            MlpKernel::LinearBackwardWeight => &linear::BACKWARD_WEIGHT,
            MlpKernel::LinearBackwardBias => &linear::BACKWARD_BIAS,
            MlpKernel::BatchnormForwardTrain => &batchnorm::FORWARD_TRAIN,
            MlpKernel::BatchnormForwardEval => &batchnorm::FORWARD_EVAL,
            MlpKernel::BatchnormBackward => &batchnorm::BACKWARD,
            MlpKernel::BatchnormResidualForwardTrain => &batchnorm::RESIDUAL_FORWARD_TRAIN,
            MlpKernel::BatchnormResidualForwardEval => &batchnorm::RESIDUAL_FORWARD_EVAL,
            MlpKernel::ResidualForward => &residual::FORWARD,
            MlpKernel::ResidualBackward => &residual::BACKWARD,
            MlpKernel::AdamStep => &adam::STEP,
            MlpKernel::PackForward | MlpKernel::PackBackward => &linear_tex::PACK,
            MlpKernel::ProductForward | MlpKernel::ProductBackward => &linear_tex::PRODUCT,
        }
    }

    /// Whether the kernel is one of the textured linear path's (built only where it runs).
    pub fn textured(self) -> bool {
        self.spec().shader == Shader::LinearTex
    }

    /// Storage buffers the kernel binds (a device with fewer per stage cannot build it).
    pub fn storage_buffers(self) -> u32 {
        self.spec().slots.iter().filter(|(_, b)| matches!(b, Binding::Read | Binding::ReadWrite)).count() as u32
    }

    /// The family this kernel is timed under in the benchmark.
    pub fn family(self) -> KernelFamily {
        use MlpKernel::*;
        match self {
            LinearForward | LinearTranspose | PackForward | ProductForward => KernelFamily::LinearForward,
            LinearBackwardInput | LinearBackwardWeight | LinearBackwardBias | PackBackward | ProductBackward => {
                KernelFamily::LinearBackward
            }
            BatchnormForwardTrain | BatchnormForwardEval | BatchnormBackward | BatchnormResidualForwardTrain
            | BatchnormResidualForwardEval => KernelFamily::BatchNormActivation,
            ResidualForward | ResidualBackward => KernelFamily::Residual,
            AdamStep => KernelFamily::Adam,
        }
    }

    /// Builds the kernel; the linear products get the tile of the context's adapter.
    pub fn build(self, ctx: &Context) -> Result<Kernel> {
        self.build_tiled(ctx, LinearTile::for_adapter(&ctx.info))
    }

    /// Builds the kernel with `tile` for the linear products.
    pub fn build_tiled(self, ctx: &Context, tile: LinearTile) -> Result<Kernel> {
        let spec = self.spec();
        let mut constants: Vec<(&str, f64)> = spec.overrides.iter().map(|&(name, v)| (name, v as f64)).collect();
        match spec.tiling {
            Tiling::None => {}
            Tiling::Tile => constants.extend(tile.constants()),
            Tiling::WgX => constants.push(("WG_X", tile.wg_x as f64)),
        }
        Kernel::with_slots(ctx, spec.shader, spec.entry, spec.slots, &constants)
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

/// One recorded dispatch: kernel, bind group, workgroup counts.
pub struct Dispatch {
    pub kernel: MlpKernel,
    bind_group: wgpu::BindGroup,
    groups: [u32; 3],
}

/// Every dispatch of the network for one batch size (built by `gpu::plan`); the uniforms are
/// kept alive with their bind groups.
pub struct Plan {
    pub train_forward: Vec<Dispatch>,
    pub eval_forward: Vec<Dispatch>,
    pub backward: Vec<Dispatch>,
    pub uniforms: Vec<wgpu::Buffer>,
}

/// Every kernel a network uses, indexed by `MlpKernel` discriminant (`None`: not used on this
/// linear path, or binding more storage buffers than the device allows: the plan then uses the
/// unfused kernels).
pub struct Kernels {
    built: Vec<Option<Kernel>>,
    path: LinearPath,
}

impl Kernels {
    pub fn build(ctx: &Context, tile: LinearTile, path: LinearPath) -> Result<Kernels> {
        let fits = |k: MlpKernel| k.storage_buffers() <= ctx.limits.max_storage_buffers_per_shader_stage;
        let built = MlpKernel::ALL
            .iter()
            .map(|&k| if (k.textured() && path != LinearPath::Textured) || !fits(k) { Ok(None) } else { k.build_tiled(ctx, tile).map(Some) })
            .collect::<Result<_>>()?;
        Ok(Kernels { built, path })
    }

    /// Whether `k` is built here.
    pub fn has(&self, k: MlpKernel) -> bool {
        self.built[k as usize].is_some()
    }

    fn get(&self, k: MlpKernel) -> &Kernel {
        self.built[k as usize]
            .as_ref()
            .unwrap_or_else(|| panic!("kernel {k:?} is not built on the {} path", self.path.name()))
    }

    /// The dispatch of `k` over `groups`, its bind group made from `resources` (one per slot, in
    /// the order of the kernel's bindings struct).
    pub fn dispatch(&self, ctx: &Context, k: MlpKernel, resources: &[wgpu::BindingResource<'_>], groups: [u32; 3]) -> Dispatch {
        Dispatch { kernel: k, bind_group: self.get(k).bind_resources(ctx, resources), groups }
    }

    /// Records `dispatches` in order.
    pub fn record<'d>(&self, pass: &mut wgpu::ComputePass<'_>, dispatches: impl IntoIterator<Item = &'d Dispatch>) {
        for d in dispatches {
            self.get(d.kernel).dispatch(pass, &d.bind_group, d.groups);
        }
    }
}
