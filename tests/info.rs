//! `mvlift info` names the adapter and what mvlift's kernels need of it.

mod common;

use common::gpu;

#[test]
fn info_names_the_adapter_and_the_kernels_limit() {
    let Some(ctx) = gpu() else { return };
    let lines = mvlift::commands::info::describe(&ctx).unwrap();
    assert_eq!(lines.len(), 2, "{lines:?}");
    assert!(lines[0].contains(&ctx.info.name), "{lines:?}");
    let n = mvlift::gpu::kernels::KernelId::ALL.len();
    assert!(lines[1].starts_with(&format!("kernels: {n} entry points")), "{lines:?}");
    assert!(lines[1].contains("at most 8 storage buffers"), "{lines:?}");
}
