//! Adam with L2 weight decay added to the gradient (PyTorch `Adam(weight_decay=...)` semantics)
//! and bias correction, over the flat parameter buffer:
//! ```text
//! g = grad + wd p;  m = b1 m + (1 - b1) g;  v = b2 v + (1 - b2) g^2
//! p -= lr (m / (1 - b1^t)) / (sqrt(v / (1 - b2^t)) + eps)
//! ```
//!
//! # Shapes
//! params, grads, m, v (n).

use crate::backend::AdamHyper;
use crate::cpu::par::for_row_blocks_of;

/// One step; `t` is the 1-based step count after this step.
pub fn adam_step(
    hp: &AdamHyper,
    t: u32,
    params: &mut [f32],
    grads: &[f32],
    m: &mut [f32],
    v: &mut [f32],
) {
    let (bc1, bc2) = hp.bias_corrections(t);
    // Each element on its own: blocks of elements on the backend's threads (about 10 operations each).
    for_row_blocks_of([params, m, v], 1, 10, |first, [params, m, v]| {
        for i in 0..params.len() {
            let g = grads[first + i] + hp.weight_decay * params[i];
            m[i] = hp.beta1 * m[i] + (1.0 - hp.beta1) * g;
            v[i] = hp.beta2 * v[i] + (1.0 - hp.beta2) * g * g;
            params[i] -= hp.lr * (m[i] / bc1) / ((v[i] / bc2).sqrt() + hp.eps);
        }
    });
}
