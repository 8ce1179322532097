//! `mvlift info` names the adapter and the kernels the default network gets on it.

mod common;

use common::gpu;

#[test]
fn info_names_the_adapter_the_linear_path_and_the_loss_kernels() {
    let Some(ctx) = gpu() else { return };
    let lines = mvlift::commands::info::describe(&ctx).unwrap();
    assert_eq!(lines.len(), 3, "{lines:?}");
    assert!(lines[0].contains(&ctx.info.name), "{lines:?}");
    assert!(lines[1].starts_with("linear layers: "), "{lines:?}");
    assert!(lines[2].starts_with("losses: "), "{lines:?}");
    if ctx.info.device_type == wgpu::DeviceType::Cpu && std::env::var("MVLIFT_LINEAR_PATH").is_err() {
        // lavapipe: subgroups of 8 and 16 storage buffers per stage
        assert!(lines[1].contains("textured path"), "{lines:?}");
        assert!(lines[2].contains("one fused kernel"), "{lines:?}");
    }
}
