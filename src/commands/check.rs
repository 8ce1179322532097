//! `mvlift check`: one weak step per projection and one strong step on a seeded random batch, on
//! the GPU and the CPU reference, compared tensor by tensor; optionally dumps the step's inputs and
//! the reference's numbers (`--dump DIR`). Exits non-zero when any tensor is out of tolerance or
//! when there is no GPU to compare with.

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{bail, Context as _, Result};

use crate::check::dump::write_dump_as;
use crate::check::run::{compare_on_gpu, reference, CheckOptions};
use crate::check::table;
use crate::gpu::Context;
use crate::loss_config::Projection;

/// The weak steps `--projection` asks for.
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum Projections {
    Orthographic,
    Perspective,
    Both,
}

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Seeds the random batch, the initial parameters and the dropout masks.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Frames in the batch.
    #[arg(long, default_value_t = 4)]
    pub frames: usize,
    /// Views per frame.
    #[arg(long, default_value_t = 6)]
    pub views: usize,
    /// Hidden width of the network.
    #[arg(long, default_value_t = 64)]
    pub hidden: usize,
    /// Joints of the skeleton.
    #[arg(long, default_value_t = crate::skeleton::BODY_JOINTS)]
    pub joints: usize,
    /// Projection of the weak case(s).
    #[arg(long, value_enum, default_value = "both")]
    pub projection: Projections,
    /// Use the GPU adapter whose name contains this.
    #[arg(long)]
    pub adapter: Option<String>,
    /// Also write the step's inputs and the CPU reference's numbers here (a new or empty folder).
    /// Written before the comparison, from the CPU reference alone, so also without a GPU.
    #[arg(long)]
    pub dump: Option<PathBuf>,
    /// Replace an earlier dump of `mvlift check` at --dump.
    #[arg(long)]
    pub force: bool,
}

impl Args {
    pub fn options(&self) -> CheckOptions {
        let projections = match self.projection {
            Projections::Orthographic => vec![Projection::Orthographic],
            Projections::Perspective => vec![Projection::Perspective],
            Projections::Both => vec![Projection::Orthographic, Projection::Perspective],
        };
        CheckOptions {
            seed: self.seed,
            frames: self.frames,
            views: self.views,
            hidden: self.hidden,
            joints: self.joints,
            projections,
        }
    }
}

pub fn run(args: Args) -> Result<()> {
    let opts = args.options();
    let (inputs, cases) = reference(&opts).context("computing the CPU reference step")?;
    if let Some(dir) = &args.dump {
        let files = write_dump_as(dir, &inputs, &cases, args.force)
            .with_context(|| format!("writing the dump to {}", dir.display()))?;
        let names: Vec<&str> = files.iter().map(|f| f.file.as_str()).collect();
        println!("dump: {} ({} and README.md)", dir.display(), names.join(", "));
    }
    // A check that cannot compare is not a pass.
    let ctx = Context::new(args.adapter.as_deref()).context(
        "mvlift check needs a GPU adapter to compare with the CPU reference; nothing was compared",
    )?;
    println!("GPU adapter: {}", ctx.describe());
    let report =
        compare_on_gpu(Arc::new(ctx), inputs, cases).context("running the step on the GPU")?;
    print!("{}", table::render(&report));
    if !report.ok() {
        bail!(
            "{} of {} tensors are outside their tolerance",
            report.failures(),
            report.checks().count()
        );
    }
    Ok(())
}
