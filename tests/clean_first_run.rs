//! The first command a newcomer runs prints nothing from the graphics stack: Mesa's Vulkan
//! device-select layer, loaded while adapters are enumerated, would print
//! `error: XDG_RUNTIME_DIR is invalid or not set in the environment.` without a desktop session
//! (see `skip_display_probe` in src/main.rs).

#[test]
fn info_prints_no_display_errors_without_a_desktop_session() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_mvlift"))
        .arg("info")
        // as on a server, over ssh or in CI, and without the switch set for us
        .env_remove("XDG_RUNTIME_DIR")
        .env_remove("WAYLAND_DISPLAY")
        .env_remove("NODEVICE_SELECT")
        .env_remove("MESA_VK_DEVICE_SELECT")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    // Whether or not an adapter was found (a machine without one fails `info` with its own
    // message), nothing may come from the display probe.
    assert!(!stderr.contains("XDG_RUNTIME_DIR"), "{stderr}");
    let ci = std::env::var("CI").is_ok_and(|v| v == "true" || v == "1");
    assert!(!ci || out.status.success(), "CI=true: `mvlift info` failed:\n{stderr}");
}
