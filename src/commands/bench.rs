//! `mvlift bench`: training-step throughput, kernel-family times, linear-kernel GFLOP/s against the
//! CPU GEMM, and GPU memory, at the paper's size and a config's size (see `mvlift::bench`).

use std::path::PathBuf;

use anyhow::Context as _;

use crate::backend_select::TileSetting;
use crate::bench::{self, BenchOptions, BenchSize, Budget};
use crate::config::{BackendKind, Config};

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SizeArg {
    /// Width 1024, 8 frames x 16 views, 18 joints.
    Paper,
    /// The size of --config (default: configs/quick.toml as compiled in).
    Config,
}

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Config whose network and batch size are benchmarked beside the paper's (default: the quick config).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Which backend runs the steps (auto: a hardware GPU, else the CPU backend).
    #[arg(long, value_enum, default_value = "gpu")]
    pub backend: BackendKind,
    /// Threads of the CPU backend (0 = every core).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Print one JSON object with every number instead of the summary.
    #[arg(long)]
    pub json: bool,
    /// Sizes to run, in order.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "config,paper")]
    pub sizes: Vec<SizeArg>,
    /// Untimed runs before each measurement.
    #[arg(long, default_value_t = 2)]
    pub warmup: usize,
    /// Timed runs per measurement (the median is reported).
    #[arg(long, default_value_t = 10)]
    pub repeats: usize,
    /// Stop a measurement after this many seconds (at least one timed run is kept).
    #[arg(long, default_value_t = 20.0)]
    pub max_seconds: f64,
    /// Skip the CPU backend's steps that the GPU steps are compared with.
    #[arg(long)]
    pub no_cpu_baseline: bool,
    /// GPU adapter whose name contains this (default: MVLIFT_ADAPTER, or the most capable).
    #[arg(long)]
    pub adapter: Option<String>,
    /// The GPU's linear tile: auto (timed once per adapter and shape, cached) or a tile's name.
    #[arg(long, default_value = "auto")]
    pub linear_tile: String,
    /// Side of the square product the GPU kernel is also timed on (default: 1024 on a software
    /// adapter, 4096 on a GPU).
    #[arg(long)]
    pub square: Option<usize>,
}

/// Turns the command-line arguments into benchmark options (reading the config if one is given).
pub fn options(args: &Args) -> anyhow::Result<BenchOptions> {
    let second = match &args.config {
        Some(path) => {
            let cfg = Config::load(path)
                .with_context(|| format!("reading the benchmark config {}", path.display()))?;
            let name = path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "config".into());
            BenchSize::from_config(&name, &cfg)
        }
        None => BenchSize::quick(),
    };
    if args.repeats == 0 {
        anyhow::bail!("--repeats must be at least 1");
    }
    if args.max_seconds.is_nan() || args.max_seconds <= 0.0 {
        anyhow::bail!("--max-seconds must be positive, got {}", args.max_seconds);
    }
    let linear_tile = TileSetting::parse(&args.linear_tile, "--linear-tile")?;
    if args.square == Some(0) {
        anyhow::bail!("--square must be at least 1");
    }
    let sizes = args
        .sizes
        .iter()
        .map(|s| match s {
            SizeArg::Paper => BenchSize::paper(),
            SizeArg::Config => second.clone(),
        })
        .collect();
    Ok(BenchOptions {
        sizes,
        backend: args.backend,
        threads: args.threads,
        adapter: args.adapter.clone(),
        cpu_baseline: !args.no_cpu_baseline,
        linear_tile,
        square: args.square,
        ceiling_size: bench::CEILING_SIZE,
        budget: Budget {
            warmup: args.warmup,
            repeats: args.repeats,
            max_seconds: args.max_seconds,
        },
        command: std::env::args().collect::<Vec<_>>().join(" "),
    })
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let opts = options(&args)?;
    let report = bench::run(&opts).context("running the benchmark")?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", bench::summary(&report));
    }
    Ok(())
}
