//! The mvlift command line.

use anyhow::Result;
use clap::{Parser, Subcommand};

#[derive(Parser, Debug)]
#[command(name = "mvlift", version, about = "Weakly-supervised 3D human pose lifting from multi-view consistency, trained on the GPU")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// List the GPU adapters wgpu sees and the one mvlift would choose.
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
        Ok(ctx) => println!("GPU adapter: {}", ctx.describe()),
        Err(e) => println!("no GPU adapter: {e}\nmvlift will train on the CPU backend."),
    }
    Ok(())
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Info(a) => info(a),
    }
}
