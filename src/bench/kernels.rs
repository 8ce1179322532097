//! Time per kernel family on the GPU, GFLOP/s of the linear-layer kernels against the CPU GEMM on
//! the same shapes, and the device memory the network holds.
//!
//! Each family (all its dispatches of one training step: forward, backward, Adam) is recorded
//! alone into one encoder and submitted, on the data the last full step left in the buffers.
//! Where the adapter offers `TIMESTAMP_QUERY` and `TIMESTAMP_QUERY_INSIDE_ENCODERS`, the time is
//! the difference of two GPU timestamps written around the family; otherwise it is the wall-clock
//! time from submission to completion (which includes the submission overhead).

use std::time::Instant;

use serde::Serialize;

use crate::bench::timing::{time_samples, Budget, Timing};
use crate::cpu::linear::{linear_backward_input, linear_backward_params, linear_forward};
use crate::error::{Error, Result};
use crate::gpu::context::Context;
use crate::gpu::kernels::linear::{LinearDims, Product};
use crate::gpu::kernels::KernelFamily;
use crate::gpu::tiles::cache::{self, TileCache};
use crate::gpu::tiles::tune::ProductBench;
use crate::gpu::tiles::{self, TileSetting};
use crate::gpu::GpuBackend;
use crate::model::MlpSpec;

/// How family times were taken.
pub const TIMESTAMPS: &str = "gpu-timestamp-queries";
pub const TIMED_SUBMISSIONS: &str = "timed-submissions";

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FamilyTime {
    /// linear_forward, linear_backward, geometry_and_losses, batch_norm_relu_dropout, residual, adam
    pub family: String,
    /// Dispatches of the family in one step.
    pub dispatches: usize,
    pub timing: Timing,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FamilyReport {
    /// [`TIMESTAMPS`] or [`TIMED_SUBMISSIONS`].
    pub method: String,
    pub families: Vec<FamilyTime>,
    /// Sum of the family medians (ms): compare with the whole step's median.
    pub sum_of_medians_ms: f64,
}

/// A query set of two timestamps and the buffers to read them back.
struct Stamps {
    set: wgpu::QuerySet,
    resolve: wgpu::Buffer,
    readback: wgpu::Buffer,
    period_ns: f64,
}

impl Stamps {
    fn new(ctx: &Context) -> Option<Stamps> {
        // llvmpipe's timestamps do not follow its compute work: on lavapipe they gave Adam
        // 0.03 ms where timed submissions give 30 ms (paper size), so CPU adapters are timed
        // by the wall clock.
        if ctx.info.device_type == wgpu::DeviceType::Cpu {
            return None;
        }
        let need =
            wgpu::Features::TIMESTAMP_QUERY | wgpu::Features::TIMESTAMP_QUERY_INSIDE_ENCODERS;
        if !ctx.device.features().contains(need) {
            return None;
        }
        let buf = |label, usage| {
            ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: 16,
                usage,
                mapped_at_creation: false,
            })
        };
        Some(Stamps {
            set: ctx.device.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("bench"),
                ty: wgpu::QueryType::Timestamp,
                count: 2,
            }),
            resolve: buf(
                "bench resolve",
                wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
            ),
            readback: buf(
                "bench readback",
                wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            ),
            period_ns: ctx.queue.get_timestamp_period() as f64,
        })
    }

    /// Milliseconds between the two timestamps of the last submission (waits for it).
    fn read_ms(&self, ctx: &Context) -> Result<f64> {
        let during = "reading benchmark timestamps";
        let slice = self.readback.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        ctx.wait(during)?;
        rx.recv()
            .map_err(|_| Error::Gpu {
                during: during.into(),
                msg: "map callback never ran".into(),
            })?
            .map_err(|e| Error::Gpu { during: during.into(), msg: e.to_string() })?;
        let ticks: [u64; 2] = {
            let view = slice
                .get_mapped_range()
                .map_err(|e| Error::Gpu { during: during.into(), msg: e.to_string() })?;
            let t: &[u64] = bytemuck::cast_slice(&view);
            [t[0], t[1]]
        };
        self.readback.unmap();
        Ok(ticks[1].saturating_sub(ticks[0]) as f64 * self.period_ns * 1e-6)
    }
}

/// Times every family of the last training step of `gpu` (so the buffers hold real data).
pub fn time_families(gpu: &GpuBackend, budget: &Budget) -> Result<FamilyReport> {
    let ctx = gpu.context();
    let stamps = Stamps::new(ctx);
    let step = gpu.step_dispatches()?;
    let mut families = Vec::new();
    for family in KernelFamily::ALL {
        let name = family.name();
        let mine: Vec<_> =
            step.iter().copied().filter(|d| d.kernel().family() == *family).collect();
        let once = || -> Result<f64> {
            let t = Instant::now();
            ctx.scoped(&format!("benchmarking {name}"), || -> Result<()> {
                let mut enc = ctx
                    .device
                    .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some(name) });
                if let Some(s) = &stamps {
                    enc.write_timestamp(&s.set, 0);
                }
                {
                    let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                        label: Some(name),
                        timestamp_writes: None,
                    });
                    gpu.kernels().record(&mut pass, mine.iter().copied());
                }
                if let Some(s) = &stamps {
                    enc.write_timestamp(&s.set, 1);
                    enc.resolve_query_set(&s.set, 0..2, &s.resolve, 0);
                    enc.copy_buffer_to_buffer(&s.resolve, 0, &s.readback, 0, 16);
                }
                ctx.queue.submit([enc.finish()]);
                Ok(())
            })??;
            match &stamps {
                Some(s) => s.read_ms(ctx),
                None => {
                    ctx.wait(name)?;
                    Ok(t.elapsed().as_secs_f64() * 1e3)
                }
            }
        };
        let start = Instant::now();
        for _ in 0..budget.warmup {
            once()?;
        }
        // Families are short: the step's budget is shared among them.
        let per_family =
            Budget { max_seconds: budget.max_seconds / KernelFamily::ALL.len() as f64, ..*budget };
        let timing = time_samples(&per_family, start, once)?;
        families.push(FamilyTime { family: name.into(), dispatches: mine.len(), timing });
    }
    let sum = families.iter().map(|f| f.timing.median_ms).sum();
    Ok(FamilyReport {
        method: if stamps.is_some() { TIMESTAMPS } else { TIMED_SUBMISSIONS }.into(),
        families,
        sum_of_medians_ms: sum,
    })
}

/// The matrix-product work of the six linear layers of one training step, in FLOPs (2 per
/// multiply-add): forward `Y = X W^T`, backward `dW = dY^T X` and `dX = dY W` (not for the first
/// layer, whose input needs no gradient). Bias additions and sums are not counted.
pub fn linear_flops(spec: &MlpSpec, rows: usize) -> (f64, f64) {
    let pl = spec.param_layout();
    let mut fwd = 0.0;
    let mut bwd = 0.0;
    for (l, lin) in pl.linears.iter().enumerate() {
        let mac = 2.0 * rows as f64 * lin.in_dim as f64 * lin.out_dim as f64;
        fwd += mac;
        bwd += if l == 0 { mac } else { 2.0 * mac };
    }
    (fwd, bwd)
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GemmSide {
    pub forward_ms: f64,
    pub backward_ms: f64,
    pub forward_gflops: f64,
    pub backward_gflops: f64,
    /// Forward and backward together: all FLOPs over the sum of both medians.
    pub total_gflops: f64,
}

impl GemmSide {
    fn new(fwd_flops: f64, bwd_flops: f64, forward_ms: f64, backward_ms: f64) -> GemmSide {
        let g = |flops: f64, ms: f64| flops / (ms * 1e6);
        GemmSide {
            forward_ms,
            backward_ms,
            forward_gflops: g(fwd_flops, forward_ms),
            backward_gflops: g(bwd_flops, backward_ms),
            total_gflops: g(fwd_flops + bwd_flops, forward_ms + backward_ms),
        }
    }
}

/// One large square product C (n, n) = A (n, n) B (n, n) through the GPU's forward kernel, with
/// the tile the setting gives it (timed, or cached, for this shape under `auto`): the kernel's
/// rate where it has the most work to hide its costs behind, which the network's products are
/// measured against.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SquareReport {
    pub n: usize,
    pub tile: String,
    /// `tuned`, `cached` or `forced`.
    pub source: String,
    pub ms: f64,
    pub gflops: f64,
}

/// The side of the square product on an adapter: 1024 on a CPU adapter (2 GFLOP, about a second
/// there), 4096 on a GPU (137 GFLOP, milliseconds).
pub fn square_side(ctx: &Context) -> usize {
    if ctx.is_software() {
        1024
    } else {
        4096
    }
}

/// Times the square product of side `n` with `setting`'s tile (`auto`: the tile cache's, timed
/// now if it has none).
pub fn square_product(
    gpu: &GpuBackend,
    setting: TileSetting,
    n: usize,
    budget: &Budget,
) -> Result<SquareReport> {
    let (ctx, kernels) = (gpu.context(), gpu.kernels());
    let d = LinearDims::new(n, n, n);
    let (tile, source) = match setting {
        TileSetting::Fixed(t) => (t, "forced"),
        TileSetting::Auto => {
            let mut store = TileCache::open(cache::default_path(), ctx);
            let (tile, source, _) = tiles::pick(ctx, kernels, &mut store, Product::Forward, d)?;
            store.save();
            (tile, source.name())
        }
    };
    let bench = ProductBench::new(ctx, Product::Forward, d);
    let dispatch = bench.dispatch(ctx, kernels, tile)?;
    let mut once = || -> Result<f64> { Ok(bench.time(ctx, &dispatch, 1)? * 1e3) };
    let start = Instant::now();
    for _ in 0..budget.warmup.max(1) {
        once()?;
    }
    let timing = time_samples(budget, start, &mut once)?;
    Ok(SquareReport {
        n,
        tile: tile.to_string(),
        source: source.into(),
        ms: timing.median_ms,
        gflops: Product::Forward.flops(d) / (timing.median_ms * 1e6),
    })
}

/// GFLOP/s of the six layers' products of one step, GPU kernels against the CPU GEMM.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LinearReport {
    /// `[rows, in, out]` of each linear layer.
    pub shapes: Vec<[usize; 3]>,
    pub forward_gflop: f64,
    pub backward_gflop: f64,
    /// `matrixmultiply::sgemm` through `cpu::linear`, single process, its own threading.
    pub cpu: GemmSide,
    /// The GPU linear-layer kernels (from the family times); absent on the CPU backend.
    pub gpu: Option<GemmSide>,
    /// gpu.total_gflops / cpu.total_gflops.
    pub gpu_over_cpu: Option<f64>,
    /// The GPU kernel on one large square product; absent on the CPU backend.
    pub gpu_square: Option<SquareReport>,
    /// gpu.total_gflops / gpu_square.gflops: how close the network's products come to the
    /// kernel's own rate.
    pub network_over_square: Option<f64>,
}

/// Times the CPU GEMM on the linear layers of `spec` at `rows` and combines it with the GPU's
/// linear families (when given) into GFLOP/s.
pub fn linear_report(
    spec: &MlpSpec,
    rows: usize,
    gpu_families: Option<&FamilyReport>,
    gpu_square: Option<SquareReport>,
    budget: &Budget,
) -> Result<LinearReport> {
    let pl = spec.param_layout();
    let shapes: Vec<[usize; 3]> = pl.linears.iter().map(|l| [rows, l.in_dim, l.out_dim]).collect();
    // Deterministic non-trivial data; values do not change GEMM speed.
    let fill = |n: usize, k: f32| (0..n).map(|i| (i as f32 * k).sin()).collect::<Vec<f32>>();
    struct Layer {
        x: Vec<f32>,         // (rows, in)
        w: Vec<f32>,         // (out, in)
        b: Option<Vec<f32>>, // (out)
        y: Vec<f32>,         // (rows, out), also dy
        dx: Vec<f32>,        // (rows, in)
        dw: Vec<f32>,        // (out, in)
        db: Vec<f32>,        // (out)
    }
    let mut layers: Vec<Layer> = pl
        .linears
        .iter()
        .map(|l| Layer {
            x: fill(rows * l.in_dim, 0.37),
            w: fill(l.out_dim * l.in_dim, 0.11),
            b: l.bias.map(|_| fill(l.out_dim, 0.5)),
            y: fill(rows * l.out_dim, 0.23),
            dx: vec![0.0; rows * l.in_dim],
            dw: vec![0.0; l.out_dim * l.in_dim],
            db: vec![0.0; l.out_dim],
        })
        .collect();
    let dims: Vec<(usize, usize)> = pl.linears.iter().map(|l| (l.in_dim, l.out_dim)).collect();
    let mut forward = || {
        for (ly, &(i, o)) in layers.iter_mut().zip(&dims) {
            linear_forward(&ly.x, &ly.w, ly.b.as_deref(), rows, i, o, &mut ly.y);
        }
        Ok(())
    };
    let fwd = crate::bench::timing::time_runs(budget, &mut forward)?;
    let mut backward = || {
        for (l, (ly, &(i, o))) in layers.iter_mut().zip(&dims).enumerate() {
            let db = ly.b.is_some().then_some(&mut ly.db[..]);
            linear_backward_params(&ly.y, &ly.x, rows, i, o, &mut ly.dw, db);
            if l > 0 {
                linear_backward_input(&ly.y, &ly.w, rows, i, o, &mut ly.dx);
            }
        }
        Ok(())
    };
    let bwd = crate::bench::timing::time_runs(budget, &mut backward)?;
    let (ff, bf) = linear_flops(spec, rows);
    let cpu = GemmSide::new(ff, bf, fwd.median_ms, bwd.median_ms);
    let gpu = gpu_families.and_then(|r| {
        let ms =
            |name: &str| r.families.iter().find(|f| f.family == name).map(|f| f.timing.median_ms);
        Some(GemmSide::new(
            ff,
            bf,
            ms(KernelFamily::LinearForward.name())?,
            ms(KernelFamily::LinearBackward.name())?,
        ))
    });
    let gpu_over_cpu = gpu.as_ref().map(|g| g.total_gflops / cpu.total_gflops);
    let network_over_square = match (&gpu, &gpu_square) {
        (Some(g), Some(sq)) => Some(g.total_gflops / sq.gflops),
        _ => None,
    };
    Ok(LinearReport {
        shapes,
        forward_gflop: ff * 1e-9,
        backward_gflop: bf * 1e-9,
        cpu,
        gpu,
        gpu_over_cpu,
        gpu_square,
        network_over_square,
    })
}

/// Device memory of the GPU backend, bytes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MemoryReport {
    pub parameters_bytes: u64,
    pub gradients_bytes: u64,
    /// Adam's first and second moments.
    pub optimiser_bytes: u64,
    /// Activations and activation gradients of the network, sized for the batch.
    pub activations_bytes: u64,
    /// Batch-norm running statistics.
    pub bn_state_bytes: u64,
    /// The batch's inputs to the losses and the geometry's intermediate buffers.
    pub loss_bytes: u64,
    pub total_bytes: u64,
}

pub fn memory_report(gpu: &GpuBackend) -> MemoryReport {
    let (m, loss_bytes) = gpu.memory();
    MemoryReport {
        parameters_bytes: m.parameters,
        gradients_bytes: m.gradients,
        optimiser_bytes: m.optimiser,
        activations_bytes: m.activations,
        bn_state_bytes: m.bn_state,
        loss_bytes,
        total_bytes: m.parameters
            + m.gradients
            + m.optimiser
            + m.activations
            + m.bn_state
            + loss_bytes,
    }
}
