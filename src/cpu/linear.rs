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

use crate::cpu::par::{for_element_blocks, for_index_blocks, for_row_blocks};

/// `C (m, n) = A (m, k) B (k, n)` with arbitrary row / column strides of A and B (in elements),
/// C row-major, in blocks on the current rayon pool.
///
/// Each block packs its part of one operand and the whole other one, so the cut goes along the
/// longer side of C: with 128 rows and 1024 columns (a forward at the paper's size) cutting rows
/// would pack the 1024 x 1024 weight once per block; cutting columns packs it once in all.
#[allow(clippy::too_many_arguments)]
fn gemm(
    m: usize,
    k: usize,
    n: usize,
    a: &[f32],
    a_rs: usize,
    a_cs: usize,
    b: &[f32],
    b_rs: usize,
    b_cs: usize,
    c: &mut [f32],
) {
    let c = &mut c[..m * n];
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        c.fill(0.0);
        return;
    }
    // SAFETY (both arms): the strides and sizes describe sub-matrices of `a`, `b` and `c`, whose
    // lengths the callers assert; the blocks of C are disjoint (rows, or columns, of one block
    // each), so no element is written by two threads.
    if m >= n {
        for_row_blocks(c, n, (k * n).div_ceil(FMAS_PER_WORK), |first, block| unsafe {
            sgemm(
                block.len() / n,
                k,
                n,
                a.as_ptr().add(first * a_rs),
                a_rs,
                a_cs,
                b.as_ptr(),
                b_rs,
                b_cs,
                block.as_mut_ptr(),
                n,
            )
        });
    } else {
        let out = SharedOut(c.as_mut_ptr());
        for_index_blocks(n, (k * m).div_ceil(FMAS_PER_WORK), |first, cols| unsafe {
            sgemm(
                m,
                k,
                cols,
                a.as_ptr(),
                a_rs,
                a_cs,
                b.as_ptr().add(first * b_cs),
                b_rs,
                b_cs,
                out.at(first),
                n,
            )
        });
    }
}

/// Multiply-adds per unit of [`crate::cpu::par`] work: `sgemm` does about 30 G multiply-adds/s
/// on one core here, some 25 times one element of ReLU + dropout (0.8 ns); 8 rather than 25
/// because each block also packs the operand it shares with the others again.
const FMAS_PER_WORK: usize = 8;

/// C's first element, shared by the column blocks of [`gemm`]; each writes only its own columns.
struct SharedOut(*mut f32);
// SAFETY: the blocks write disjoint elements through it, and `gemm` waits for all of them.
unsafe impl Sync for SharedOut {}

impl SharedOut {
    /// Element `i` of C's first row (a method, so that closures capture the `Sync` wrapper).
    fn at(&self, i: usize) -> *mut f32 {
        self.0.wrapping_add(i)
    }
}

/// One `sgemm` call on this thread: `C (m, n) = A (m, k) B (k, n)`, C with row stride `c_rs`.
#[allow(clippy::too_many_arguments)]
unsafe fn sgemm(
    m: usize,
    k: usize,
    n: usize,
    a: *const f32,
    a_rs: usize,
    a_cs: usize,
    b: *const f32,
    b_rs: usize,
    b_cs: usize,
    c: *mut f32,
    c_rs: usize,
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
        1,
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
pub fn linear_backward_input(
    dy: &[f32],
    w: &[f32],
    rows: usize,
    in_dim: usize,
    out_dim: usize,
    dx: &mut [f32],
) {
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
