//! Residual connections. Forward: `out = branch + skip`. Backward: the gradient reaching a
//! block's input is the one through its branch plus the one through the skip,
//! `dskip = dbranch_in + dout`.
//!
//! # Shapes
//! every slice (n) = (B, H) flattened.

pub fn residual_forward(branch: &[f32], skip: &[f32], out: &mut [f32]) {
    for i in 0..out.len() {
        out[i] = branch[i] + skip[i];
    }
}

pub fn residual_backward(dbranch_in: &[f32], dout: &[f32], dskip: &mut [f32]) {
    for i in 0..dskip.len() {
        dskip[i] = dbranch_in[i] + dout[i];
    }
}
