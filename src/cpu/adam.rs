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

/// One step; `t` is the 1-based step count after this step.
pub fn adam_step(hp: &AdamHyper, t: u32, params: &mut [f32], grads: &[f32], m: &mut [f32], v: &mut [f32]) {
    let (bc1, bc2) = hp.bias_corrections(t);
    for i in 0..params.len() {
        let g = grads[i] + hp.weight_decay * params[i];
        m[i] = hp.beta1 * m[i] + (1.0 - hp.beta1) * g;
        v[i] = hp.beta2 * v[i] + (1.0 - hp.beta2) * g * g;
        params[i] -= hp.lr * (m[i] / bc1) / ((v[i] / bc2).sqrt() + hp.eps);
    }
}
