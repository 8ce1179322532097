//! Linear layer `Y = X W^T + b`.
//!
//! # Shapes
//! x (B, in), w (out, in) row-major, b (out), y (B, out); gradients the same as their tensors.
//! The products go through `matrixmultiply::sgemm`, a real CPU GEMM, so the CPU backend is a usable
//! fallback and an honest yardstick for the GPU kernels; the strides below spell out each product.
//! Each product runs on the backend's threads as blocks of whole rows of its output
//! ([`crate::cpu::par`]): every element is still one `sgemm` dot product over the whole inner
//! dimension, so the thread count does not change a bit. (`matrixmultiply`'s own `threading`
//! feature takes its thread count from the `MATMUL_NUM_THREADS` environment variable only, so it
//! could not honour `[train] threads`.)

use crate::cpu::par::{for_element_blocks, for_row_blocks};

/// `C (m, n) = A (m, k) B (k, n)` with arbitrary row / column strides (in elements), in blocks of
/// rows of C on the current rayon pool.
#[allow(clippy::too_many_arguments)]
fn gemm(m: usize, k: usize, n: usize, a: &[f32], a_rs: usize, a_cs: usize, b: &[f32], b_rs: usize, b_cs: usize, c: &mut [f32]) {
    for_row_blocks(&mut c[..m * n], n, k * n, |first, block| {
        let rows = block.len() / n.max(1);
        // The block's A starts `first` rows down; the last element it reads is within `a` as for
        // the whole product.
        gemm_serial(rows, k, n, &a[first * a_rs..], a_rs, a_cs, b, b_rs, b_cs, block);
    });
}

/// One `sgemm` call on this thread: `C (m, n) = A (m, k) B (k, n)`.
#[allow(clippy::too_many_arguments)]
fn gemm_serial(m: usize, k: usize, n: usize, a: &[f32], a_rs: usize, a_cs: usize, b: &[f32], b_rs: usize, b_cs: usize, c: &mut [f32]) {
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        c[..m * n].fill(0.0);
        return;
    }
    // SAFETY: the strides and sizes describe sub-slices of `a`, `b` and `c`, checked by the
    // callers' assertions on the slice lengths.
    unsafe {
        matrixmultiply::sgemm(
            m, k, n, 1.0,
            a.as_ptr(), a_rs as isize, a_cs as isize,
            b.as_ptr(), b_rs as isize, b_cs as isize,
            0.0,
            c.as_mut_ptr(), n as isize, 1,
        );
    }
}

/// y = x w^T + b  (no bias: `b = None`)
pub fn linear_forward(x: &[f32], w: &[f32], b: Option<&[f32]>, rows: usize, in_dim: usize, out_dim: usize, y: &mut [f32]) {
    assert!(x.len() >= rows * in_dim && w.len() == out_dim * in_dim && y.len() >= rows * out_dim);
    // A = x (rows, in): strides (in, 1); B(i, o) = w[o, i]: strides (1, in)
    gemm(rows, in_dim, out_dim, x, in_dim, 1, w, 1, in_dim, y);
    let Some(b) = b else { return };
    assert_eq!(b.len(), out_dim);
    for_row_blocks(&mut y[..rows * out_dim], out_dim, out_dim, |_, block| {
        for row in block.chunks_exact_mut(out_dim) {
            for o in 0..out_dim {
                row[o] += b[o];
            }
        }
    });
}

/// dx = dy w
pub fn linear_backward_input(dy: &[f32], w: &[f32], rows: usize, in_dim: usize, out_dim: usize, dx: &mut [f32]) {
    assert!(dy.len() >= rows * out_dim && w.len() == out_dim * in_dim && dx.len() >= rows * in_dim);
    gemm(rows, out_dim, in_dim, dy, out_dim, 1, w, in_dim, 1, dx);
}

/// dw = dy^T x,  db = sum over rows of dy  (no bias: `db = None`)
#[allow(clippy::too_many_arguments)]
pub fn linear_backward_params(
    dy: &[f32],
    x: &[f32],
    rows: usize,
    in_dim: usize,
    out_dim: usize,
    dw: &mut [f32],
    db: Option<&mut [f32]>,
) {
    assert!(dy.len() >= rows * out_dim && x.len() >= rows * in_dim && dw.len() == out_dim * in_dim);
    // A(o, r) = dy[r, o]: strides (1, out); B = x (rows, in): strides (in, 1)
    gemm(out_dim, rows, in_dim, dy, 1, out_dim, x, in_dim, 1, dw);
    let Some(db) = db else { return };
    assert_eq!(db.len(), out_dim);
    // Blocks of outputs o, each summed over the rows in order: the same sum on any thread count.
    for_element_blocks(db, rows, |first, block| {
        block.fill(0.0);
        for r in 0..rows {
            for (j, d) in block.iter_mut().enumerate() {
                *d += dy[r * out_dim + first + j];
            }
        }
    });
}
