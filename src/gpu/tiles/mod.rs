//! Which tile each linear-layer product runs with on an adapter (`shaders/linear.wgsl`; the
//! candidates are [`LinearTile::CANDIDATES`]).
//!
//! With `linear_tile = "auto"` (the default), every product of the network that is large enough
//! to time ([`MIN_TUNED_FLOPS`]) is run once with each candidate that fits the adapter's limits,
//! and the fastest is kept ([`tune`]), once per adapter, driver, kernel source and shape: the
//! choice is stored in a checksummed cache file ([`cache`]) and read from there afterwards.
//! Smaller products take [`small_tile`]. A named tile (`[train] linear_tile`, `--linear-tile`)
//! is used for every product instead, after a check against the adapter's limits.
//!
//! Every tile gives the same bits (see `linear_tile`), so the choice changes speed only: a run
//! resumed on another tile, or tuned differently on a busy machine, trains identically.

pub mod cache;
pub mod tune;

use std::fmt;
use std::path::PathBuf;

use crate::backend::{KernelReport, ProductKernel};
use crate::error::Result;
use crate::gpu::context::Context;
use crate::gpu::kernels::linear::{LinearDims, Product};
use crate::gpu::kernels::linear_tile::LinearTile;
use crate::gpu::kernels::Kernels;
use crate::model::MlpSpec;

/// Products below this many floating-point operations are not timed: their time is mostly the
/// dispatch, and a network has several of them.
pub const MIN_TUNED_FLOPS: f64 = 16.0 * 1024.0 * 1024.0;

/// How the tiles are chosen: `[train] linear_tile`, `--linear-tile`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TileSetting {
    /// Timed per adapter and shape, kept in the tile cache.
    #[default]
    Auto,
    /// This tile for every product.
    Fixed(LinearTile),
}

impl TileSetting {
    /// `auto` or a tile's name (`64x64x16/8x8`); the error names `what` (the key or flag).
    pub fn parse(s: &str, what: &str) -> Result<TileSetting> {
        match s.trim() {
            "auto" => Ok(TileSetting::Auto),
            name => LinearTile::parse(name, what).map(TileSetting::Fixed),
        }
    }
}

impl fmt::Display for TileSetting {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            TileSetting::Auto => f.write_str("auto"),
            TileSetting::Fixed(t) => write!(f, "{t}"),
        }
    }
}

/// Where a product's tile came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// Timed in this process.
    Tuned,
    /// Read from the tile cache.
    Cached,
    /// Too small to time: [`small_tile`].
    Small,
    /// Named by the setting.
    Forced,
}

impl Source {
    pub fn name(self) -> &'static str {
        match self {
            Source::Tuned => "tuned",
            Source::Cached => "cached",
            Source::Small => "small",
            Source::Forced => "forced",
        }
    }
}

/// One product of a network and the tile it runs with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProductChoice {
    pub product: Product,
    pub dims: LinearDims,
    pub tile: LinearTile,
    pub source: Source,
    /// The chosen tile's median time (ms) when it was timed in this process.
    pub timed_ms: Option<f64>,
}

impl ProductChoice {
    /// `(m, n, k)` of C = A B.
    pub fn mnk(&self) -> (usize, usize, usize) {
        self.product.mnk(self.dims)
    }
}

/// The tiles of a network's products: one set per linear layer.
#[derive(Debug, Clone)]
pub struct TileChoice {
    pub setting: TileSetting,
    /// Per linear layer, indexed by [`Product`].
    pub layers: Vec<[ProductChoice; 3]>,
    /// The cache file read or written, if one was used.
    pub cache: Option<PathBuf>,
    /// A line for the user when the cache was damaged and rebuilt, or could not be written.
    pub note: Option<String>,
}

impl TileChoice {
    /// The tiles as [`crate::gpu::mlp::GpuMlp::new`] takes them.
    pub fn tiles(&self) -> Vec<[LinearTile; 3]> {
        self.layers.iter().map(|l| l.map(|c| c.tile)).collect()
    }

    /// Every distinct product shape once, in layer order, with its tile.
    pub fn distinct(&self) -> Vec<ProductChoice> {
        let mut out: Vec<ProductChoice> = Vec::new();
        for c in self.layers.iter().flatten() {
            if !out.iter().any(|o| o.product == c.product && o.mnk() == c.mnk()) {
                out.push(*c);
            }
        }
        out
    }

    /// One line per distinct product: `forward 128x1024 k=1024  64x64x16/8x8  (tuned, 12.3 ms)`.
    pub fn lines(&self) -> Vec<String> {
        self.distinct()
            .iter()
            .map(|c| {
                let (m, n, k) = c.mnk();
                let time = c.timed_ms.map(|t| format!(", {t:.3} ms")).unwrap_or_default();
                format!(
                    "{:<15} C {m}x{n}, k {k}: {} ({}{time})",
                    c.product.name(),
                    c.tile,
                    c.source.name()
                )
            })
            .collect()
    }

    /// The choice as backends report it ([`KernelReport`]).
    pub fn report(&self) -> KernelReport {
        let products = self
            .distinct()
            .iter()
            .map(|c| {
                let (m, n, k) = c.mnk();
                ProductKernel {
                    product: c.product.name().into(),
                    m,
                    n,
                    k,
                    tile: c.tile.to_string(),
                    source: c.source.name().into(),
                }
            })
            .collect();
        KernelReport {
            linear_tile: Some(self.setting.to_string()),
            tile_cache: self.cache.as_ref().map(|p| p.display().to_string()),
            products,
            notes: self.note.iter().cloned().collect(),
        }
    }

    /// A one-line summary: the setting and the distinct tiles in use.
    pub fn summary(&self) -> String {
        let mut tiles: Vec<String> = self.distinct().iter().map(|c| c.tile.to_string()).collect();
        tiles.sort();
        tiles.dedup();
        format!("linear tiles {} ({})", self.setting, tiles.join(", "))
    }
}

/// The tile of one product on `ctx`'s adapter: `store`'s if it has one, else the fastest
/// candidate, timed now and put into `store` (with its median ms per dispatch).
pub fn pick(
    ctx: &Context,
    kernels: &Kernels,
    store: &mut cache::TileCache,
    product: Product,
    dims: LinearDims,
) -> Result<(LinearTile, Source, Option<f64>)> {
    let key = cache::ShapeKey::new(product, dims);
    if let Some(tile) = store.get(&key) {
        return Ok((tile, Source::Cached, None));
    }
    let timed = tune::time_candidates(ctx, kernels, product, dims)?;
    let (tile, ms) = timed[0];
    store.put(key, tile, &timed);
    Ok((tile, Source::Tuned, Some(ms)))
}

/// Every product of `spec`'s linear layers at `rows` rows: per layer, its dims. The first
/// layer has no input gradient, but its shape is listed all the same (it is not dispatched).
pub fn network_dims(spec: &MlpSpec, rows: usize) -> Vec<LinearDims> {
    spec.param_layout().linears.iter().map(|l| LinearDims::new(rows, l.in_dim, l.out_dim)).collect()
}

/// The tiles of `spec`'s products at `rows` rows on `ctx`'s adapter, by `setting`: timed (or
/// read from the cache at [`cache::default_path`]) for `auto`, else the named tile checked
/// against the adapter's limits.
pub fn choose(
    ctx: &Context,
    kernels: &Kernels,
    spec: &MlpSpec,
    rows: usize,
    setting: TileSetting,
) -> Result<TileChoice> {
    choose_with_cache(ctx, kernels, spec, rows, setting, cache::default_path(), MIN_TUNED_FLOPS)
}

/// [`choose`] with the cache file at `cache_path` (`None`: nothing is cached), timing the
/// products of at least `min_flops` operations.
pub fn choose_with_cache(
    ctx: &Context,
    kernels: &Kernels,
    spec: &MlpSpec,
    rows: usize,
    setting: TileSetting,
    cache_path: Option<PathBuf>,
    min_flops: f64,
) -> Result<TileChoice> {
    let dims = network_dims(spec, rows);
    let fixed = |tile, source| -> Vec<[ProductChoice; 3]> {
        dims.iter()
            .map(|&d| {
                Product::ALL.map(|product| ProductChoice {
                    product,
                    dims: d,
                    tile,
                    source,
                    timed_ms: None,
                })
            })
            .collect()
    };
    match setting {
        TileSetting::Fixed(tile) => {
            tile.check_limits(&ctx.info.name, &ctx.limits, ctx.subgroup_min_size())?;
            Ok(TileChoice { setting, layers: fixed(tile, Source::Forced), cache: None, note: None })
        }
        TileSetting::Auto => {
            let mut layers = fixed(small_tile(ctx), Source::Small);
            let mut store = cache::TileCache::open(cache_path, ctx);
            // Layers of the same shape share one choice, timed once.
            let mut chosen: Vec<(cache::ShapeKey, LinearTile, Source, Option<f64>)> = Vec::new();
            for choice in layers.iter_mut().flatten() {
                if choice.product.flops(choice.dims) < min_flops {
                    continue;
                }
                let key = cache::ShapeKey::new(choice.product, choice.dims);
                if let Some(&(_, tile, source, ms)) = chosen.iter().find(|c| c.0 == key) {
                    (choice.tile, choice.source, choice.timed_ms) = (tile, source, ms);
                    continue;
                }
                (choice.tile, choice.source, choice.timed_ms) =
                    pick(ctx, kernels, &mut store, choice.product, choice.dims)?;
                chosen.push((key, choice.tile, choice.source, choice.timed_ms));
            }
            let note = store.save();
            let (cache, note) = (store.path(), note.or(store.note()));
            Ok(TileChoice { setting, layers, cache, note })
        }
    }
}

/// The tile of the products too small to time: [`LinearTile::SMALL_SUBGROUP`] on a software
/// adapter whose subgroups it fits, else [`LinearTile::SMALL`].
pub fn small_tile(ctx: &Context) -> LinearTile {
    let sg = LinearTile::SMALL_SUBGROUP;
    let fits = sg.check_limits(&ctx.info.name, &ctx.limits, ctx.subgroup_min_size()).is_ok();
    if ctx.is_software() && fits {
        sg
    } else {
        LinearTile::SMALL
    }
}
