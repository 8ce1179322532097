//! Which [`Backend`] runs a training, an evaluation or a prediction: `train.backend` (`auto`,
//! `gpu`, `cpu`), the adapter filter and the thread count, turned into a built backend and one
//! line for the user saying which and why. Beside the `Backend` trait so that `train` and
//! `predict` both use it without importing each other; the options the commands share
//! ([`BackendArgs`]) are here too; wgpu types stay behind `gpu::Context`.

use std::sync::Arc;

use crate::backend::Backend;
use crate::config::{BackendKind, TrainConfig};
use crate::cpu::CpuBackend;
use crate::error::Result;
pub use crate::gpu::tiles::TileSetting;
use crate::gpu::{Context, GpuBackend};
use crate::model::MlpSpec;
use crate::threads;

/// The backend options every command that runs the network shares (`train`, `compare`, `eval`,
/// `predict`), declared once and `#[command(flatten)]`ed into each; the library's requests
/// (`EvalRequest`, `PredictOptions`, `Lifter`) hold them too.
#[derive(clap::Args, Debug, Clone, Default, PartialEq)]
pub struct BackendArgs {
    /// Backend (default: the config's or checkpoint's train.backend): auto = a hardware GPU, else
    /// the CPU backend; gpu = any GPU adapter, a software one (lavapipe) included; cpu.
    #[arg(long, value_enum)]
    pub backend: Option<BackendKind>,
    /// Use the GPU adapter whose name contains this.
    #[arg(long)]
    pub adapter: Option<String>,
    /// Threads of the CPU backend and of the data work, 0 = every core (default: the config's
    /// train.threads). Results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// The GPU's linear-layer tile: auto (timed once per adapter, cached) or a tile's name, e.g.
    /// 64x128x16/4x8 (default: the config's train.linear_tile). Results do not depend on it.
    #[arg(long)]
    pub linear_tile: Option<String>,
}

impl BackendArgs {
    /// Only the backend `kind`, the rest as the config or checkpoint says.
    pub fn on(kind: BackendKind) -> Self {
        BackendArgs { backend: Some(kind), ..Default::default() }
    }

    /// Puts the options that were given into `train`.
    pub fn apply(&self, train: &mut TrainConfig) {
        if let Some(b) = self.backend {
            train.backend = b;
        }
        if let Some(a) = &self.adapter {
            train.adapter = Some(a.clone());
        }
        if let Some(t) = self.threads {
            train.threads = t;
        }
        if let Some(t) = &self.linear_tile {
            train.linear_tile = t.clone();
        }
    }

    /// The tile setting given by `--linear-tile`, else `fallback` (a config's or checkpoint's).
    pub fn tiles(&self, fallback: &str) -> Result<TileSetting> {
        match &self.linear_tile {
            Some(t) => TileSetting::parse(t, "--linear-tile"),
            None => TileSetting::parse(fallback, "train.linear_tile"),
        }
    }
}

/// Whether `auto` runs on the adapter of `ctx`: a hardware one, not a software renderer.
pub fn auto_uses(ctx: &Context) -> bool {
    !ctx.is_software()
}

/// The backend `kind` asks for, for batches of up to `max_rows` samples, parameters from `seed`;
/// the CPU backend on `threads` threads (0: every core), the GPU's linear products with `tiles`. The second value is a line for the user:
/// with `auto`, which backend was chosen and why; with `gpu`, why it fell back to the CPU or that
/// the adapter is a software renderer; `None` with `cpu`.
///
/// `auto` takes a hardware GPU when there is one, else the CPU backend: a software adapter
/// (lavapipe) runs the same step several times slower on the same cores (BENCHMARKS.md), so it
/// is used only when asked for by `gpu`.
pub fn make_backend(
    kind: BackendKind,
    adapter: Option<&str>,
    threads: usize,
    tiles: TileSetting,
    spec: &MlpSpec,
    max_rows: usize,
    seed: u64,
) -> Result<(Box<dyn Backend>, Option<String>)> {
    let cpu = || -> Result<Box<dyn Backend>> {
        Ok(Box::new(CpuBackend::with_threads(spec, max_rows, seed, threads)?))
    };
    let on_threads = match threads::resolve(threads) {
        1 => "cpu on 1 thread".to_string(),
        n => format!("cpu on {n} threads"),
    };
    match kind {
        BackendKind::Cpu => Ok((cpu()?, None)),
        BackendKind::Auto => match Context::new(adapter) {
            Ok(ctx) if auto_uses(&ctx) => {
                let gpu = GpuBackend::with_tiles(Arc::new(ctx), spec, max_rows, seed, tiles)?;
                let note = format!(
                    "backend auto: gpu, on the hardware adapter {}",
                    gpu.context().describe()
                );
                Ok((Box::new(gpu), Some(note)))
            }
            Ok(ctx) => {
                let note = format!(
                    "backend auto: {on_threads}, since the only GPU adapter, `{}`, is a software renderer (`--backend gpu` uses it anyway)",
                    ctx.info.name
                );
                Ok((cpu()?, Some(note)))
            }
            Err(e) => Ok((
                cpu()?,
                Some(format!(
                    "backend auto: {on_threads}, since there is no usable GPU adapter ({e})"
                )),
            )),
        },
        BackendKind::Gpu => match Context::new(adapter) {
            Ok(ctx) => {
                let software = ctx.is_software();
                let ctx = Arc::new(ctx);
                let gpu = GpuBackend::with_tiles(ctx.clone(), spec, max_rows, seed, tiles)?;
                let note = software.then(|| {
                    format!("the GPU adapter `{}` is a software renderer: on this machine `--backend cpu` (or auto) is usually much faster", ctx.info.name)
                });
                Ok((Box::new(gpu), note))
            }
            Err(e) => Ok((
                cpu()?,
                Some(format!(
                    "no usable GPU adapter ({e}); training on the CPU backend ({on_threads})"
                )),
            )),
        },
    }
}
