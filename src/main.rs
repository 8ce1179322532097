//! The mvlift command line.

use anyhow::Result;
use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};

use mvlift::commands;

#[derive(Parser, Debug)]
#[command(
    name = "mvlift",
    version,
    about = "Weakly-supervised 3D human pose lifting from multi-view consistency, trained on the GPU"
)]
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
    /// List the GPU adapter mvlift would use, or what a checkpoint's network is (--checkpoint).
    Info(InfoArgs),
    /// Write a checkpoint as a self-contained ONNX model (2D keypoints in, root-relative 3D out).
    Export(commands::export::Args),
    /// Write one self-contained HTML file showing a prediction, a triangulation, a run's test
    /// split or a dataset in 3D (cameras, every person, each view's lift and error).
    View(commands::view::Args),
}

#[derive(clap::Args, Debug)]
struct InfoArgs {
    /// Choose the adapter whose name contains this (default: MVLIFT_ADAPTER, or the most capable).
    #[arg(long)]
    adapter: Option<String>,
    /// Describe this checkpoint's network instead (skeleton, width, window, input conventions,
    /// epochs trained).
    #[arg(long)]
    checkpoint: Option<std::path::PathBuf>,
}

fn info(args: InfoArgs) -> Result<()> {
    match &args.checkpoint {
        Some(path) => commands::info::run_checkpoint(path),
        None => commands::info::run(args.adapter.as_deref()),
    }
}

/// Turns off Mesa's Vulkan device-select layer for this process, unless the user asked for it.
///
/// The layer is implicit (every Vulkan program on a Mesa system loads it) and, while adapters
/// are enumerated, connects to the Wayland display to put the GPU driving it first. Without a
/// session (`XDG_RUNTIME_DIR` unset: ssh, CI, containers) libwayland prints
/// `error: XDG_RUNTIME_DIR is invalid or not set in the environment.` to stderr, twice, before
/// mvlift says anything. mvlift chooses its adapter itself (`--adapter`, `MVLIFT_ADAPTER`, else
/// the most capable), so the layer's choice is never used. `NODEVICE_SELECT=1` is the switch its
/// manifest declares (`/usr/share/vulkan/implicit_layer.d/VkLayer_MESA_device_select.json`);
/// someone who set it, or who steers the layer with `MESA_VK_DEVICE_SELECT`, keeps their choice.
/// Called first in `main`, while no other thread can read the environment.
fn skip_display_probe() {
    if cfg!(target_os = "linux")
        && std::env::var_os("NODEVICE_SELECT").is_none()
        && std::env::var_os("MESA_VK_DEVICE_SELECT").is_none()
    {
        std::env::set_var("NODEVICE_SELECT", "1");
    }
}

/// The command line, with every option that takes a value accepting a negative number as that
/// value: `--fps -30` then reaches the option's own check ("must be a positive frame rate") instead
/// of clap's "unexpected argument '-3'", which names neither the option nor the problem.
fn parse_cli() -> Cli {
    let negative_ok = |a: clap::Arg| {
        if a.get_action().takes_values() {
            a.allow_negative_numbers(true)
        } else {
            a
        }
    };
    let matches = Cli::command().mut_subcommands(move |sc| sc.mut_args(negative_ok)).get_matches();
    Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit())
}

fn main() -> Result<()> {
    skip_display_probe();
    let cli = parse_cli();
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
        Command::Export(a) => commands::export::run(a),
        Command::View(a) => commands::view::run(a),
    }
}
