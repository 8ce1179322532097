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
    commands::info::run(args.adapter.as_deref())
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
