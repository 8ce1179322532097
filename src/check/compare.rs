//! Comparing one training step of the GPU backend with the CPU reference, tensor by tensor, each
//! with its own tolerance (`|gpu - cpu| <= atol + rtol |cpu|`) and the reason for it.

use crate::loss_config::LossTerms;
use crate::model::MlpSpec;
use crate::tolerance::{compare, Comparison, Tolerance};

/// What one backend holds after one `train_step`.
///
/// # Shapes
/// - `grads`, `params`: flat, `spec.param_layout().layout.total` (padding included)
/// - `bn_state`: flat, `spec.state_layout().total`
#[derive(Debug, Clone, PartialEq)]
pub struct StepResult {
    /// The loss terms of the step.
    pub losses: LossTerms,
    /// The step's gradient (the gradient buffer; Adam reads it and leaves it as it was).
    pub grads: Vec<f32>,
    /// The parameters after the Adam step.
    pub params: Vec<f32>,
    /// Batch-norm running statistics after the step.
    pub bn_state: Vec<f32>,
}

/// One compared tensor of one case.
#[derive(Debug, Clone)]
pub struct TensorCheck {
    /// The case, e.g. `weak_perspective` or `strong`.
    pub case: String,
    /// The tensor: `l_m`, `grad.linear0.weight`, `param.bn0.gamma`, `bn0.running`, ...
    pub tensor: String,
    pub shape: Vec<usize>,
    pub cmp: Comparison,
}

impl TensorCheck {
    pub fn ok(&self) -> bool {
        self.cmp.ok()
    }
}

fn max_abs(v: &[f32]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs() as f64))
}

/// Loss values are means over hundreds of Huber terms of mm / px residuals computed through six
/// f32 layers: 1e-4 relative covers the network's f32 differences (~1e-5 per layer); the 1e-4
/// absolute floor only matters for a term that is ~0 (`l_s` of a batch without targets).
pub const LOSS_TOL: Tolerance = Tolerance::new(1e-4, 1e-4);

/// Gradients pass back through six layers of f32 products, each summed in its own order, and batch
/// norms that rescale: relative errors of ~1e-5 per layer add up, so 1e-3 relative, plus 1e-4 of
/// the tensor's largest entry absolute for entries that are sums of cancelling terms (near zero,
/// where a relative bound means nothing). As in `tests/mlp_matches_cpu.rs`.
pub fn grad_tol(want: &[f32]) -> Tolerance {
    Tolerance::new(1e-4 * max_abs(want), 1e-3)
}

/// Parameters after one Adam step from identical values: Adam's first step is
/// `lr g / (|g| + eps)`, about `lr sign(g)` whatever the gradient's error, so the parameters
/// agree to f32 rounding of the update (~1e-7); 2e-5 absolute + 1e-4 relative, as in
/// `tests/train_step_matches_cpu.rs`, leaves a margin and still sees a wrong sign (2 lr = 1e-3).
pub const PARAM_TOL: Tolerance = Tolerance::new(2e-5, 1e-4);

/// Running statistics are 0.9 old + 0.1 batch statistic of values of order 1: f32 reductions in
/// another order differ by ~1e-7; 1e-5 absolute + 1e-4 relative as in the end-to-end test.
pub const BN_STATE_TOL: Tolerance = Tolerance::new(1e-5, 1e-4);

/// Compares `gpu` with the reference `cpu`: the four loss terms, then every parameter gradient,
/// every parameter after the step, and every batch norm's running statistics, in layout order.
/// Padding between tensors is not compared (it is 0 on both by construction).
pub fn compare_step(case: &str, spec: &MlpSpec, gpu: &StepResult, cpu: &StepResult) -> Vec<TensorCheck> {
    let mut out = Vec::new();
    let mut push = |tensor: String, shape: Vec<usize>, got: &[f32], want: &[f32], tol: Tolerance| {
        let cmp = compare(&format!("{case}/{tensor}"), got, want, tol);
        out.push(TensorCheck { case: case.to_string(), tensor, shape, cmp });
    };
    let (g, c) = (&gpu.losses, &cpu.losses);
    for (name, got, want) in [("l_m", g.l_m, c.l_m), ("l_r", g.l_r, c.l_r), ("l", g.l, c.l), ("l_s", g.l_s, c.l_s)] {
        push(name.into(), vec![1], &[got], &[want], LOSS_TOL);
    }
    let layout = spec.param_layout().layout;
    // Slicing past a too-short buffer would panic: a length mismatch is reported instead.
    let slice = |v: &'_ [f32], r: std::ops::Range<usize>| -> Vec<f32> { v.get(r).map(<[f32]>::to_vec).unwrap_or_default() };
    for t in &layout.tensors {
        let want = slice(&cpu.grads, t.range());
        push(format!("grad.{}", t.name), t.shape.clone(), &slice(&gpu.grads, t.range()), &want, grad_tol(&want));
    }
    for t in &layout.tensors {
        push(format!("param.{}", t.name), t.shape.clone(), &slice(&gpu.params, t.range()), &slice(&cpu.params, t.range()), PARAM_TOL);
    }
    for t in &spec.state_layout().tensors {
        push(t.name.clone(), t.shape.clone(), &slice(&gpu.bn_state, t.range()), &slice(&cpu.bn_state, t.range()), BN_STATE_TOL);
    }
    out
}
