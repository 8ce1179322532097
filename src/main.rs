//! The mvlift command line.

use anyhow::Result;
use clap::{Parser, Subcommand};

use mvlift::commands;

#[derive(Parser, Debug)]
#[command(name = "mvlift", version, about = "Weakly-supervised 3D human pose lifting from multi-view consistency, trained on the GPU")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Train a lifting network (default: weak supervision on the built-in synthetic rig).
    Train(commands::train::Args),
    /// Train the weakly- and the strongly-supervised model and compare them (Tables 2 and 3).
    Compare(commands::compare::Args),
    /// Measure training steps, kernel families, linear-layer GFLOP/s and GPU memory.
    Bench(commands::bench::Args),
    /// One weak and one strong step on a seeded random batch on both backends, compared per tensor.
    Check(commands::check::Args),
    /// Evaluate a checkpoint on a split of its dataset (MPJPE, per joint, P-MPJPE, N-MPJPE, PCK).
    Eval(commands::eval::Args),
    /// Lift OpenPose detections to 3D with a checkpoint (and fuse the views with a calibration).
    Predict(commands::predict::Args),
    /// Write a synthetic multi-camera dataset in the Panoptic layout.
    Synth(commands::synth::Args),
    /// Triangulate a dataset's 2D detections into Panoptic 3D files.
    Triangulate(commands::triangulate::Args),
    /// List the GPU adapter mvlift would use.
    Info(InfoArgs),
}

#[derive(clap::Args, Debug)]
struct InfoArgs {
    /// Choose the adapter whose name contains this (default: MVLIFT_ADAPTER, or the most capable).
    #[arg(long)]
    adapter: Option<String>,
}

fn info(args: InfoArgs) -> Result<()> {
    match mvlift::gpu::Context::new(args.adapter.as_deref()) {
        Ok(ctx) => {
            println!("GPU adapter: {}", ctx.describe());
            // What the kernels will use, for the default network (configs/quick.toml) and batch.
            let cfg = mvlift::config::Config::default();
            let spec = mvlift::train::settings::mlp_spec(&cfg, cfg.data.skeleton.joints());
            let rows = cfg.data.frames_per_batch * cfg.data.views_per_frame;
            let path = mvlift::gpu::LinearPath::choose(&ctx, &spec, rows)?;
            match (path, mvlift::gpu::LinearPath::textured_unsupported(&ctx, &spec, rows)) {
                (mvlift::gpu::LinearPath::Buffer, Some(why)) => println!("linear layers: buffer path (textured path unavailable: {why})"),
                (p, _) => println!("linear layers: {} path (MVLIFT_LINEAR_PATH=buffer|textured overrides)", p.name()),
            }
            let n = ctx.limits.max_storage_buffers_per_shader_stage;
            let fused = n >= mvlift::gpu::loss::FRAME_LOSS_STORAGE_BUFFERS;
            println!("losses: {} ({n} storage buffers per shader stage)", if fused { "one fused kernel per step" } else { "one kernel per op" });
        }
        Err(e) => println!("no GPU adapter: {e}\nmvlift will train on the CPU backend."),
    }
    Ok(())
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Train(a) => commands::train::run(a),
        Command::Compare(a) => commands::compare::run(a),
        Command::Bench(a) => commands::bench::run(a),
        Command::Check(a) => commands::check::run(a),
        Command::Eval(a) => commands::eval::run(a),
        Command::Predict(a) => commands::predict::run(a),
        Command::Synth(a) => commands::synth::run(a),
        Command::Triangulate(a) => commands::triangulate::run(a),
        Command::Info(a) => info(a),
    }
}
