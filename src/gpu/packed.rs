//! The packed operands of the textured linear path (see `shaders/linear_tex.wgsl`): rgba32float
//! textures, four columns a texel.

use crate::gpu::context::Context;
use crate::model::ParamLayout;

/// One packed matrix.
pub(crate) struct Packed {
    texture: wgpu::Texture,
    pub(crate) view: wgpu::TextureView,
}

impl Packed {
    /// Room for a packed matrix of up to `rows x cols`: ceil(cols / 4) x pad4(rows) texels.
    fn new(ctx: &Context, label: &str, rows: usize, cols: usize) -> Packed {
        let texture = ctx.device.create_texture(&wgpu::TextureDescriptor {
            label: Some(label),
            size: wgpu::Extent3d { width: cols.div_ceil(4) as u32, height: (rows.div_ceil(4) * 4) as u32, depth_or_array_layers: 1 },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: wgpu::TextureFormat::Rgba32Float,
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::STORAGE_BINDING,
            view_formats: &[],
        });
        let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
        Packed { texture, view }
    }

    fn bytes(&self) -> u64 {
        let s = self.texture.size();
        s.width as u64 * s.height as u64 * 16
    }
}

/// The packed operands of the textured path: per linear layer W (out, in) and X^T (in, R), made
/// in the forward pass and read again in the backward pass, and one dZ (R, out) scratch.
pub(crate) struct PackedOperands {
    pub(crate) w: Vec<Packed>,
    pub(crate) xt: Vec<Packed>,
    pub(crate) dz: Packed,
}

impl PackedOperands {
    /// Room for the layers of `pl` and batches of up to `max_rows`.
    pub(crate) fn new(ctx: &Context, pl: &ParamLayout, max_rows: usize) -> PackedOperands {
        PackedOperands {
            w: pl.linears.iter().enumerate().map(|(l, lin)| Packed::new(ctx, &format!("packed W{l}"), lin.out_dim, lin.in_dim)).collect(),
            xt: pl.linears.iter().enumerate().map(|(l, lin)| Packed::new(ctx, &format!("packed X^T{l}"), lin.in_dim, max_rows)).collect(),
            dz: Packed::new(ctx, "packed dZ", max_rows, pl.linears.iter().map(|l| l.out_dim).max().unwrap_or(1)),
        }
    }

    /// Bytes of every texture.
    pub(crate) fn bytes(&self) -> u64 {
        self.w.iter().chain(&self.xt).chain(std::iter::once(&self.dz)).map(Packed::bytes).sum()
    }
}
