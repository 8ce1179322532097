//! `mvlift info`: the GPU adapter mvlift would use, and whether it runs mvlift's kernels.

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
