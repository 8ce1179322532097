//! Helpers shared by the integration tests: seeded random data and the GPU context.
#![allow(dead_code)]

use std::sync::Arc;

use rand::{Rng, SeedableRng};

/// `n` uniform values in `[lo, hi)` from `seed`.
pub fn uniform(seed: u64, n: usize, lo: f32, hi: f32) -> Vec<f32> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    (0..n).map(|_| rng.gen_range(lo..hi)).collect()
}

/// The shared GPU context, or `None` (with the reason printed) outside CI on a machine without a
/// usable adapter. In CI a missing adapter fails the test.
pub fn gpu() -> Option<Arc<mvlift::gpu::Context>> {
    let ctx = mvlift::gpu::test_context_arc();
    if ctx.is_none() {
        eprintln!("GPU test skipped: no adapter (see the message above); set CI=true to make this a failure");
    }
    ctx
}
