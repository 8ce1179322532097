//! Residual connections. Forward: `out = branch + skip`. Backward: the gradient reaching a
//! block's input is the one through its branch plus the one through the skip,
//! `dskip = dbranch_in + dout`.
//!
//! # Shapes
//! every slice (n) = (B, H) flattened.

use crate::cpu::par::for_element_blocks;

pub fn residual_forward(branch: &[f32], skip: &[f32], out: &mut [f32]) {
    for_element_blocks(out, 1, |first, out| {
        for (j, o) in out.iter_mut().enumerate() {
            *o = branch[first + j] + skip[first + j];
        }
    });
}

pub fn residual_backward(dbranch_in: &[f32], dout: &[f32], dskip: &mut [f32]) {
    for_element_blocks(dskip, 1, |first, dskip| {
        for (j, d) in dskip.iter_mut().enumerate() {
            *d = dbranch_in[first + j] + dout[first + j];
        }
    });
}
