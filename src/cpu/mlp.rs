//! The whole network on the CPU: forward and backward composed from the per-op functions, and the
//! [`Backend`] implementation. This is the specification the GPU backend is tested against.

use std::collections::HashMap;
use std::sync::Arc;

use crate::backend::{
    check_input, check_new, check_row_mask, AdamHyper, Backend, CallOrder, Mode, OutputStats,
    StepParts,
};
use crate::cpu::activation::{relu_dropout_backward, relu_dropout_forward, DropoutMask};
use crate::cpu::adam::adam_step;
use crate::cpu::batchnorm::{
    batchnorm_backward, batchnorm_backward_frozen, batchnorm_forward_eval,
    batchnorm_forward_frozen, batchnorm_forward_train, Affine, BatchNorm, BnGrads, Normalised,
};
use crate::cpu::linear::{linear_backward_input, linear_backward_params, linear_forward};
use crate::cpu::loss_step::loss_forward_backward;
use crate::cpu::residual::{residual_backward, residual_forward};
use crate::cpu::spare::Spare;
use crate::data::batching::batch::Batch;
use crate::error::Result;
use crate::loss_config::{LossConfig, LossTerms};
use crate::model::{
    check_len, dropout_scale, dropout_threshold, Act, BackwardStep, Grad, Layout, MlpSpec,
    ParamLayout,
};
use crate::threads;

/// What the training forward keeps for the backward pass, per layer `l` with a batch norm.
///
/// # Shapes
/// input (B, in); z[l] (B, out_l) linear outputs (z[last] is the network output); xhat[l], y[l],
/// a[l] (B, H) normalised, batch-norm output, ReLU + dropout output; stats[l] (2, H);
/// hsum[k] (B, H) the output of residual block k; row_mask (B) of a training pass (None: every
/// row real).
#[derive(Default)]
struct Activations {
    rows: usize,
    train: Option<(u32, u32)>,
    row_mask: Option<Vec<f32>>,
    input: Vec<f32>,
    z: Vec<Vec<f32>>,
    xhat: Vec<Vec<f32>>,
    y: Vec<Vec<f32>>,
    a: Vec<Vec<f32>>,
    stats: Vec<Vec<f32>>,
    hsum: Vec<Vec<f32>>,
}

impl Activations {
    /// Every buffer, for the next step to reuse.
    fn into_buffers(self) -> impl Iterator<Item = Vec<f32>> {
        let lists = [self.z, self.xhat, self.y, self.a, self.stats, self.hsum];
        let single = [Some(self.input), self.row_mask].into_iter().flatten();
        single.chain(lists.into_iter().flatten())
    }
}

pub struct CpuBackend {
    spec: MlpSpec,
    pl: ParamLayout,
    sl: Layout,
    max_rows: usize,
    params: Vec<f32>,
    grads: Vec<f32>,
    state: Vec<f32>,
    m: Vec<f32>,
    v: Vec<f32>,
    t: u32,
    acts: Activations,
    spare: Spare,
    out_stats: OutputStats,
    last_losses: LossTerms,
    order: CallOrder,
    /// Training-mode batch norm normalises with the running statistics and keeps them
    /// ([`Backend::set_frozen_batchnorm`]).
    frozen_bn: bool,
    /// The threads a training step and a prediction run on ([`crate::cpu::par`] splits ops over
    /// them); its size never changes a result.
    pool: Arc<rayon::ThreadPool>,
}

impl CpuBackend {
    /// A backend for batches of up to `max_rows` samples, parameters from `seed`, on every core.
    pub fn new(spec: &MlpSpec, max_rows: usize, seed: u64) -> Result<Self> {
        Self::with_threads(spec, max_rows, seed, 0)
    }

    /// [`CpuBackend::new`] on `threads` threads (0: every core; see [`crate::threads`]).
    pub fn with_threads(
        spec: &MlpSpec,
        max_rows: usize,
        seed: u64,
        threads: usize,
    ) -> Result<Self> {
        check_new(spec, max_rows)?;
        let pl = spec.param_layout();
        let n = pl.layout.total;
        Ok(CpuBackend {
            spec: spec.clone(),
            sl: spec.state_layout(),
            max_rows,
            params: spec.init_params(seed),
            grads: vec![0.0; n],
            state: spec.init_state(),
            m: vec![0.0; n],
            v: vec![0.0; n],
            t: 0,
            pl,
            acts: Activations::default(),
            spare: Spare::default(),
            out_stats: OutputStats::default(),
            last_losses: LossTerms::default(),
            order: CallOrder::default(),
            frozen_bn: false,
            pool: threads::pool(threads)?,
        })
    }

    /// Which ReLU inputs of the last forward were positive, every layer in order: the piece of
    /// the piecewise-smooth network a finite-difference check is on. A test hook: only with the
    /// `test-hooks` feature.
    #[cfg(feature = "test-hooks")]
    pub fn relu_pattern(&self) -> Vec<bool> {
        self.acts.y.iter().flat_map(|y| y.iter().map(|v| *v > 0.0)).collect()
    }

    fn mask(&self, l: usize) -> Option<DropoutMask> {
        let (seed, step) = self.acts.train?;
        Some(DropoutMask {
            seed,
            step,
            layer: l as u32,
            threshold: dropout_threshold(self.spec.dropout),
            scale: dropout_scale(self.spec.dropout),
        })
    }

    /// A forward tensor by its role in the wiring (`model::Act`).
    fn act(&self, act: Act) -> &[f32] {
        match act {
            Act::Input => &self.acts.input,
            Act::A(l) => &self.acts.a[l],
            Act::BlockOut(k) => &self.acts.hsum[k],
        }
    }
}

impl Backend for CpuBackend {
    fn name(&self) -> String {
        "cpu".into()
    }
    fn spec(&self) -> &MlpSpec {
        &self.spec
    }
    fn max_rows(&self) -> usize {
        self.max_rows
    }

    fn set_params(&mut self, params: &[f32]) -> Result<()> {
        check_len("params", params.len(), self.pl.layout.total)?;
        self.params.copy_from_slice(params);
        Ok(())
    }
    fn params(&self) -> Result<Vec<f32>> {
        Ok(self.params.clone())
    }
    fn set_bn_state(&mut self, state: &[f32]) -> Result<()> {
        check_len("bn_state", state.len(), self.sl.total)?;
        self.state.copy_from_slice(state);
        Ok(())
    }
    fn bn_state(&self) -> Result<Vec<f32>> {
        Ok(self.state.clone())
    }
    fn set_adam_state(&mut self, m: &[f32], v: &[f32], t: u32) -> Result<()> {
        check_len("adam.m", m.len(), self.pl.layout.total)?;
        check_len("adam.v", v.len(), self.pl.layout.total)?;
        self.m.copy_from_slice(m);
        self.v.copy_from_slice(v);
        self.t = t;
        Ok(())
    }
    fn adam_state(&self) -> Result<(Vec<f32>, Vec<f32>, u32)> {
        Ok((self.m.clone(), self.v.clone(), self.t))
    }

    fn set_frozen_batchnorm(&mut self, frozen: bool) {
        self.frozen_bn = frozen;
    }

    fn set_output_stats(&mut self, mu: &[f32], sigma: &[f32]) -> Result<()> {
        self.out_stats.set(&self.spec, mu, sigma, &mut self.order)
    }

    fn train_step(
        &mut self,
        batch: &Batch,
        loss: &LossConfig,
        hp: &AdamHyper,
        seed: u32,
        step: u32,
    ) -> Result<()> {
        let pool = self.pool.clone();
        pool.install(|| self.train_step_here(batch, loss, hp, seed, step))
    }

    fn last_losses(&self) -> Result<LossTerms> {
        self.order.check_last_losses()?;
        Ok(self.last_losses)
    }

    fn predict(&mut self, input: &[f32], rows: usize) -> Result<Vec<f32>> {
        let pool = self.pool.clone();
        pool.install(|| {
            self.forward(input, rows, Mode::Eval)?;
            self.output()
        })
    }
}

impl StepParts for CpuBackend {
    fn forward_masked(
        &mut self,
        input: &[f32],
        rows: usize,
        mode: Mode,
        row_mask: Option<&[f32]>,
    ) -> Result<()> {
        check_input(&self.spec, self.max_rows, input, rows)?;
        if let Some(m) = row_mask {
            check_row_mask(m, rows)?;
        }
        let spec = self.spec.clone();
        let hd = spec.hidden;
        let mut spare = std::mem::take(&mut self.spare);
        spare.give(std::mem::take(&mut self.acts).into_buffers());
        let p = &self.params;
        let t = &self.pl.layout.tensors;
        self.acts = Activations {
            rows,
            train: match mode {
                Mode::Train { seed, step } => Some((seed, step)),
                Mode::Eval => None,
            },
            row_mask: row_mask.filter(|_| mode != Mode::Eval).map(|m| spare.copy(m)),
            input: spare.copy(input),
            ..Default::default()
        };
        self.order.ran_forward(mode);
        let wiring = spec.forward_steps();
        for step in &wiring {
            let l = step.layer;
            let lin = self.pl.linears[l];
            let mut z = spare.take(rows * lin.out_dim);
            let bias = lin.bias.map(|b| &p[t[b].range()]);
            linear_forward(
                self.act(step.input),
                &p[t[lin.weight].range()],
                bias,
                rows,
                lin.in_dim,
                lin.out_dim,
                &mut z,
            );
            self.acts.z.push(z);
            if !step.batchnorm {
                continue;
            }
            let t_bn = self.pl.batchnorms[l];
            let affine =
                Affine { gamma: &p[t[t_bn.gamma].range()], beta: &p[t[t_bn.beta].range()] };
            let running = &mut self.state[self.sl.tensors[l].range()];
            let (mut y, mut xhat, mut stats) =
                (spare.take(rows * hd), spare.take(rows * hd), spare.take(2 * hd));
            let (z, row_mask) = (&self.acts.z[l], self.acts.row_mask.as_deref());
            let bn = BatchNorm::new(rows, hd);
            let out = Normalised { y: &mut y, xhat: &mut xhat, stats: &mut stats };
            match mode {
                Mode::Train { .. } if self.frozen_bn => {
                    batchnorm_forward_frozen(bn, z, affine, running, out)
                }
                Mode::Train { .. } => {
                    batchnorm_forward_train(bn, z, row_mask, affine, out, running)
                }
                Mode::Eval => batchnorm_forward_eval(bn, z, affine, running, &mut y),
            }
            let mut a = spare.take(rows * hd);
            relu_dropout_forward(&y, self.mask(l).as_ref(), &mut a);
            self.acts.y.push(y);
            self.acts.xhat.push(xhat);
            self.acts.stats.push(stats);
            self.acts.a.push(a);
            if let Some(end) = step.block_end {
                // h_{k+1} = a_l + h_k
                let mut out = spare.take(rows * hd);
                residual_forward(&self.acts.a[l], self.act(end.skip), &mut out);
                self.acts.hsum.push(out);
            }
        }
        self.spare = spare;
        Ok(())
    }

    fn output(&self) -> Result<Vec<f32>> {
        self.order.check_output()?;
        Ok(self.acts.z.last().cloned().expect("a forward pass ran"))
    }

    fn backward(&mut self, dout: &[f32]) -> Result<()> {
        self.order.check_backward()?;
        let rows = self.acts.rows;
        let spec = self.spec.clone();
        check_len("dout", dout.len(), rows * spec.out_dim())?;
        let hd = spec.hidden;
        let wiring = spec.forward_steps();
        let t = self.pl.layout.tensors.clone();
        // Not cleared: every parameter's gradient is written whole, once, by the step below that
        // makes it (nothing accumulates into it); clearing the 4.3 M of the paper's size cost
        // about a millisecond a step.
        let mut grads = std::mem::take(&mut self.grads);
        let mut spare = std::mem::take(&mut self.spare);

        // Linear layer l: parameter gradients from dz, and (where asked) the gradient of its input.
        let linear_back = |this: &Self,
                           spare: &mut Spare,
                           grads: &mut [f32],
                           l: usize,
                           dz: &[f32],
                           with_dx: bool|
         -> Option<Vec<f32>> {
            let lin = this.pl.linears[l];
            let wr = t[lin.weight].range();
            let (dw, db) = match lin.bias {
                Some(b) => {
                    let (dw, db) = split_two(grads, wr, t[b].range());
                    (dw, Some(db))
                }
                None => (&mut grads[wr], None),
            };
            linear_backward_params(
                dz,
                this.act(wiring[l].input),
                rows,
                lin.in_dim,
                lin.out_dim,
                dw,
                db,
            );
            with_dx.then(|| {
                let mut dx = spare.take(rows * lin.in_dim);
                linear_backward_input(
                    dz,
                    &this.params[t[lin.weight].range()],
                    rows,
                    lin.in_dim,
                    lin.out_dim,
                    &mut dx,
                );
                dx
            })
        };
        // ReLU + dropout, then batch norm, of layer l: from the gradient of a[l] to that of z[l].
        let act_bn_back =
            |this: &Self, spare: &mut Spare, grads: &mut [f32], l: usize, da: &[f32]| {
                let mut dy = spare.take(rows * hd);
                relu_dropout_backward(&this.acts.y[l], da, this.mask(l).as_ref(), &mut dy);
                let bn = this.pl.batchnorms[l];
                let (dgamma, dbeta) = split_two(grads, t[bn.gamma].range(), t[bn.beta].range());
                let mut dz = spare.take(rows * hd);
                let (xhat, gamma, stats) =
                    (&this.acts.xhat[l], &this.params[t[bn.gamma].range()], &this.acts.stats[l]);
                let (bn, out) = (BatchNorm::new(rows, hd), BnGrads { dx: &mut dz, dgamma, dbeta });
                if this.frozen_bn {
                    batchnorm_backward_frozen(bn, &dy, xhat, gamma, stats, out);
                } else {
                    let row_mask = this.acts.row_mask.as_deref();
                    batchnorm_backward(bn, &dy, row_mask, xhat, gamma, stats, out);
                }
                spare.give([dy]);
                dz
            };

        // The gradients by their role in the wiring, each written once by the step that makes it.
        let mut g: HashMap<Grad, Vec<f32>> = HashMap::from([(Grad::Out, spare.copy(dout))]);
        for step in spec.backward_steps() {
            match step {
                BackwardStep::Linear { layer, dz, dx } => {
                    let d = linear_back(self, &mut spare, &mut grads, layer, &g[&dz], dx.is_some());
                    if let Some(d) = d {
                        g.insert(dx.expect("asked for"), d);
                    }
                }
                BackwardStep::ActBatchnorm { layer, da, dz } => {
                    let d = act_bn_back(self, &mut spare, &mut grads, layer, &g[&da]);
                    g.insert(dz, d);
                }
                BackwardStep::Residual { dbranch, dh, dskip, .. } => {
                    let mut d = spare.take(rows * hd);
                    residual_backward(&g[&dbranch], &g[&dh], &mut d);
                    g.insert(dskip, d);
                }
            }
        }
        self.grads = grads;
        spare.give(g.into_values());
        self.spare = spare;
        Ok(())
    }

    fn grads(&self) -> Result<Vec<f32>> {
        Ok(self.grads.clone())
    }

    fn adam_step(&mut self, hp: &AdamHyper) -> Result<()> {
        self.t += 1;
        adam_step(hp, self.t, &mut self.params, &self.grads, &mut self.m, &mut self.v);
        Ok(())
    }
}

impl CpuBackend {
    /// [`Backend::train_step`] on the current rayon pool.
    fn train_step_here(
        &mut self,
        batch: &Batch,
        loss: &LossConfig,
        hp: &AdamHyper,
        seed: u32,
        step: u32,
    ) -> Result<()> {
        self.order.check_train_step()?;
        self.forward_masked(
            &batch.input,
            batch.samples(),
            Mode::Train { seed, step },
            Some(&batch.view_mask),
        )?;
        let x_n = self.output()?;
        let (terms, dx_n) =
            loss_forward_backward(loss, batch, &x_n, &self.out_stats.mu, &self.out_stats.sigma)?;
        self.backward(&dx_n)?;
        self.adam_step(hp)?;
        self.last_losses = terms;
        self.order.ran_train_step();
        Ok(())
    }
}

/// Two disjoint mutable sub-slices of one buffer (`a` before `b`, as every layout orders them).
fn split_two(
    buf: &mut [f32],
    a: std::ops::Range<usize>,
    b: std::ops::Range<usize>,
) -> (&mut [f32], &mut [f32]) {
    assert!(a.end <= b.start, "ranges must be ordered and disjoint");
    let (lo, hi) = buf.split_at_mut(b.start);
    (&mut lo[a], &mut hi[..b.end - b.start])
}
