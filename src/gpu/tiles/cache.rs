//! The tile cache: which tile won on which adapter for which product shape, in one JSON file
//! (`$MVLIFT_TILE_CACHE`, else `$XDG_CACHE_HOME/mvlift/linear-tiles.json`, else
//! `~/.cache/mvlift/linear-tiles.json`), so that each shape is timed once per adapter.
//!
//! An entry is keyed by the adapter (name, vendor and device ids, backend, driver and its
//! version) and the kernel (a hash of `linear.wgsl` and of the candidate list), and by the
//! product's shape; an entry of another adapter or kernel is kept but never used. The file holds
//! the SHA-256 of its entries: a file that fails it, or does not parse, is ignored, tuned again
//! and rewritten, with a line saying so. Writes are atomic and made under a lock beside the
//! file, merged with what another process wrote meanwhile; any write failure leaves the choice
//! in use for this process and says so in one line (nothing else depends on the file).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::files::atomic::write_atomically;
use crate::files::checksum::{sha256_hex, Framed};
use crate::files::lock::lock_waiting;
use crate::gpu::context::Context;
use crate::gpu::kernels::linear::{LinearDims, Product};
use crate::gpu::kernels::linear_tile::LinearTile;
use crate::gpu::shaders::Shader;

const FORMAT: u32 = 1;

/// The cache file's path: `$MVLIFT_TILE_CACHE`, else under `$XDG_CACHE_HOME` or `~/.cache`
/// (`None` when neither is set: nothing is cached).
pub fn default_path() -> Option<PathBuf> {
    let var = |name: &str| std::env::var_os(name).filter(|v| !v.is_empty()).map(PathBuf::from);
    if let Some(p) = var("MVLIFT_TILE_CACHE") {
        return Some(p);
    }
    let base = var("XDG_CACHE_HOME").or_else(|| var("HOME").map(|h| h.join(".cache")))?;
    Some(base.join("mvlift").join("linear-tiles.json"))
}

/// A product shape: what a cached tile was timed on.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct ShapeKey {
    pub product: String,
    pub m: usize,
    pub n: usize,
    pub k: usize,
    pub a_vec4: bool,
    pub b_vec4: bool,
}

impl ShapeKey {
    pub fn new(product: Product, d: LinearDims) -> ShapeKey {
        let (m, n, k) = product.mnk(d);
        let (a_vec4, b_vec4) = product.vec4_operands(d);
        ShapeKey { product: product.name().into(), m, n, k, a_vec4, b_vec4 }
    }
}

/// One cached choice, with the times it was chosen on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Entry {
    /// [`adapter_key`] of the adapter and kernel it was timed on.
    adapter: String,
    shape: ShapeKey,
    tile: String,
    /// Median ms per dispatch of every candidate timed.
    ms: BTreeMap<String, f64>,
}

#[derive(Serialize, Deserialize)]
struct File {
    format: u32,
    /// SHA-256 of the entries' JSON.
    sha256: String,
    entries: Vec<Entry>,
}

/// The adapter and kernel a choice holds for: the adapter's identity and driver (for a software
/// adapter, which runs on the CPU, the CPU's model too: a home folder moved to another machine
/// keeps the adapter's name), and a hash of the product kernels' sources and of the candidate
/// tiles.
pub fn adapter_key(ctx: &Context) -> String {
    let i = &ctx.info;
    let mut kernel = Framed::default();
    kernel.piece(Shader::LinearSubgroup.source().as_bytes());
    for t in LinearTile::CANDIDATES {
        kernel.piece(t.to_string().as_bytes());
    }
    let kernel = kernel.hex();
    let cpu = match ctx.is_software() {
        true => format!(" | cpu {}", cpu_model()),
        false => String::new(),
    };
    format!(
        "{} | {:04x}:{:04x} | {:?} | {} {}{cpu} | kernel {}",
        i.name,
        i.vendor,
        i.device,
        i.backend,
        i.driver,
        i.driver_info,
        &kernel[..16]
    )
}

/// The CPU's model name and thread count (`/proc/cpuinfo` on Linux; the architecture elsewhere).
fn cpu_model() -> String {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let model = std::fs::read_to_string("/proc/cpuinfo").ok().and_then(|info| {
        info.lines()
            .find(|l| l.starts_with("model name"))
            .and_then(|l| l.split_once(':'))
            .map(|(_, m)| m.trim().to_string())
    });
    format!("{}, {threads} threads", model.unwrap_or_else(|| std::env::consts::ARCH.to_string()))
}

/// The cache as read for one adapter, and the choices made since.
pub struct TileCache {
    path: Option<PathBuf>,
    adapter: String,
    entries: Vec<Entry>,
    added: Vec<Entry>,
    note: Option<String>,
}

impl TileCache {
    /// Reads the cache at `path` (missing: empty; damaged: empty, with a note) for `ctx`'s adapter.
    pub fn open(path: Option<PathBuf>, ctx: &Context) -> TileCache {
        let (entries, note) = match &path {
            Some(p) => match read(p) {
                Ok(entries) => (entries, None),
                Err(why) => (
                    Vec::new(),
                    Some(format!("the linear tile cache {} is damaged ({why}): timing the tiles again and rewriting it", p.display())),
                ),
            },
            None => (Vec::new(), None),
        };
        TileCache { path, adapter: adapter_key(ctx), entries, added: Vec::new(), note }
    }

    /// The cached tile of `shape` on this adapter, if it is still a candidate.
    pub fn get(&self, shape: &ShapeKey) -> Option<LinearTile> {
        let mut all = self.added.iter().chain(&self.entries);
        let e = all.find(|e| e.adapter == self.adapter && &e.shape == shape)?;
        LinearTile::CANDIDATES.iter().copied().find(|t| t.to_string() == e.tile)
    }

    /// Every cached choice of this adapter: (shape, tile name, the candidates' ms).
    pub fn choices(&self) -> Vec<(ShapeKey, String, BTreeMap<String, f64>)> {
        self.entries
            .iter()
            .chain(&self.added)
            .filter(|e| e.adapter == self.adapter)
            .map(|e| (e.shape.clone(), e.tile.clone(), e.ms.clone()))
            .collect()
    }

    /// Records the choice of `shape` and the times it was made on.
    pub fn put(&mut self, shape: ShapeKey, tile: LinearTile, timed: &[(LinearTile, f64)]) {
        let ms = timed.iter().map(|(t, ms)| (t.to_string(), *ms)).collect();
        self.added.push(Entry { adapter: self.adapter.clone(), shape, tile: tile.to_string(), ms });
    }

    /// Writes the new choices (merged with the file as it is now, under its lock); returns a
    /// line for the user when that failed. Nothing to write: nothing happens.
    pub fn save(&mut self) -> Option<String> {
        let path = self.path.clone()?;
        if self.added.is_empty() && self.note.is_none() {
            return None;
        }
        match write(&path, std::mem::take(&mut self.added)) {
            Ok(()) => None,
            Err(e) => Some(format!(
                "the linear tiles were chosen but could not be cached ({e}); they will be timed again next time"
            )),
        }
    }

    pub fn path(&self) -> Option<PathBuf> {
        self.path.clone()
    }

    /// The line about a damaged cache, if it was.
    pub fn note(&self) -> Option<String> {
        self.note.clone()
    }
}

fn entries_hash(entries: &[Entry]) -> String {
    sha256_hex(serde_json::to_string(entries).expect("entries serialise").as_bytes())
}

/// The entries of the file at `path` (none if it does not exist); `Err` says why it is unusable.
fn read(path: &Path) -> std::result::Result<Vec<Entry>, String> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(e.to_string()),
    };
    let file: File = serde_json::from_str(&text).map_err(|e| format!("not a tile cache: {e}"))?;
    if file.format != FORMAT {
        return Err(format!("format {}, this mvlift writes {FORMAT}", file.format));
    }
    if entries_hash(&file.entries) != file.sha256 {
        return Err("its checksum does not match its entries".into());
    }
    Ok(file.entries)
}

/// Adds `added` to the file at `path` (replacing entries of the same adapter and shape), under
/// the lock beside it, atomically.
fn write(path: &Path, added: Vec<Entry>) -> Result<()> {
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let lock_path = path.with_extension("lock");
    let _lock = lock_waiting(&lock_path, |_| {})?;
    let mut entries = read(path).unwrap_or_default();
    entries.retain(|e| !added.iter().any(|a| a.adapter == e.adapter && a.shape == e.shape));
    entries.extend(added);
    entries.sort_by(|a, b| (&a.adapter, &a.shape).cmp(&(&b.adapter, &b.shape)));
    let file = File { format: FORMAT, sha256: entries_hash(&entries), entries };
    let text = serde_json::to_string_pretty(&file).expect("the cache serialises");
    write_atomically(path, |w| w.write_all(text.as_bytes()).map_err(|e| Error::io(path, e)))
}
