//! Helpers shared by the integration tests: seeded random data and the GPU context.
#![allow(dead_code)]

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
            replace_shaders(&ctx);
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

/// The folder of changed shaders that `scripts/plant-shader-bugs.py` gives the tests: each file
/// there replaces the compiled-in shader of its name in the shared context.
pub const SHADER_DIR_VAR: &str = "MVLIFT_TEST_SHADER_DIR";

fn replace_shaders(ctx: &Context) {
    let Some(dir) = std::env::var_os(SHADER_DIR_VAR) else { return };
    // A module is its includes' files, then its own (`Shader::includes`): each part from the
    // folder where it is there, else compiled in; replaced when any part is in the folder.
    for &shader in mvlift::gpu::shaders::Shader::ALL {
        let parts = shader.includes().iter().copied().chain([shader]);
        let (mut source, mut replaced) = (String::new(), Vec::new());
        for part in parts {
            let path = std::path::Path::new(&dir).join(part.file_name());
            match std::fs::read_to_string(&path) {
                Ok(text) => {
                    source.push_str(&text);
                    replaced.push(path.display().to_string());
                }
                Err(_) => source.push_str(part.own_source()),
            }
        }
        if !replaced.is_empty() {
            ctx.replace_shader_source(shader, &source)
                .unwrap_or_else(|e| panic!("{}: {e}", replaced.join(", ")));
            eprintln!(
                "mvlift tests: shader {} replaced by {}",
                shader.file_name(),
                replaced.join(" + ")
            );
        }
    }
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
pub fn files_under(
    root: &std::path::Path,
) -> std::collections::BTreeMap<std::path::PathBuf, Vec<u8>> {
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
pub fn tiny_config(
    data: &std::path::Path,
    frames: usize,
    cameras: usize,
    hidden: usize,
) -> mvlift::config::Config {
    let mut c = mvlift::config::Config::default();
    c.data.path = data.to_path_buf();
    c.data.synth.subjects = 10;
    c.data.synth.sequences_per_subject = 1;
    c.data.synth.frames = frames;
    c.data.synth.cameras = cameras;
    c.data.views_per_frame = cameras.min(6);
    c.data.frames_per_batch = 8;
    c.model.hidden = hidden;
    c.train.log_every = 1;
    c.train.eval_batch_frames = 8;
    c
}

/// `tensors` and `meta` written as mvlift wrote checkpoints before they carried a checksum: the
/// same safetensors file without the `checksum` metadata key (the only change to the format).
pub fn save_without_checksum(
    path: &std::path::Path,
    tensors: &[mvlift::checkpoint::NamedTensor],
    meta: &std::collections::BTreeMap<String, String>,
) {
    use safetensors::tensor::{Dtype, TensorView};
    let bytes: Vec<Vec<u8>> =
        tensors.iter().map(|t| t.data.iter().flat_map(|v| v.to_le_bytes()).collect()).collect();
    let views: Vec<(&str, TensorView)> = tensors
        .iter()
        .zip(&bytes)
        .map(|(t, b)| (t.name.as_str(), TensorView::new(Dtype::F32, t.shape.clone(), b).unwrap()))
        .collect();
    let meta: std::collections::HashMap<String, String> = meta.clone().into_iter().collect();
    std::fs::write(path, safetensors::serialize(views, &Some(meta)).unwrap()).unwrap();
}
