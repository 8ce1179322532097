//! `mvlift info`: the GPU adapter mvlift would use, and which kernels the default network
//! (`configs/quick.toml`'s) gets on it.

use crate::config::Config;
use crate::error::Result;
use crate::gpu::loss::FRAME_LOSS_STORAGE_BUFFERS;
use crate::gpu::{Context, LinearPath};
use crate::train::settings::mlp_spec;

/// The lines `mvlift info` prints for `ctx`.
pub fn describe(ctx: &Context) -> Result<Vec<String>> {
    let cfg = Config::default();
    let spec = mlp_spec(&cfg, cfg.data.skeleton.joints());
    let rows = cfg.data.frames_per_batch * cfg.data.views_per_frame;
    let path = LinearPath::choose(ctx, &spec, rows)?;
    let linear = match (path, LinearPath::textured_unsupported(ctx, &spec, rows)) {
        (LinearPath::Buffer, Some(why)) => format!("linear layers: buffer path (textured path unavailable: {why})"),
        (p, _) => format!("linear layers: {} path (MVLIFT_LINEAR_PATH=buffer|textured overrides)", p.name()),
    };
    let n = ctx.limits.max_storage_buffers_per_shader_stage;
    let losses = if n >= FRAME_LOSS_STORAGE_BUFFERS { "one fused kernel per step" } else { "one kernel per op" };
    Ok(vec![
        format!("GPU adapter: {}", ctx.describe()),
        linear,
        format!("losses: {losses} ({n} storage buffers per shader stage)"),
    ])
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
