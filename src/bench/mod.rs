//! The benchmark behind `mvlift bench` and `cargo bench`: training steps per second (weak and
//! strong), time per kernel family, GFLOP/s of the GPU linear kernels against the CPU GEMM on the
//! same shapes, the CPU GEMM's ceiling (one large product, [`ceiling`]), and the GPU memory of
//! parameters, optimiser state and activations, at the paper's size and at a config's size. Every
//! number is a median over timed runs after warm-up, and every comparison (GPU against CPU, the
//! products against the ceiling) comes from the same run of the same process.

pub mod ceiling;
pub mod kernels;
pub mod step;
pub mod timing;

use std::sync::Arc;

use serde::Serialize;

use crate::backend::{Backend, KernelReport};
use crate::check::random_batch::RandomBatch;
use crate::config::{BackendKind, Config};
use crate::cpu::CpuBackend;
use crate::error::Result;
use crate::gpu::backend::STEPS_PER_SUBMISSION;
use crate::gpu::tiles::TileSetting;
use crate::gpu::{Context, GpuBackend};
use crate::loss_config::Supervision;
use crate::model::MlpSpec;

pub use ceiling::{CpuCeiling, CEILING_SIZE};
pub use kernels::{FamilyReport, LinearReport, MemoryReport};
pub use step::StepReport;
pub use timing::{Budget, Timing};

/// The quick config, the default second size.
pub const QUICK_CONFIG: &str = include_str!("../../configs/quick.toml");

/// One network and batch size to benchmark.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BenchSize {
    /// `paper`, `quick`, or the config file's name.
    pub name: String,
    pub spec: MlpSpec,
    pub frames: usize,
    pub views: usize,
}

impl BenchSize {
    /// The paper's size: width 1024, 2 blocks, 18 joints (COCO-18), 2D input alone, 8 frames x
    /// 16 views per batch, dropout 0.5.
    pub fn paper() -> BenchSize {
        BenchSize {
            name: "paper".into(),
            spec: MlpSpec {
                joints: 18,
                visibility_input: false,
                hidden: 1024,
                blocks: 2,
                dropout: 0.5,
                window: 1,
            },
            frames: 8,
            views: 16,
        }
    }

    /// The network and batch of a config.
    pub fn from_config(name: &str, cfg: &Config) -> BenchSize {
        BenchSize {
            name: name.into(),
            spec: MlpSpec {
                joints: cfg.data.skeleton.joints(),
                visibility_input: cfg.model.visibility_input,
                hidden: cfg.model.hidden,
                blocks: cfg.model.blocks,
                dropout: cfg.model.dropout as f32,
                // batch.rs builds single-frame inputs: a window widens only the first layer
                window: 1,
            },
            frames: cfg.data.frames_per_batch,
            views: cfg.data.views_per_frame,
        }
    }

    /// The size of `configs/quick.toml` as compiled in.
    pub fn quick() -> BenchSize {
        let cfg =
            Config::from_toml_str(QUICK_CONFIG).expect("configs/quick.toml is valid (tested)");
        BenchSize::from_config("quick", &cfg)
    }

    pub fn rows(&self) -> usize {
        self.frames * self.views
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct BenchOptions {
    pub sizes: Vec<BenchSize>,
    pub backend: BackendKind,
    /// Adapter name filter for the GPU backend (`None`: `MVLIFT_ADAPTER` or the most capable).
    pub adapter: Option<String>,
    /// Also time the weak and strong steps on the CPU backend when the backend is the GPU, for the
    /// GPU / CPU ratio of the same run.
    pub cpu_baseline: bool,
    /// Threads of the CPU backend's steps and GEMMs (0: every core).
    pub threads: usize,
    /// The GPU's linear tiles (`--linear-tile`).
    pub linear_tile: TileSetting,
    /// Side of the square product the GPU kernel is also timed on (`None`: by adapter,
    /// [`kernels::square_side`]).
    pub square: Option<usize>,
    /// The side of the square product that measures the CPU GEMM's ceiling ([`CEILING_SIZE`];
    /// the tests' tiny benchmark a small one).
    pub ceiling_size: usize,
    pub budget: Budget,
    /// The command line, recorded in the report.
    pub command: String,
}

/// The machine a report was measured on.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Machine {
    pub os: String,
    pub cpu: String,
    pub cpu_threads: usize,
    /// The GPU adapter (name, backend, type, driver), when the GPU backend ran.
    pub adapter: Option<String>,
}

/// Everything measured at one size.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SizeReport {
    pub size: BenchSize,
    pub samples_per_batch: usize,
    pub weak_step: StepReport,
    pub strong_step: StepReport,
    /// The CPU backend's steps when the chosen backend is the GPU and the baseline was asked for.
    pub cpu_weak_step: Option<StepReport>,
    pub cpu_strong_step: Option<StepReport>,
    /// weak_step.samples_per_s / cpu_weak_step.samples_per_s.
    pub weak_gpu_over_cpu: Option<f64>,
    pub strong_gpu_over_cpu: Option<f64>,
    /// GPU only: the weak step when `gpu::backend::STEPS_PER_SUBMISSION` steps are recorded
    /// into one submission, as training runs them (the steps above are one per submission).
    pub weak_step_batched: Option<StepReport>,
    /// 1 - weak_step_batched / weak_step (median ms per step): what submitting several steps
    /// together saves.
    pub batched_saving: Option<f64>,
    /// GPU only: the linear tiles each product ran with.
    pub kernels: Option<KernelReport>,
    /// GPU only.
    pub kernel_families: Option<FamilyReport>,
    pub linear: LinearReport,
    /// One large product through the CPU GEMM, on the same threads, right after `linear`.
    pub cpu_ceiling: CpuCeiling,
    /// GPU only.
    pub memory: Option<MemoryReport>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BenchReport {
    pub mvlift_version: String,
    pub unix_time: u64,
    pub command: String,
    pub backend: String,
    /// The CPU backend's threads (`--threads`, resolved).
    pub threads: usize,
    pub machine: Machine,
    pub budget: Budget,
    pub sizes: Vec<SizeReport>,
}

fn cpu_name() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|v| v.trim().to_string())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_string())
}

/// Runs the whole benchmark, every CPU product on `opts.threads` threads.
pub fn run(opts: &BenchOptions) -> Result<BenchReport> {
    crate::threads::install(opts.threads, || run_here(opts))?
}

fn run_here(opts: &BenchOptions) -> Result<BenchReport> {
    let ctx = match opts.backend {
        BackendKind::Gpu => Some(Arc::new(Context::new(opts.adapter.as_deref())?)),
        BackendKind::Auto => Context::new(opts.adapter.as_deref())
            .ok()
            .filter(crate::backend_select::auto_uses)
            .map(Arc::new),
        BackendKind::Cpu => None,
    };
    let machine = Machine {
        os: format!("{} {}", std::env::consts::OS, std::env::consts::ARCH),
        cpu: cpu_name(),
        cpu_threads: std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
        adapter: ctx.as_ref().map(|c| c.describe()),
    };
    let mut sizes = Vec::new();
    for size in &opts.sizes {
        sizes.push(run_size(size, ctx.as_ref(), opts)?);
    }
    Ok(BenchReport {
        mvlift_version: env!("CARGO_PKG_VERSION").into(),
        unix_time: std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0),
        command: opts.command.clone(),
        backend: if ctx.is_some() { "gpu" } else { "cpu" }.into(),
        threads: crate::threads::resolve(opts.threads),
        machine,
        budget: opts.budget,
        sizes,
    })
}

fn cpu_steps(
    size: &BenchSize,
    batch: &crate::data::batching::batch::Batch,
    mu: &[f32],
    sigma: &[f32],
    opts: &BenchOptions,
) -> Result<(StepReport, StepReport)> {
    let budget = &opts.budget;
    let mut cpu = CpuBackend::with_threads(&size.spec, size.rows(), 1, opts.threads)?;
    cpu.set_output_stats(mu, sigma)?;
    let none = |_: &CpuBackend| Ok(());
    let weak = step::time_step(&mut cpu, &none, batch, Supervision::Weak, budget)?;
    let strong = step::time_step(&mut cpu, &none, batch, Supervision::Strong, budget)?;
    Ok((weak, strong))
}

fn run_size(
    size: &BenchSize,
    ctx: Option<&Arc<Context>>,
    opts: &BenchOptions,
) -> Result<SizeReport> {
    size.spec.validate()?;
    let (batch, mu, sigma) = RandomBatch::step_inputs(
        7,
        size.frames,
        size.views,
        size.spec.joints,
        size.spec.visibility_input,
    )?;
    let rows = size.rows();
    let budget = &opts.budget;
    let Some(ctx) = ctx else {
        let (weak, strong) = cpu_steps(size, &batch, &mu, &sigma, opts)?;
        let linear = kernels::linear_report(&size.spec, rows, None, None, budget)?;
        let cpu_ceiling = ceiling::cpu_ceiling(opts.ceiling_size, linear.cpu.total_gflops, budget)?;
        return Ok(SizeReport {
            size: size.clone(),
            samples_per_batch: rows,
            weak_step: weak,
            strong_step: strong,
            cpu_weak_step: None,
            cpu_strong_step: None,
            weak_gpu_over_cpu: None,
            strong_gpu_over_cpu: None,
            weak_step_batched: None,
            batched_saving: None,
            kernels: None,
            kernel_families: None,
            linear,
            cpu_ceiling,
            memory: None,
        });
    };
    let mut gpu = GpuBackend::with_tiles(ctx.clone(), &size.spec, rows, 1, opts.linear_tile)?;
    gpu.set_output_stats(&mu, &sigma)?;
    let sync = |b: &GpuBackend| {
        b.flush()?;
        b.context().wait("benchmark step")
    };
    // Several steps to a submission, as training runs them, then one step per submission (the
    // steps below, and the family times, replay single steps).
    let k = STEPS_PER_SUBMISSION;
    let weak_batched = step::time_steps(&mut gpu, &sync, &batch, Supervision::Weak, budget, k)?;
    gpu.set_steps_per_submission(1)?;
    let strong = step::time_step(&mut gpu, &sync, &batch, Supervision::Strong, budget)?;
    // The weak step last: the family timings below replay the weak step's kernels on its data.
    let weak = step::time_step(&mut gpu, &sync, &batch, Supervision::Weak, budget)?;
    let families = kernels::time_families(&gpu, budget)?;
    let memory = kernels::memory_report(&gpu);
    let side = opts.square.unwrap_or_else(|| kernels::square_side(ctx));
    let square = kernels::square_product(&gpu, opts.linear_tile, side, budget)?;
    let tiles = gpu.kernel_report();
    drop(gpu);
    let linear = kernels::linear_report(&size.spec, rows, Some(&families), Some(square), budget)?;
    let cpu_ceiling = ceiling::cpu_ceiling(opts.ceiling_size, linear.cpu.total_gflops, budget)?;
    let (cpu_weak, cpu_strong) = if opts.cpu_baseline {
        let (w, s) = cpu_steps(size, &batch, &mu, &sigma, opts)?;
        (Some(w), Some(s))
    } else {
        (None, None)
    };
    let saving = 1.0 - weak_batched.timing.median_ms / weak.timing.median_ms;
    let ratio = |g: &StepReport, c: &Option<StepReport>| {
        c.as_ref().map(|c| g.samples_per_s / c.samples_per_s)
    };
    Ok(SizeReport {
        size: size.clone(),
        samples_per_batch: rows,
        weak_gpu_over_cpu: ratio(&weak, &cpu_weak),
        strong_gpu_over_cpu: ratio(&strong, &cpu_strong),
        weak_step: weak,
        strong_step: strong,
        cpu_weak_step: cpu_weak,
        cpu_strong_step: cpu_strong,
        batched_saving: Some(saving),
        weak_step_batched: Some(weak_batched),
        kernels: Some(tiles),
        kernel_families: Some(families),
        linear,
        cpu_ceiling,
        memory: Some(memory),
    })
}

/// A human-readable summary of a report, one block per size.
pub fn summary(r: &BenchReport) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "mvlift {} bench, backend {}, {} ({} threads)",
        r.mvlift_version, r.backend, r.machine.cpu, r.machine.cpu_threads
    );
    if let Some(a) = &r.machine.adapter {
        let _ = writeln!(s, "adapter: {a}");
    }
    let _ = writeln!(
        s,
        "budget: {} warm-up, up to {} timed runs or {} s per measurement; medians",
        r.budget.warmup, r.budget.repeats, r.budget.max_seconds
    );
    let step_line = |s: &mut String, label: &str, st: &StepReport| {
        let _ = writeln!(
            s,
            "  {label:<12} {:>9.2} ms/step  {:>8.2} steps/s  {:>9.1} samples/s  ({} runs, {})",
            st.timing.median_ms, st.steps_per_s, st.samples_per_s, st.timing.runs, st.backend
        );
    };
    for z in &r.sizes {
        let sp = &z.size.spec;
        let _ = writeln!(
            s,
            "\n[{}] hidden {}, {} blocks, {} joints, {} frames x {} views = {} samples",
            z.size.name,
            sp.hidden,
            sp.blocks,
            sp.joints,
            z.size.frames,
            z.size.views,
            z.samples_per_batch
        );
        step_line(&mut s, "weak step", &z.weak_step);
        if let (Some(b), Some(saving)) = (&z.weak_step_batched, z.batched_saving) {
            step_line(&mut s, "weak x8/sub", b);
            let _ = writeln!(
                s,
                "  {} steps per submission save {:.1} % of the weak step",
                STEPS_PER_SUBMISSION,
                saving * 100.0
            );
        }
        step_line(&mut s, "strong step", &z.strong_step);
        if let Some(c) = &z.cpu_weak_step {
            step_line(&mut s, "cpu weak", c);
        }
        if let Some(c) = &z.cpu_strong_step {
            step_line(&mut s, "cpu strong", c);
        }
        if let (Some(w), Some(st)) = (z.weak_gpu_over_cpu, z.strong_gpu_over_cpu) {
            let _ = writeln!(s, "  gpu / cpu samples/s: weak {w:.2}x, strong {st:.2}x");
        }
        if let Some(f) = &z.kernel_families {
            let _ =
                writeln!(s, "  kernel families ({}), sum {:.2} ms:", f.method, f.sum_of_medians_ms);
            for k in &f.families {
                let _ = writeln!(
                    s,
                    "    {:<20} {:>9.3} ms  {} dispatches",
                    k.family, k.timing.median_ms, k.dispatches
                );
            }
        }
        let l = &z.linear;
        let _ = writeln!(
            s,
            "  linear products: {:.3} GFLOP forward + {:.3} GFLOP backward per step",
            l.forward_gflop, l.backward_gflop
        );
        let _ = writeln!(
            s,
            "    cpu gemm  {:>7.2} GFLOP/s (fwd {:.2}, bwd {:.2})",
            l.cpu.total_gflops, l.cpu.forward_gflops, l.cpu.backward_gflops
        );
        let c = &z.cpu_ceiling;
        let _ = writeln!(
            s,
            "    cpu ceiling {:>7.2} GFLOP/s ({n} x {n} x {n}, {} threads): the products at {:.0} % of it",
            c.gflops,
            c.threads,
            100.0 * c.products_over_ceiling,
            n = c.n
        );
        if let (Some(g), Some(ratio)) = (&l.gpu, l.gpu_over_cpu) {
            let _ = writeln!(
                s,
                "    gpu       {:>7.2} GFLOP/s (fwd {:.2}, bwd {:.2})  gpu / cpu {:.2}",
                g.total_gflops, g.forward_gflops, g.backward_gflops, ratio
            );
        }
        if let (Some(sq), Some(share)) = (&l.gpu_square, l.network_over_square) {
            let _ = writeln!(
                s,
                "    gpu square {n}x{n}x{n}: {:>7.2} GFLOP/s with {} ({}); the network's products at {:.0} % of it",
                sq.gflops,
                sq.tile,
                sq.source,
                share * 100.0,
                n = sq.n
            );
        }
        if let Some(k) = &z.kernels {
            let _ = writeln!(
                s,
                "  linear tiles {} (cache: {}):",
                k.linear_tile.as_deref().unwrap_or("-"),
                k.tile_cache.as_deref().unwrap_or("none")
            );
            for p in &k.products {
                let _ = writeln!(
                    s,
                    "    {:<16} C {}x{}, k {}: {} ({})",
                    p.product, p.m, p.n, p.k, p.tile, p.source
                );
            }
            for n in &k.notes {
                let _ = writeln!(s, "    {n}");
            }
        }
        if let Some(m) = &z.memory {
            let mib = |b: u64| b as f64 / (1024.0 * 1024.0);
            let _ = writeln!(
                s,
                "  gpu memory: params {:.2} MiB, grads {:.2} MiB, adam {:.2} MiB, activations {:.2} MiB, bn {:.3} MiB, losses {:.3} MiB, total {:.2} MiB",
                mib(m.parameters_bytes), mib(m.gradients_bytes), mib(m.optimiser_bytes), mib(m.activations_bytes), mib(m.bn_state_bytes), mib(m.loss_bytes), mib(m.total_bytes)
            );
        }
    }
    s
}
