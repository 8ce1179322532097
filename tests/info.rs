//! `mvlift info` names the adapter and what mvlift's kernels need of it.

mod common;

use common::gpu;

#[test]
fn info_names_the_adapter_and_the_kernels_limit() {
    let Some(ctx) = gpu() else { return };
    let lines = mvlift::commands::info::describe(&ctx).unwrap();
    assert!(lines.len() >= 4, "{lines:?}");
    assert!(lines[0].contains(&ctx.info.name), "{lines:?}");
    let n = mvlift::gpu::kernels::KernelId::ALL.len();
    assert!(lines[1].starts_with(&format!("kernels: {n} entry points")), "{lines:?}");
    assert!(lines[1].contains("at most 8 storage buffers"), "{lines:?}");
    let small = mvlift::gpu::kernels::linear_tile::LinearTile::SMALL.to_string();
    assert!(
        lines[2].starts_with("linear tiles that fit") && lines[2].contains(&small),
        "{lines:?}"
    );
    assert!(lines[3].contains("tile cache"), "{lines:?}");
}
