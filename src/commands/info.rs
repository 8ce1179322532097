//! `mvlift info`: the GPU adapter mvlift would use, and whether it runs mvlift's kernels; with
//! `--checkpoint`, what a trained network is.

use std::path::Path;

use anyhow::Context as _;

use crate::checkpoint::trained::Saved;
use crate::error::Result;
use crate::gpu::context::NEEDED_STORAGE_BUFFERS;
use crate::gpu::kernels::KernelId;
use crate::gpu::Context;

/// The lines `mvlift info` prints for `ctx`.
pub fn describe(ctx: &Context) -> Result<Vec<String>> {
    let have = ctx.adapter.limits().max_storage_buffers_per_shader_stage;
    Ok(vec![
        format!("GPU adapter: {}", ctx.describe()),
        format!(
            "kernels: {} entry points, the same on every adapter, binding at most {} storage buffers per stage (this adapter offers {have})",
            KernelId::ALL.len(),
            NEEDED_STORAGE_BUFFERS
        ),
    ])
}

/// The lines `mvlift info --checkpoint` prints for a checkpoint read back.
pub fn describe_checkpoint(saved: &Saved) -> Vec<String> {
    let (spec, norm) = (&saved.spec, &saved.norm);
    let window = match spec.window {
        1 => "1 frame (each frame lifted alone)".to_string(),
        w => format!(
            "{w} frames (the centre frame lifted from {} frames of its track on each side)",
            w / 2
        ),
    };
    let flags = if spec.visibility_input { ", with visibility flags" } else { "" };
    vec![
        format!("skeleton: {} ({} joints)", saved.skeleton.as_str(), spec.joints),
        format!(
            "network: hidden width {}, {} residual blocks, dropout {}, input width {}",
            spec.hidden,
            spec.blocks,
            spec.dropout,
            spec.in_dim()
        ),
        format!("window: {window}"),
        format!(
            "input: {} (input_norm), views turned {} (view_norm){flags}",
            norm.input.as_str(),
            norm.view.as_str()
        ),
        format!(
            "trained: {} epochs, {} steps, {} supervision; best validation MPJPE {}",
            saved.progress.epochs_done,
            saved.progress.step,
            saved.config.loss.supervision.name(),
            saved.progress.best_val.map_or("-".to_string(), |v| format!("{v:.2} mm"))
        ),
    ]
}

/// `mvlift info --checkpoint FILE`.
pub fn run_checkpoint(path: &Path) -> anyhow::Result<()> {
    let saved = crate::checkpoint::trained::load(path)
        .with_context(|| format!("reading {}", path.display()))?;
    if let Some(n) = saved.unverified_note(path) {
        eprintln!("{n}");
    }
    for line in describe_checkpoint(&saved) {
        println!("{line}");
    }
    Ok(())
}

pub fn run(adapter: Option<&str>) -> anyhow::Result<()> {
    match Context::new(adapter) {
        Ok(ctx) => {
            for line in describe(&ctx)? {
                println!("{line}");
            }
            // What `backend = "auto"` (the default) makes of it.
            if crate::backend_select::auto_uses(&ctx) {
                println!("backend auto: this GPU");
            } else {
                println!("backend auto: the CPU backend (this adapter is a software renderer; --backend gpu uses it)");
            }
        }
        Err(e) => println!("no GPU adapter: {e}\nmvlift will train on the CPU backend."),
    }
    Ok(())
}
