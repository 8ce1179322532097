//! Timing the candidate tiles of one product on the adapter, on buffers of the product's own
//! shape: each candidate that fits the adapter's limits is built, run once untimed (a software
//! adapter compiles the kernel at its first dispatch), then timed [`REPEATS`] times, each a
//! submission of enough dispatches to last about [`TARGET_SECONDS`]; the median counts.

use std::time::Instant;

use crate::error::{Error, Result};
use crate::gpu::buffers;
use crate::gpu::context::Context;
use crate::gpu::kernels::linear::{self, LinearDims, Product};
use crate::gpu::kernels::linear_tile::LinearTile;
use crate::gpu::kernels::{Bind, Dispatch, Kernels};

/// Timed submissions per candidate.
pub const REPEATS: usize = 3;
/// About how long one timed submission should run: long enough that the submission's own cost
/// does not decide, short enough that tuning a network takes seconds.
pub const TARGET_SECONDS: f64 = 0.02;

/// Buffers of one product's shape and the dispatch of any tile on them.
pub struct ProductBench {
    product: Product,
    dims: LinearDims,
    uniform: wgpu::Buffer,
    lhs: wgpu::Buffer,
    rhs: wgpu::Buffer,
    bias: wgpu::Buffer,
    result: wgpu::Buffer,
}

impl ProductBench {
    /// Buffers for `product` of a layer of dims `d`, filled with small values (no denormals,
    /// no overflow: the time must not depend on the data).
    pub fn new(ctx: &Context, product: Product, d: LinearDims) -> ProductBench {
        let (b, i, o) = (d.rows as usize, d.in_dim as usize, d.out_dim as usize);
        let (lhs_len, rhs_len, out_len) = match product {
            Product::Forward => (b * i, o * i, b * o),
            Product::BackwardInput => (b * o, o * i, b * i),
            Product::BackwardWeight => (b * o, b * i, o * i),
        };
        let filled = |label: &str, n: usize| {
            let buf = buffers::storage(ctx, label, n);
            let data: Vec<f32> = (0..n).map(|j| ((j % 13) as f32 - 6.0) * 0.01).collect();
            buffers::upload(ctx, &buf, &data);
            buf
        };
        ProductBench {
            product,
            dims: d,
            uniform: buffers::uniform(ctx, "tile bench dims", &d),
            lhs: filled("tile bench lhs", lhs_len),
            rhs: filled("tile bench rhs", rhs_len),
            bias: filled("tile bench bias", o),
            result: buffers::storage(ctx, "tile bench result", out_len),
        }
    }

    /// The product's dispatch with `tile`.
    pub fn dispatch(&self, ctx: &Context, kernels: &Kernels, tile: LinearTile) -> Result<Dispatch> {
        let (dims, lhs, rhs) =
            (Bind::whole(&self.uniform), Bind::whole(&self.lhs), Bind::whole(&self.rhs));
        let result = Bind::whole(&self.result);
        let (k, d) = (kernels, self.dims);
        match self.product {
            Product::Forward => {
                let b =
                    linear::LinearForward { dims, lhs, rhs, bias: Bind::whole(&self.bias), result };
                linear::linear_forward(k, ctx, b, d, tile)
            }
            Product::BackwardInput => {
                let b = linear::LinearBackwardInput { dims, lhs, rhs, result };
                linear::linear_backward_input(k, ctx, b, d, tile)
            }
            Product::BackwardWeight => {
                let b = linear::LinearBackwardWeight { dims, lhs, rhs, result };
                linear::linear_backward_weight(k, ctx, b, d, tile)
            }
        }
    }

    /// Seconds of one submission of `count` dispatches of `d`, waited for.
    pub fn time(&self, ctx: &Context, d: &Dispatch, count: usize) -> Result<f64> {
        let start = Instant::now();
        ctx.scoped("timing a linear tile", || {
            let mut enc = ctx.device.create_command_encoder(&Default::default());
            {
                let mut pass = enc.begin_compute_pass(&Default::default());
                let k = Kernels::record_one;
                for _ in 0..count {
                    k(&mut pass, d);
                }
            }
            ctx.queue.submit([enc.finish()]);
        })?;
        ctx.wait("timing a linear tile")?;
        Ok(start.elapsed().as_secs_f64())
    }

    /// Median seconds per dispatch of `tile`: one untimed run, then [`REPEATS`] timed
    /// submissions of as many dispatches as last about [`TARGET_SECONDS`].
    pub fn median_seconds(
        &self,
        ctx: &Context,
        kernels: &Kernels,
        tile: LinearTile,
    ) -> Result<f64> {
        let d = self.dispatch(ctx, kernels, tile)?;
        let first = self.time(ctx, &d, 1)?;
        let once = self.time(ctx, &d, 1)?.min(first).max(1e-6);
        let count = ((TARGET_SECONDS / once).round() as usize).clamp(1, 64);
        let mut times = (0..REPEATS)
            .map(|_| Ok(self.time(ctx, &d, count)? / count as f64))
            .collect::<Result<Vec<f64>>>()?;
        times.sort_by(f64::total_cmp);
        Ok(times[times.len() / 2])
    }
}

/// Every candidate that fits the adapter, timed on `product` of dims `d`, fastest first, as
/// (tile, median ms per dispatch).
pub fn time_candidates(
    ctx: &Context,
    kernels: &Kernels,
    product: Product,
    d: LinearDims,
) -> Result<Vec<(LinearTile, f64)>> {
    let bench = ProductBench::new(ctx, product, d);
    let mut timed = Vec::new();
    for &tile in LinearTile::CANDIDATES {
        if tile.check_limits(&ctx.info.name, &ctx.limits, ctx.subgroup_min_size()).is_err() {
            continue;
        }
        timed.push((tile, bench.median_seconds(ctx, kernels, tile)? * 1e3));
    }
    if timed.is_empty() {
        return Err(Error::Limit {
            adapter: ctx.info.name.clone(),
            limit: "max_compute_workgroup_storage_size (no linear tile fits)".into(),
            have: ctx.limits.max_compute_workgroup_storage_size as u64,
            need: LinearTile::SMALL.workgroup_bytes() as u64,
        });
    }
    timed.sort_by(|a, b| a.1.total_cmp(&b.1));
    Ok(timed)
}
