//! The CPU's measured ceiling for the network's products: one large square product through the
//! same GEMM as the network's (`cpu::linear`, cut into the same blocks over the same threads),
//! timed in the same run as the network's products, so that their ratio says how much of what
//! the GEMM can do on this machine the network's shapes get (issue 29's goal: at least 85 %).

use serde::Serialize;

use crate::bench::timing::{time_runs, Budget, Timing};
use crate::cpu::linear::linear_backward_input;
use crate::error::Result;

/// The side of the square product `mvlift bench` measures: 2048 (17.2 GFLOP a run), large enough
/// that packing and the threads' hand-offs are a small part of it, and that it no longer fits the
/// caches (3 x 16 MiB).
pub const CEILING_SIZE: usize = 2048;

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CpuCeiling {
    /// `C (n, n) = A (n, n) B (n, n)`, every matrix row-major.
    pub n: usize,
    /// The rayon threads it ran on (the CPU backend's, `--threads` resolved).
    pub threads: usize,
    pub timing: Timing,
    /// 2 n^3 FLOPs over the median.
    pub gflops: f64,
    /// The network's products (`linear.cpu.total_gflops` of the same size) over `gflops`.
    pub products_over_ceiling: f64,
}

/// Times one `n x n x n` product through `cpu::linear`'s GEMM on the current rayon pool and
/// compares the network's products, `products_gflops` (measured just before), with it.
pub fn cpu_ceiling(n: usize, products_gflops: f64, budget: &Budget) -> Result<CpuCeiling> {
    // Deterministic non-trivial data; values do not change GEMM speed.
    let fill = |k: f32| (0..n * n).map(|i| (i as f32 * k).sin()).collect::<Vec<f32>>();
    let (a, b) = (fill(0.37), fill(0.11));
    let mut c = vec![0.0f32; n * n];
    // linear_backward_input is `C = A B` with both operands row-major: rows = in = out = n.
    let timing = time_runs(budget, || {
        linear_backward_input(&a, &b, n, n, n, &mut c);
        Ok(())
    })?;
    let gflops = 2.0 * (n as f64).powi(3) / (timing.median_ms * 1e6);
    Ok(CpuCeiling {
        n,
        threads: rayon::current_num_threads(),
        timing,
        gflops,
        products_over_ceiling: products_gflops / gflops,
    })
}
