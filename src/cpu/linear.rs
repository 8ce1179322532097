//! Linear layer `Y = X W^T + b`.
//!
//! # Shapes
//! x (B, in), w (out, in) row-major, b (out), y (B, out); gradients the same as their tensors.
//! The products go through `matrixmultiply::sgemm`, a real CPU GEMM, so the CPU backend is a usable
//! fallback and an honest yardstick for the GPU kernels; the strides below spell out each product.
//! Each product runs on the backend's threads as blocks of rows or of columns of its output
//! ([`crate::cpu::par`]): every element is still one `sgemm` dot product over the whole inner
//! dimension, so the thread count does not change a bit. (`matrixmultiply`'s own `threading`
//! feature takes its thread count from the `MATMUL_NUM_THREADS` environment variable only, so it
//! could not honour `[train] threads`.)
//!
//! The forward and `dx` are computed transposed (`Y^T = W X^T`, `dX^T = W^T dY^T`), the weight
//! as the product's left operand and the batch's rows as its columns: `sgemm` packs its left
//! operand in small blocks that stay in the caches while the whole right one is swept, so the
//! 1024 x 1024 weight is streamed once in cache-sized pieces instead of being packed whole and
//! swept by every block of rows (12 % and 9 % less time at the paper's size, BENCHMARKS.md).
//! An element is the same sum in the same order either way, so the bits do not change.

use crate::cpu::par::{for_element_blocks, for_index_blocks, for_row_blocks};

/// `C (m, n) = A (m, k) B (k, n)` with arbitrary row / column strides of A, B and C (in
/// elements), in blocks on the current rayon pool.
///
/// Each block packs its part of one operand and the whole other one, so the cut goes along the
/// longer side of C: with 1024 rows and 128 columns (a forward at the paper's size, transposed)
/// cutting columns would pack the 1024 x 1024 weight once per block; cutting rows packs it once
/// in all.
fn gemm(
    m: usize,
    k: usize,
    n: usize,
    (a, a_rs, a_cs): (&[f32], usize, usize),
    (b, b_rs, b_cs): (&[f32], usize, usize),
    (c, c_rs, c_cs): (&mut [f32], usize, usize),
) {
    if m == 0 || n == 0 {
        return;
    }
    assert!(c.len() > (m - 1) * c_rs + (n - 1) * c_cs, "C ({m}, {n}) does not fit its buffer");
    if k == 0 {
        for i in 0..m {
            for j in 0..n {
                c[i * c_rs + j * c_cs] = 0.0;
            }
        }
        return;
    }
    let out = SharedOut(c.as_mut_ptr());
    // SAFETY (both arms): the strides and sizes describe sub-matrices of `a`, `b` and `c`, whose
    // lengths the callers assert; the blocks of C are disjoint (rows, or columns, of one block
    // each), so no element is written by two threads.
    if m >= n {
        for_index_blocks(m, (k * n).div_ceil(FMAS_PER_WORK), |first, rows| unsafe {
            sgemm(
                rows,
                k,
                n,
                (a.as_ptr().add(first * a_rs), a_rs, a_cs),
                (b.as_ptr(), b_rs, b_cs),
                (out.at(first * c_rs), c_rs, c_cs),
            )
        });
    } else {
        for_index_blocks(n, (k * m).div_ceil(FMAS_PER_WORK), |first, cols| unsafe {
            sgemm(
                m,
                k,
                cols,
                (a.as_ptr(), a_rs, a_cs),
                (b.as_ptr().add(first * b_cs), b_rs, b_cs),
                (out.at(first * c_cs), c_rs, c_cs),
            )
        });
    }
}

/// Multiply-adds per unit of [`crate::cpu::par`] work: `sgemm` does about 30 G multiply-adds/s
/// on one core here, some 25 times one element of ReLU + dropout (0.8 ns); 8 rather than 25
/// because each block also packs the operand it shares with the others again.
const FMAS_PER_WORK: usize = 8;

/// C's first element, shared by the blocks of [`gemm`]; each writes only its own rows or columns.
struct SharedOut(*mut f32);
// SAFETY: the blocks write disjoint elements through it, and `gemm` waits for all of them.
unsafe impl Sync for SharedOut {}

impl SharedOut {
    /// The element `i` places after C's first (a method, so that closures capture the `Sync`
    /// wrapper).
    fn at(&self, i: usize) -> *mut f32 {
        self.0.wrapping_add(i)
    }
}

/// One `sgemm` call on this thread: `C (m, n) = A (m, k) B (k, n)`, each given by its first
/// element and its row and column strides.
unsafe fn sgemm(
    m: usize,
    k: usize,
    n: usize,
    (a, a_rs, a_cs): (*const f32, usize, usize),
    (b, b_rs, b_cs): (*const f32, usize, usize),
    (c, c_rs, c_cs): (*mut f32, usize, usize),
) {
    matrixmultiply::sgemm(
        m,
        k,
        n,
        1.0,
        a,
        a_rs as isize,
        a_cs as isize,
        b,
        b_rs as isize,
        b_cs as isize,
        0.0,
        c,
        c_rs as isize,
        c_cs as isize,
    );
}

/// y = x w^T + b  (no bias: `b = None`)
pub fn linear_forward(
    x: &[f32],
    w: &[f32],
    b: Option<&[f32]>,
    rows: usize,
    in_dim: usize,
    out_dim: usize,
    y: &mut [f32],
) {
    assert!(x.len() >= rows * in_dim && w.len() == out_dim * in_dim && y.len() >= rows * out_dim);
    // Y^T (out, rows) = W X^T: A = w (out, in): strides (in, 1); B(i, r) = x[r, i]: strides
    // (1, in); C(o, r) = y[r, o]: strides (1, out)
    gemm(out_dim, in_dim, rows, (w, in_dim, 1), (x, 1, in_dim), (y, 1, out_dim));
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
pub fn linear_backward_input(
    dy: &[f32],
    w: &[f32],
    rows: usize,
    in_dim: usize,
    out_dim: usize,
    dx: &mut [f32],
) {
    assert!(dy.len() >= rows * out_dim && w.len() == out_dim * in_dim && dx.len() >= rows * in_dim);
    // dX^T (in, rows) = W^T dY^T: A(i, o) = w[o, i]: strides (1, in); B(o, r) = dy[r, o]:
    // strides (1, out); C(i, r) = dx[r, i]: strides (1, in)
    gemm(in_dim, out_dim, rows, (w, 1, in_dim), (dy, 1, out_dim), (dx, 1, in_dim));
}

/// dw = dy^T x,  db = sum over rows of dy  (no bias: `db = None`)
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
    // A(o, r) = dy[r, o]: strides (1, out); B = x (rows, in): strides (in, 1); C = dw (out, in)
    gemm(out_dim, rows, in_dim, (dy, 1, out_dim), (x, in_dim, 1), (dw, in_dim, 1));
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
