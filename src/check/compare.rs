//! Comparing one training step of the GPU backend with the CPU reference, tensor by tensor, each
//! with its own tolerance (`|gpu - cpu| <= atol + rtol |cpu|`) and the reason for it.

use crate::backend::AdamHyper;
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
    /// Elements compared with a looser bound than `cmp.tol`, and why (see [`PARAM_TOL`]).
    pub note: Option<String>,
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
/// The exception is an element whose decayed gradient `g + wd p` is itself within the gradient
/// tolerance of 0: its sign is not fixed by the agreement accepted for gradients, so its update may
/// be `+lr` on one backend and `-lr` on the other; such elements, when the two gradients do have
/// opposite signs (rare: counted on the line), are allowed `2 lr` more. See [`param_check`].
pub const PARAM_TOL: Tolerance = Tolerance::new(2e-5, 1e-4);

/// Running statistics are 0.9 old + 0.1 batch statistic of values of order 1: f32 reductions in
/// another order differ by ~1e-7; 1e-5 absolute + 1e-4 relative as in the end-to-end test.
pub const BN_STATE_TOL: Tolerance = Tolerance::new(1e-5, 1e-4);

/// Compares `gpu` with the reference `cpu` after one step from parameters `params0` with `hp`:
/// the four loss terms, then every parameter gradient, every parameter after the step, and every
/// batch norm's running statistics, in layout order. Padding between tensors is not compared (it is
/// 0 on both by construction).
pub fn compare_step(
    case: &str,
    spec: &MlpSpec,
    params0: &[f32],
    hp: &AdamHyper,
    gpu: &StepResult,
    cpu: &StepResult,
) -> Vec<TensorCheck> {
    let mut out = Vec::new();
    let mut push = |tensor: String, shape: Vec<usize>, cmp: Comparison, note: Option<String>| {
        out.push(TensorCheck { case: case.to_string(), tensor, shape, cmp, note });
    };
    let full = |tensor: &str| format!("{case}/{tensor}");
    let (g, c) = (&gpu.losses, &cpu.losses);
    for (name, got, want) in
        [("l_m", g.l_m, c.l_m), ("l_r", g.l_r, c.l_r), ("l", g.l, c.l), ("l_s", g.l_s, c.l_s)]
    {
        push(name.into(), vec![1], compare(&full(name), &[got], &[want], LOSS_TOL), None);
    }
    let layout = spec.param_layout().layout;
    // Slicing past a too-short buffer would panic: a length mismatch is reported instead.
    let slice = |v: &[f32], r: std::ops::Range<usize>| -> Vec<f32> {
        v.get(r).map(<[f32]>::to_vec).unwrap_or_default()
    };
    for t in &layout.tensors {
        let name = format!("grad.{}", t.name);
        let want = slice(&cpu.grads, t.range());
        push(
            name.clone(),
            t.shape.clone(),
            compare(&full(&name), &slice(&gpu.grads, t.range()), &want, grad_tol(&want)),
            None,
        );
    }
    for t in &layout.tensors {
        let name = format!("param.{}", t.name);
        let (grad_gpu, grad_cpu, p0) =
            (slice(&gpu.grads, t.range()), slice(&cpu.grads, t.range()), slice(params0, t.range()));
        let (cmp, loose) = param_check(
            &full(&name),
            &slice(&gpu.params, t.range()),
            &slice(&cpu.params, t.range()),
            &grad_gpu,
            &grad_cpu,
            &p0,
            hp,
        );
        let note = (loose > 0)
            .then(|| format!("{loose} whose g + wd p is ~0 with opposite signs allowed 2 lr"));
        push(name, t.shape.clone(), cmp, note);
    }
    for t in &spec.state_layout().tensors {
        let cmp = compare(
            &full(&t.name),
            &slice(&gpu.bn_state, t.range()),
            &slice(&cpu.bn_state, t.range()),
            BN_STATE_TOL,
        );
        push(t.name.clone(), t.shape.clone(), cmp, None);
    }
    out
}

/// Parameters after one Adam step, `got` against the reference `want`, with [`PARAM_TOL`] except
/// where the sign of the first Adam update is not fixed by the gradients' accepted agreement: the
/// decayed gradients `g + wd p0` of the two backends (`grad_got`, `grad_want`) have different
/// signs and the reference's is within [`grad_tol`] of 0. Those get `2 lr` more absolute tolerance
/// (the update is `+lr` on one side and `-lr` on the other). Elements with the same sign on both
/// sides (e.g. gradients that are exactly 0 on both) stay strict. Returns the comparison and how
/// many elements were loosened.
pub fn param_check(
    name: &str,
    got: &[f32],
    want: &[f32],
    grad_got: &[f32],
    grad_want: &[f32],
    p0: &[f32],
    hp: &AdamHyper,
) -> (Comparison, usize) {
    let gtol = grad_tol(grad_want);
    let wd = hp.weight_decay as f64;
    let undetermined: Vec<bool> = grad_want
        .iter()
        .zip(grad_got)
        .zip(p0)
        .map(|((&gw, &gg), &p)| {
            let (dw, dg) = (gw as f64 + wd * p as f64, gg as f64 + wd * p as f64);
            let straddles = (dw > 0.0) != (dg > 0.0) || (dw < 0.0) != (dg < 0.0);
            straddles && dw.abs() <= gtol.atol + gtol.rtol * (gw as f64).abs()
        })
        .collect();
    let strict = compare(name, got, want, PARAM_TOL);
    if strict.len_mismatch.is_some()
        || undetermined.len() != want.len()
        || grad_got.len() != want.len()
    {
        return (strict, 0);
    }
    // Compare the determined and the undetermined elements apart, then merge: the bounds are
    // per element, `compare` takes one tolerance.
    let pick = |v: &[f32], keep: bool| -> (Vec<usize>, Vec<f32>) {
        v.iter().enumerate().filter(|(i, _)| undetermined[*i] == keep).map(|(i, x)| (i, *x)).unzip()
    };
    let (idx_d, got_d) = pick(got, false);
    let (_, want_d) = pick(want, false);
    let (idx_u, got_u) = pick(got, true);
    let (_, want_u) = pick(want, true);
    let loose_tol = Tolerance::new(PARAM_TOL.atol + 2.0 * hp.lr as f64, PARAM_TOL.rtol);
    let det = compare(name, &got_d, &want_d, PARAM_TOL);
    let und = compare(name, &got_u, &want_u, loose_tol);
    let mut cmp = strict;
    cmp.mismatches = det.mismatches + und.mismatches;
    cmp.first = det
        .first
        .iter()
        .map(|&(i, g, w)| (idx_d[i], g, w))
        .chain(und.first.iter().map(|&(i, g, w)| (idx_u[i], g, w)))
        .take(5)
        .collect();
    if cmp.mismatches > 0 {
        // Point at a real failure, not at a forgiven element.
        let worst = if det.mismatches > 0 {
            det.worst.map(|(i, g, w)| (idx_d[i], g, w))
        } else {
            und.worst.map(|(i, g, w)| (idx_u[i], g, w))
        };
        cmp.worst = worst.or(cmp.worst);
    }
    (cmp, idx_u.len())
}
