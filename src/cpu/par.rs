//! The CPU backend's one way of using several cores: an output buffer cut into contiguous blocks of
//! whole rows (or, for a matrix product's columns, into index ranges), each block written by one
//! task of the current rayon pool (the backend's own, see
//! [`crate::cpu::CpuBackend`]). The op functions stay plain loops over their block; only the cut
//! lives here.
//!
//! Why this is deterministic: every output element is computed by exactly one task with the same
//! loop over the same inputs, whatever the number of blocks. Nothing is summed across blocks, so
//! the thread count never changes a result bit (`tests/cpu_threads.rs` checks whole trainings).
//!
//! Why a threshold: handing a block to another thread costs microseconds (a wake-up, the caches
//! of the other core), so an op splits only when each block has enough work to pay for it. Work
//! is counted in element operations (one element of an element-wise loop's arithmetic; a matrix
//! product counts its multiply-adds at a fraction, see `cpu::linear`).

use rayon::prelude::*;

/// Below this much work per block an op is not split further (and an op with less work in all
/// runs on the calling thread): about 13 us on one core (16 K elements of ReLU + dropout at
/// 0.8 ns each), several times the hand-off. Measured on 2 cores (BENCHMARKS.md, "CPU backend on
/// every core"): the quick config's width-128 ops stay serial (Adam over all parameters aside),
/// the paper size's split.
pub const MIN_WORK_PER_BLOCK: usize = 128 * 1024;

/// How many blocks `rows` rows of `work_per_row` each are cut into on the current pool: one per
/// thread at most, none smaller than [`MIN_WORK_PER_BLOCK`] (always at least one).
pub fn block_count(rows: usize, work_per_row: usize) -> usize {
    let by_work = rows.saturating_mul(work_per_row) / MIN_WORK_PER_BLOCK;
    by_work.min(rows).min(rayon::current_num_threads()).max(1)
}

/// Runs `f(first_row, block)` over `out`, (rows, width) row-major, cut into contiguous blocks of
/// whole rows; the blocks run in parallel on the current rayon pool when the work pays for it
/// (see [`block_count`]), else `f(0, out)` runs here.
pub fn for_row_blocks<F>(out: &mut [f32], width: usize, work_per_row: usize, f: F)
where
    F: Fn(usize, &mut [f32]) + Sync,
{
    for_row_blocks_of([out], width, work_per_row, |first, [block]| f(first, block))
}

/// Element-wise form of [`for_row_blocks`]: `f(first, block)` over `out` (n) cut into contiguous
/// blocks, `work_per_element` operations each.
pub fn for_element_blocks<F>(out: &mut [f32], work_per_element: usize, f: F)
where
    F: Fn(usize, &mut [f32]) + Sync,
{
    for_row_blocks(out, 1, work_per_element, f)
}

/// `f(first, len)` over the indices `0..count` cut into contiguous ranges the way
/// [`for_row_blocks`] cuts rows, for outputs that are not one slice (the columns of a matrix).
pub fn for_index_blocks<F>(count: usize, work_per_index: usize, f: F)
where
    F: Fn(usize, usize) + Sync,
{
    if count == 0 {
        return;
    }
    let blocks = block_count(count, work_per_index);
    if blocks == 1 {
        f(0, count);
        return;
    }
    let per_block = count.div_ceil(blocks);
    (0..count.div_ceil(per_block))
        .into_par_iter()
        .for_each(|i| f(i * per_block, per_block.min(count - i * per_block)));
}

/// [`for_row_blocks`] over `N` outputs of the same shape (rows, width), cut at the same rows:
/// `f(first_row, [block of each output])`.
pub fn for_row_blocks_of<const N: usize, F>(
    outs: [&mut [f32]; N],
    width: usize,
    work_per_row: usize,
    f: F,
) where
    F: Fn(usize, [&mut [f32]; N]) + Sync,
{
    let len = outs.first().map_or(0, |o| o.len());
    if width == 0 || len == 0 {
        return;
    }
    assert!(
        outs.iter().all(|o| o.len() == len),
        "outputs cut together must have the same length ({len})"
    );
    assert_eq!(len % width, 0, "a buffer of {len} elements is not made of rows of {width}");
    let rows = len / width;
    let blocks = block_count(rows, work_per_row);
    if blocks == 1 {
        f(0, outs);
        return;
    }
    let rows_per_block = rows.div_ceil(blocks);
    let mut chunks = outs.map(|o| o.chunks_mut(rows_per_block * width));
    let cut: Vec<[&mut [f32]; N]> = (0..rows.div_ceil(rows_per_block))
        .map(|_| std::array::from_fn(|i| chunks[i].next().expect("one chunk per block")))
        .collect();
    cut.into_par_iter().enumerate().for_each(|(i, block)| f(i * rows_per_block, block));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_cover_every_row_once_in_order() {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(3).build().unwrap();
        // 10 rows of 7: enough work for three blocks of 4, 4 and 2 rows.
        let mut out = vec![0.0f32; 70];
        pool.install(|| {
            assert_eq!(block_count(10, MIN_WORK_PER_BLOCK), 3);
            for_row_blocks(&mut out, 7, MIN_WORK_PER_BLOCK, |first, block| {
                for (i, v) in block.iter_mut().enumerate() {
                    *v += (first * 7 + i) as f32;
                }
            })
        });
        let want: Vec<f32> = (0..70).map(|i| i as f32).collect();
        assert_eq!(out, want);
    }

    #[test]
    fn small_work_stays_on_the_calling_thread() {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(4).build().unwrap();
        pool.install(|| {
            assert_eq!(block_count(64, 10), 1);
            assert_eq!(block_count(0, 10), 1);
            let mut out = vec![0.0f32; 64];
            let here = std::thread::current().id();
            for_row_blocks(&mut out, 1, 10, |_, _| assert_eq!(std::thread::current().id(), here));
        });
    }
}
