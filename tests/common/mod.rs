//! Helpers shared by the integration tests: seeded random data and the GPU context.
#![allow(dead_code)]

pub mod huber;
pub mod ops;
pub mod ring;

use std::sync::{Arc, OnceLock};

use mvlift::gpu::Context;
use rand::{Rng, SeedableRng};

/// `n` uniform values in `[lo, hi)` from `seed`.
pub fn uniform(seed: u64, n: usize, lo: f32, hi: f32) -> Vec<f32> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    (0..n).map(|_| rng.gen_range(lo..hi)).collect()
}

/// The shared GPU context, or `None` (with the reason printed) outside CI on a machine without a
/// usable adapter. In CI a missing adapter fails the test.
pub fn gpu() -> Option<Arc<Context>> {
    let ctx = shared_context().clone();
    if ctx.is_none() {
        eprintln!("GPU test skipped: no adapter (see the message above); set CI=true to make this a failure");
    }
    ctx
}

/// The shared GPU context as a plain reference, or `None` as for [`gpu`].
pub fn test_context() -> Option<&'static Context> {
    shared_context().as_deref()
}

/// The context shared by the tests of one test binary. Outside CI a machine without a usable
/// adapter gets `None` and a printed reason, so GPU tests can say that they did not run; with
/// `CI=true` a missing adapter panics: a test failure, not a skip.
fn shared_context() -> &'static Option<Arc<Context>> {
    static CTX: OnceLock<Option<Arc<Context>>> = OnceLock::new();
    CTX.get_or_init(|| match Context::new(None) {
        Ok(ctx) => {
            eprintln!("mvlift tests: GPU adapter {}", ctx.describe());
            Some(Arc::new(ctx))
        }
        Err(e) => {
            if std::env::var("CI").map(|v| v == "true" || v == "1").unwrap_or(false) {
                panic!("CI=true and no usable GPU adapter: {e}");
            }
            eprintln!("mvlift tests: GPU tests NOT RUN: {e}");
            None
        }
    })
}

/// The linear-layer paths to test on `ctx` for a network: the buffer path always, the textured
/// path where it can run. In CI a CPU adapter (lavapipe) must be able to run it, so that both
/// paths are tested there.
pub fn linear_paths(ctx: &mvlift::gpu::Context, spec: &mvlift::model::MlpSpec, rows: usize) -> Vec<mvlift::gpu::LinearPath> {
    use mvlift::gpu::LinearPath;
    let mut paths = vec![LinearPath::Buffer];
    match LinearPath::textured_unsupported(ctx, spec, rows) {
        None => paths.push(LinearPath::Textured),
        Some(why) => {
            let ci = std::env::var("CI").map(|v| v == "true" || v == "1").unwrap_or(false);
            assert!(!(ci && ctx.info.device_type == wgpu::DeviceType::Cpu), "CI=true: the textured path must run on {}: {why}", ctx.info.name);
            eprintln!("textured linear path not tested: {why}");
        }
    }
    paths
}

/// Copies the folder tree `src` to `dst`.
pub fn copy_dir(src: &std::path::Path, dst: &std::path::Path) {
    copy_dir_except(src, dst, &|_| false);
}

/// [`copy_dir`] without the entries (files or folders, at any depth) whose name `skip` accepts.
pub fn copy_dir_except(src: &std::path::Path, dst: &std::path::Path, skip: &dyn Fn(&str) -> bool) {
    std::fs::create_dir_all(dst).unwrap();
    for e in std::fs::read_dir(src).unwrap() {
        let e = e.unwrap();
        if skip(&e.file_name().to_string_lossy()) {
            continue;
        }
        let to = dst.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir_except(&e.path(), &to, skip);
        } else {
            std::fs::copy(e.path(), to).unwrap();
        }
    }
}

/// Every file under `root` (at any depth), by its path relative to `root`, with its bytes.
pub fn files_under(root: &std::path::Path) -> std::collections::BTreeMap<std::path::PathBuf, Vec<u8>> {
    let mut out = std::collections::BTreeMap::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.insert(p.strip_prefix(root).unwrap().to_path_buf(), std::fs::read(&p).unwrap());
            }
        }
    }
    out
}

/// A fresh, empty folder under the system's temp dir, unique to this test process.
pub fn scratch(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("mvlift-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// A tiny synthetic training setup generated into `data`: 10 subjects x 1 sequence x `frames`
/// frames on `cameras` cameras (8 / 1 / 1 sequences for train / validation / test), a narrow
/// network, every step logged.
pub fn tiny_config(data: &std::path::Path, frames: usize, cameras: usize, hidden: usize) -> mvlift::config::Config {
    let mut c = mvlift::config::Config::default();
    c.data.path = data.to_path_buf();
    c.data.synth.subjects = 10;
    c.data.synth.sequences = 1;
    c.data.synth.frames = frames;
    c.data.synth.cameras = cameras;
    c.data.views_per_frame = cameras.min(6);
    c.data.frames_per_batch = 8;
    c.model.hidden = hidden;
    c.train.log_every = 1;
    c.train.eval_batch_frames = 8;
    c
}
