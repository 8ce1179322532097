//! `cargo bench --bench step [-- ARGS]`: the same benchmark as `mvlift bench ARGS` (medians over
//! timed runs after warm-up), e.g. `cargo bench --bench step -- --sizes config --json`.

use clap::Parser;

#[derive(Parser, Debug)]
#[command(name = "step", about = "mvlift training-step benchmark (same options as `mvlift bench`)")]
struct Cli {
    /// Passed by `cargo bench`; ignored.
    #[arg(long, hide = true)]
    bench: bool,
    #[command(flatten)]
    args: mvlift::commands::bench::Args,
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    mvlift::commands::bench::run(cli.args)
}
