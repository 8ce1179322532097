//! Which kernels run the network's linear layers on a device.
//!
//! - [`LinearPath::Buffer`]: the register-tiled products of `shaders/linear.wgsl`, reading
//!   storage buffers. Every adapter can run them.
//! - [`LinearPath::Textured`]: the products of `shaders/linear_tex.wgsl`, reading packed
//!   rgba32float textures and sharing rows across subgroups. Chosen on CPU adapters (lavapipe),
//!   where storage-buffer loads in loops are very slow; it needs subgroups of at least 8 lanes
//!   and textures as large as the layers and the batch.
//!
//! `MVLIFT_LINEAR_PATH=buffer|textured` overrides the choice (the benchmark and the tests use it
//! to compare both on one adapter).

use crate::error::{Error, Result};
use crate::gpu::context::Context;
use crate::model::MlpSpec;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinearPath {
    Buffer,
    Textured,
}

/// The environment variable that overrides the choice.
pub const ENV: &str = "MVLIFT_LINEAR_PATH";

impl LinearPath {
    pub fn name(self) -> &'static str {
        match self {
            LinearPath::Buffer => "buffer",
            LinearPath::Textured => "textured",
        }
    }

    /// Why the textured path cannot run this network for `max_rows` on `ctx`, if it cannot.
    pub fn textured_unsupported(ctx: &Context, spec: &MlpSpec, max_rows: usize) -> Option<String> {
        if !ctx.device.features().contains(wgpu::Features::SUBGROUP) {
            return Some(format!("adapter `{}` has no subgroup operations (Features::SUBGROUP)", ctx.info.name));
        }
        if ctx.info.subgroup_min_size < 8 {
            return Some(format!("adapter `{}` has subgroups of {} lanes; the textured products need 8", ctx.info.name, ctx.info.subgroup_min_size));
        }
        // Packed textures are ceil(cols / 4) x pad4(rows) texels; the pack dispatch has one
        // workgroup row per texel row.
        let limit = ctx.limits.max_texture_dimension_2d.min(ctx.limits.max_compute_workgroups_per_dimension) as usize;
        let largest = [max_rows, spec.hidden, spec.in_dim(), spec.out_dim()].into_iter().max().unwrap_or(0);
        if largest.div_ceil(4) * 4 > limit {
            return Some(format!("a packed operand of {largest} rows exceeds the adapter's texture or dispatch size limit of {limit}"));
        }
        None
    }

    /// The path for this network: the override if set, else textured on CPU adapters that can
    /// run it and buffer everywhere else.
    pub fn choose(ctx: &Context, spec: &MlpSpec, max_rows: usize) -> Result<LinearPath> {
        match std::env::var(ENV).ok().filter(|s| !s.is_empty()) {
            Some(v) => {
                let path = Self::parse(&v)
                    .ok_or_else(|| Error::Config { key: ENV.into(), msg: format!("`{v}` is neither `buffer` nor `textured`") })?;
                Self::check(path, ctx, spec, max_rows)
            }
            None => {
                let cpu = ctx.info.device_type == wgpu::DeviceType::Cpu;
                let ok = Self::textured_unsupported(ctx, spec, max_rows).is_none();
                Ok(if cpu && ok { LinearPath::Textured } else { LinearPath::Buffer })
            }
        }
    }

    /// `path` if it can run here, else an error saying why not.
    pub fn check(path: LinearPath, ctx: &Context, spec: &MlpSpec, max_rows: usize) -> Result<LinearPath> {
        if path == LinearPath::Textured {
            if let Some(why) = Self::textured_unsupported(ctx, spec, max_rows) {
                return Err(Error::Gpu { during: "choosing the textured linear path".into(), msg: format!("it cannot run here: {why}") });
            }
        }
        Ok(path)
    }

    pub fn parse(s: &str) -> Option<LinearPath> {
        match s.to_ascii_lowercase().as_str() {
            "buffer" => Some(LinearPath::Buffer),
            "textured" => Some(LinearPath::Textured),
            _ => None,
        }
    }
}
