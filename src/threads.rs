//! The thread count of `[train] threads` / `--threads`: one rayon pool of that many threads runs
//! the CPU backend's step (a pool owned by each `cpu::CpuBackend`) and, installed by the commands
//! around their work, everything else that uses rayon (dataset preparation, triangulation,
//! prediction's per-frame fusion). 0 means every core.

use std::sync::Arc;

use crate::error::{Error, Result};

/// The number of threads `threads` stands for: itself, or every core the process may use for 0.
pub fn resolve(threads: usize) -> usize {
    if threads > 0 {
        threads
    } else {
        std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)
    }
}

/// A pool of `resolve(threads)` threads named `mvlift-<i>`.
pub fn pool(threads: usize) -> Result<Arc<rayon::ThreadPool>> {
    let n = resolve(threads);
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .thread_name(|i| format!("mvlift-{i}"))
        .build()
        .map(Arc::new)
        .map_err(|e| Error::Resource {
            what: format!("a pool of {n} threads (train.threads)"),
            msg: e.to_string(),
        })
}

/// Runs `work` with every rayon call inside it on a pool of `resolve(threads)` threads.
pub fn install<R: Send>(threads: usize, work: impl FnOnce() -> R + Send) -> Result<R> {
    Ok(pool(threads)?.install(work))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_is_every_core_and_the_pool_has_the_count() {
        assert!(resolve(0) >= 1);
        assert_eq!(resolve(3), 3);
        assert_eq!(install(3, rayon::current_num_threads).unwrap(), 3);
    }
}
