//! `mvlift info`: the GPU adapter mvlift would use, and whether it runs mvlift's kernels; with
//! `--checkpoint`, what a trained network is.

use std::path::Path;

use anyhow::Context as _;

use crate::checkpoint::trained::Saved;
use crate::error::Result;
use crate::gpu::context::NEEDED_STORAGE_BUFFERS;
use crate::gpu::kernels::linear_tile::LinearTile;
use crate::gpu::kernels::KernelId;
use crate::gpu::tiles::cache::{self, TileCache};
use crate::gpu::Context;

/// The lines `mvlift info` prints for `ctx`: the adapter, the kernels, the linear tiles that fit
/// it and those the tile cache holds for it.
pub fn describe(ctx: &Context) -> Result<Vec<String>> {
    let have = ctx.adapter.limits().max_storage_buffers_per_shader_stage;
    let mut lines = vec![
        format!("GPU adapter: {}", ctx.describe()),
        format!(
            "kernels: {} entry points, the same on every adapter, binding at most {} storage buffers per stage (this adapter offers {have}); {}",
            KernelId::ALL.len(),
            NEEDED_STORAGE_BUFFERS,
            match ctx.subgroup_min_size() {
                Some(n) => format!("subgroups of {n} or more invocations: the `/subgroup` linear tiles are candidates here (their products are 3 more entry points)"),
                None => "no subgroup operations: the `/subgroup` linear tiles are not candidates here".into(),
            }
        ),
    ];
    let fit: Vec<String> = LinearTile::CANDIDATES
        .iter()
        .filter(|t| t.check_limits(&ctx.info.name, &ctx.limits, ctx.subgroup_min_size()).is_ok())
        .map(|t| t.to_string())
        .collect();
    lines.push(format!(
        "linear tiles that fit this adapter: {} of {}: {}",
        fit.len(),
        LinearTile::CANDIDATES.len(),
        fit.join(", ")
    ));
    let path = cache::default_path();
    let store = TileCache::open(path.clone(), ctx);
    lines.extend(store.note());
    let choices = store.choices();
    match &path {
        None => lines.push("tile cache: none ($HOME and $XDG_CACHE_HOME are unset)".into()),
        Some(p) if choices.is_empty() => lines.push(format!(
            "tile cache {}: nothing timed on this adapter yet (training or `mvlift bench` times the network's products once)",
            p.display()
        )),
        Some(p) => lines.push(format!("tile cache {}: chosen on this adapter:", p.display())),
    }
    for (shape, tile, ms) in choices {
        let best = ms.get(&tile).map(|t| format!(", {t:.3} ms")).unwrap_or_default();
        lines.push(format!(
            "  {:<16} C {}x{}, k {}: {tile} (of {} timed{best})",
            shape.product,
            shape.m,
            shape.n,
            shape.k,
            ms.len()
        ));
    }
    Ok(lines)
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
