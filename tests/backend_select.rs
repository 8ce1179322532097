//! `backend = "auto"` takes a hardware GPU and otherwise the CPU backend, saying which and why in
//! one line; `gpu` uses whatever adapter there is (lavapipe included); `cpu` says nothing.

mod common;

use mvlift::backend_select::{make_backend, TileSetting};
use mvlift::config::BackendKind;
use mvlift::model::MlpSpec;

fn spec() -> MlpSpec {
    MlpSpec { joints: 4, visibility_input: false, hidden: 16, blocks: 1, dropout: 0.1, window: 1 }
}

#[test]
fn auto_without_an_adapter_trains_on_the_cpu_and_says_why() {
    let (b, note) = make_backend(
        BackendKind::Auto,
        Some("no adapter is called this"),
        1,
        TileSetting::Auto,
        &spec(),
        8,
        1,
    )
    .unwrap();
    assert_eq!(b.name(), "cpu");
    let note = note.expect("auto says which backend it chose");
    assert!(
        note.starts_with("backend auto: cpu on 1 thread, since there is no usable GPU adapter"),
        "{note}"
    );
    assert!(!note.contains('\n'), "one line: {note}");
}

#[test]
fn auto_leaves_a_software_adapter_for_the_cpu_and_gpu_forces_it() {
    let Some(ctx) = common::gpu() else { return };
    let (auto, note) =
        make_backend(BackendKind::Auto, None, 0, TileSetting::Auto, &spec(), 8, 1).unwrap();
    let note = note.expect("auto says which backend it chose");
    assert!(!note.contains('\n'), "one line: {note}");
    if ctx.is_software() {
        assert_eq!(auto.name(), "cpu", "{note}");
        assert!(
            note.starts_with("backend auto: cpu")
                && note.contains("software renderer")
                && note.contains(&ctx.info.name),
            "{note}"
        );
    } else {
        assert!(auto.name().starts_with("gpu"), "{}: {note}", auto.name());
        assert!(note.starts_with("backend auto: gpu"), "{note}");
    }
    let (gpu, _) =
        make_backend(BackendKind::Gpu, None, 0, TileSetting::Auto, &spec(), 8, 1).unwrap();
    assert!(
        gpu.name().starts_with("gpu"),
        "--backend gpu runs on the adapter whatever it is: {}",
        gpu.name()
    );
    let (cpu, note) =
        make_backend(BackendKind::Cpu, None, 0, TileSetting::Auto, &spec(), 8, 1).unwrap();
    assert_eq!((cpu.name().as_str(), note), ("cpu", None));
}
