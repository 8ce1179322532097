//! ReLU fused with inverted dropout: `y = relu(x) keep / (1 - p)`, where `keep` comes from
//! [`crate::model::dropout_hash`] of (seed, step, layer, element), the same hash the GPU computes.
//! Backward: `dx = dy [x > 0] keep / (1 - p)`. `mask = None` is evaluation: no dropout.
//!
//! # Shapes
//! x, y, dy, dx (n) = (B, H) flattened.

use crate::cpu::par::for_element_blocks;
use crate::model::dropout_hash;

/// Operations per element, for [`for_element_blocks`]'s threshold: the dropout hash dominates.
const WORK_PER_ELEMENT: usize = 8;

/// Which elements dropout keeps, and the scale of kept ones.
#[derive(Debug, Clone, Copy)]
pub struct DropoutMask {
    pub seed: u32,
    pub step: u32,
    pub layer: u32,
    /// Dropped when hash < threshold (`model::dropout_threshold(p)`).
    pub threshold: u32,
    /// `model::dropout_scale(p)`.
    pub scale: f32,
}

impl DropoutMask {
    /// The multiplier of element `i`: `scale` if kept, 0 if dropped.
    pub fn factor(&self, i: usize) -> f32 {
        if dropout_hash(self.seed, self.step, self.layer, i as u32) < self.threshold {
            0.0
        } else {
            self.scale
        }
    }
}

pub fn relu_dropout_forward(x: &[f32], mask: Option<&DropoutMask>, y: &mut [f32]) {
    assert_eq!(x.len(), y.len());
    for_element_blocks(y, WORK_PER_ELEMENT, |first, y| {
        for (j, y) in y.iter_mut().enumerate() {
            let i = first + j;
            let k = mask.map_or(1.0, |m| m.factor(i));
            *y = x[i].max(0.0) * k;
        }
    });
}

pub fn relu_dropout_backward(x: &[f32], dy: &[f32], mask: Option<&DropoutMask>, dx: &mut [f32]) {
    assert_eq!(x.len(), dx.len());
    for_element_blocks(dx, WORK_PER_ELEMENT, |first, dx| {
        for (j, dx) in dx.iter_mut().enumerate() {
            let i = first + j;
            let k = mask.map_or(1.0, |m| m.factor(i));
            // Both sides computed, then chosen: a select rather than a branch around the hash,
            // so the loop vectorises.
            let through = dy[i] * k;
            *dx = if x[i] > 0.0 { through } else { 0.0 };
        }
    });
}
