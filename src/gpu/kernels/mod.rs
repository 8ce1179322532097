//! Every kernel, one file per op family, each named like its CPU twin (`cpu/<op>.rs`) and its
//! shader (`shaders/<op>.wgsl`): its entry points, its bindings as a struct with one named field
//! per WGSL binding (declared with [`bindings!`], which also yields the bind-group layout, so the
//! slot numbers are written once, beside the field names), its uniform struct (named and laid out
//! as the WGSL struct), its workgroup size (one Rust constant passed to the shader as a
//! pipeline-overridable constant) and the function that makes its dispatch.
//!
//! This file holds what they share: the binding type, the one registry of kernels ([`KernelId`],
//! the network's and the losses'), the built kernels and the dispatches.

pub mod adam;
pub mod batchnorm;
pub mod linear;
pub mod linear_tile;
pub mod loss;
pub mod residual;

use std::sync::Arc;

use crate::error::Result;
use crate::gpu::buffers::{range, whole};
use crate::gpu::context::Context;
use crate::gpu::kernel::{Binding, Kernel};
use crate::gpu::shaders::Shader;
use linear::ProductVariant;

/// What one binding of a dispatch holds: `len` floats from float `offset` of a buffer; `len = 0`
/// binds the whole buffer.
#[derive(Clone, Copy)]
pub struct Bind<'a> {
    buf: &'a wgpu::Buffer,
    offset: usize,
    len: usize,
}

impl<'a> Bind<'a> {
    /// The whole buffer (uniforms, and storage bound without a range).
    pub fn whole(buf: &'a wgpu::Buffer) -> Self {
        Bind { buf, offset: 0, len: 0 }
    }

    /// The first `len` floats of `buf`.
    pub fn first(buf: &'a wgpu::Buffer, len: usize) -> Self {
        Bind { buf, offset: 0, len }
    }

    /// `len` floats from float `offset` (a multiple of the layout's alignment).
    pub fn range(buf: &'a wgpu::Buffer, offset: usize, len: usize) -> Self {
        Bind { buf, offset, len }
    }

    /// The same binding with its length rounded up to whole vec4s (the buffer must hold them:
    /// `buffers::storage` rounds every buffer up, and parameter tensors sit 64 floats apart).
    pub fn vec4s(self) -> Self {
        Bind { len: self.len.next_multiple_of(4), ..self }
    }

    pub fn resource(self) -> wgpu::BindingResource<'a> {
        match self.len {
            0 => wgpu::BindingResource::Buffer(whole(self.buf)),
            len => wgpu::BindingResource::Buffer(range(self.buf, self.offset, len)),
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

/// One entry point: its shader, name, bind-group layout and override constants.
pub struct KernelSpec {
    pub shader: Shader,
    pub entry: &'static str,
    pub slots: &'static [(u32, Binding)],
    /// Fixed override constants, e.g. `("WG", 64)`: the workgroup size the dispatch assumes.
    pub overrides: &'static [(&'static str, u32)],
    /// Whether it is a product of `linear.wgsl`, built per [`ProductVariant`] (its tile and
    /// operand alignment as override constants) instead of once.
    pub product: bool,
}

/// Declares the kernel registry from one list of (name, spec, family): the enum, `ALL` in the
/// list's order (so `ALL[k as usize] == k` by construction, which [`Kernels`] indexes by), and the
/// two lookups.
macro_rules! registry {
    ($($(#[$doc:meta])* $id:ident => $spec:expr, $family:ident;)*) => {
        /// Every kernel mvlift runs, one entry point each: the network's and the losses'.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum KernelId {
            $($(#[$doc])* $id,)*
        }

        impl KernelId {
            /// Every kernel, in declaration order; the shader reflection test walks it.
            pub const ALL: &'static [KernelId] = &[$(KernelId::$id),*];

            /// The entry point, as its op family's file declares it.
            pub fn spec(self) -> &'static KernelSpec {
                match self {
                    $(KernelId::$id => &$spec,)*
                }
            }

            /// The family this kernel is timed under in the benchmark.
            pub fn family(self) -> KernelFamily {
                match self {
                    $(KernelId::$id => KernelFamily::$family,)*
                }
            }
        }
    };
}

registry! {
    LinearForward => linear::FORWARD, LinearForward;
    LinearBackwardInput => linear::BACKWARD_INPUT, LinearBackward;
    LinearBackwardWeight => linear::BACKWARD_WEIGHT, LinearBackward;
    LinearBackwardBias => linear::BACKWARD_BIAS, LinearBackward;
    /// Batch norm fused with ReLU and dropout (`batchnorm.wgsl`); at the end of a residual block
    /// the forwards also write h_{k+1} = a + h_k.
    BatchnormForwardTrain => batchnorm::FORWARD_TRAIN, BatchNormActivation;
    BatchnormForwardEval => batchnorm::FORWARD_EVAL, BatchNormActivation;
    BatchnormBackward => batchnorm::BACKWARD, BatchNormActivation;
    ResidualBackward => residual::BACKWARD, Residual;
    AdamStep => adam::STEP, Adam;
    /// The geometry and the losses, forward and backward (`loss.wgsl`).
    LossForwardBackward => loss::FORWARD_BACKWARD, Losses;
    ReduceTerms => loss::REDUCE_TERMS, Losses;
}

impl KernelId {
    /// Storage buffers the kernel binds.
    pub fn storage_buffers(self) -> u32 {
        self.spec()
            .slots
            .iter()
            .filter(|(_, b)| matches!(b, Binding::Read | Binding::ReadWrite))
            .count() as u32
    }

    /// Builds a kernel that is not a product (panics on a product: a programming error).
    pub fn build(self, ctx: &Context) -> Result<Kernel> {
        assert!(!self.spec().product, "{self:?} is built per tile: build_product");
        Self::build_spec(ctx, self.spec(), &[])
    }

    /// The entry point of `linear_subgroup.wgsl` that computes this product for subgroup
    /// tiles (`None` for a kernel that is not a product).
    pub fn subgroup_spec(self) -> Option<&'static KernelSpec> {
        match self {
            KernelId::LinearForward => Some(&linear::FORWARD_SUBGROUP),
            KernelId::LinearBackwardInput => Some(&linear::BACKWARD_INPUT_SUBGROUP),
            KernelId::LinearBackwardWeight => Some(&linear::BACKWARD_WEIGHT_SUBGROUP),
            _ => None,
        }
    }

    /// Builds a product of `linear.wgsl` for one variant, from `linear_subgroup.wgsl` for a
    /// subgroup tile (panics on another kernel).
    pub fn build_product(self, ctx: &Context, variant: ProductVariant) -> Result<Kernel> {
        assert!(self.spec().product, "{self:?} is not a product: build");
        let spec = match variant.tile.subgroup {
            true => self.subgroup_spec().expect("every product has a subgroup entry point"),
            false => self.spec(),
        };
        Self::build_spec(ctx, spec, &variant.tile.constants(variant.a_vec4, variant.b_vec4))
    }

    fn build_spec(
        ctx: &Context,
        spec: &KernelSpec,
        extra: &[(&'static str, f64)],
    ) -> Result<Kernel> {
        let mut constants: Vec<(&str, f64)> =
            spec.overrides.iter().map(|&(name, v)| (name, v as f64)).collect();
        constants.extend_from_slice(extra);
        Kernel::with_slots(ctx, spec.shader, spec.entry, spec.slots, &constants)
    }
}

/// The kernel families of a training step, as the benchmark reports them, in the order a step
/// runs them first. Batch norm, ReLU and dropout are one family: one fused kernel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KernelFamily {
    LinearForward,
    LinearBackward,
    Losses,
    BatchNormActivation,
    Residual,
    Adam,
}

impl KernelFamily {
    pub const ALL: &'static [KernelFamily] = &[
        KernelFamily::LinearForward,
        KernelFamily::LinearBackward,
        KernelFamily::Losses,
        KernelFamily::BatchNormActivation,
        KernelFamily::Residual,
        KernelFamily::Adam,
    ];

    /// The name used in benchmark reports.
    pub fn name(self) -> &'static str {
        match self {
            KernelFamily::LinearForward => "linear_forward",
            KernelFamily::LinearBackward => "linear_backward",
            KernelFamily::Losses => "geometry_and_losses",
            KernelFamily::BatchNormActivation => "batch_norm_relu_dropout",
            KernelFamily::Residual => "residual",
            KernelFamily::Adam => "adam",
        }
    }
}

/// One recorded dispatch: kernel, bind group, workgroup counts.
pub struct Dispatch {
    id: KernelId,
    kernel: Arc<Kernel>,
    bind_group: wgpu::BindGroup,
    groups: [u32; 3],
}

impl Dispatch {
    pub fn kernel(&self) -> KernelId {
        self.id
    }

    /// Workgroups dispatched.
    pub fn groups(&self) -> [u32; 3] {
        self.groups
    }
}

/// Every kernel of the registry: the ones built once, indexed by `KernelId`, and the products
/// of `linear.wgsl`, built on first use for each variant (tile and operand alignment). Their
/// pipelines are the context's, built once per context ([`Context::pipeline`]).
pub struct Kernels {
    built: Vec<Option<Arc<Kernel>>>,
}

impl Kernels {
    pub fn build(ctx: &Context) -> Result<Kernels> {
        let built = KernelId::ALL
            .iter()
            .map(|&k| (!k.spec().product).then(|| k.build(ctx).map(Arc::new)).transpose())
            .collect::<Result<_>>()?;
        Ok(Kernels { built })
    }

    fn get(&self, k: KernelId) -> &Arc<Kernel> {
        self.built[k as usize].as_ref().unwrap_or_else(|| panic!("{k:?} is built per tile"))
    }

    /// The dispatch of `k` (not a product) over `groups`, its bind group made from `resources`
    /// (one per slot, in the order of the kernel's bindings struct).
    pub fn dispatch(
        &self,
        ctx: &Context,
        k: KernelId,
        resources: &[wgpu::BindingResource<'_>],
        groups: [u32; 3],
    ) -> Dispatch {
        let kernel = self.get(k).clone();
        Dispatch { id: k, bind_group: kernel.bind_resources(ctx, resources), kernel, groups }
    }

    /// The dispatch of product `k` built for `variant` (its pipeline built now if it is new).
    pub fn product_dispatch(
        &self,
        ctx: &Context,
        k: KernelId,
        variant: ProductVariant,
        resources: &[wgpu::BindingResource<'_>],
        groups: [u32; 3],
    ) -> Result<Dispatch> {
        let kernel = Arc::new(k.build_product(ctx, variant)?);
        Ok(Dispatch { id: k, bind_group: kernel.bind_resources(ctx, resources), kernel, groups })
    }

    /// Records `dispatches` in order.
    pub fn record<'d>(
        &self,
        pass: &mut wgpu::ComputePass<'_>,
        dispatches: impl IntoIterator<Item = &'d Dispatch>,
    ) {
        for d in dispatches {
            Self::record_one(pass, d);
        }
    }

    /// Records one dispatch.
    pub fn record_one(pass: &mut wgpu::ComputePass<'_>, d: &Dispatch) {
        d.kernel.dispatch(pass, &d.bind_group, d.groups);
    }
}
