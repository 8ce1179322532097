//! The GPU backend: a wgpu runtime and WGSL kernels for every op of the training step.

pub mod backend;
pub mod buffers;
pub mod context;
pub mod kernel;
pub mod linear_path;
pub mod loss;
pub mod mlp;
pub mod mlp_kernels;
pub mod ops;
pub mod shaders;

pub use backend::GpuBackend;
pub use context::Context;
pub use linear_path::LinearPath;

use std::sync::{Arc, OnceLock};

/// The context shared by the tests of one test binary, as a plain reference.
///
/// Outside CI a machine without a usable adapter returns `None` and prints why, so GPU tests can
/// say that they did not run; with `CI=true` a missing adapter panics: a test failure, not a skip.
pub fn test_context() -> Option<&'static Context> {
    shared_test_context().as_deref()
}

/// The same shared test context, for what keeps a context alive (`GpuBackend`).
pub fn test_context_arc() -> Option<Arc<Context>> {
    shared_test_context().clone()
}

fn shared_test_context() -> &'static Option<Arc<Context>> {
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
