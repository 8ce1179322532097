//! The dispatch plan of one batch size: the network's wiring (`MlpSpec::forward_steps`,
//! `backward_steps`, the same walk as `cpu::mlp`) turned into dispatches of the kernels of
//! `gpu::kernels`, each with its own small uniform, made once.

use bytemuck::Pod;

use super::GpuMlp;
use crate::error::Result;
use crate::gpu::buffers;
use crate::gpu::kernels::batchnorm::{self, BatchnormDims, DropoutUniform};
use crate::gpu::kernels::linear::{self, LinearDims, Product};
use crate::gpu::kernels::residual::{self, ResidualParams};
use crate::gpu::kernels::{Bind, Dispatch};
use crate::model::{
    dropout_scale, dropout_threshold, Act, BackwardStep, ForwardStep, Grad, TensorInfo, BN_EPS,
    BN_MOMENTUM,
};

/// Every dispatch of the network for one batch size; the uniforms are kept alive with their
/// bind groups.
pub(super) struct Plan {
    pub(super) train_forward: Vec<Dispatch>,
    pub(super) eval_forward: Vec<Dispatch>,
    pub(super) backward: Vec<Dispatch>,
    _uniforms: Vec<wgpu::Buffer>,
}

impl GpuMlp {
    /// Builds the plan for `rows` unless it is cached.
    pub(super) fn plan_for(&mut self, rows: usize) -> Result<()> {
        if !self.plans.contains_key(&rows) {
            let plan = self
                .ctx
                .scoped(&format!("building the dispatch plan for {rows} rows"), || {
                    build(self, rows)
                })??;
            self.plans.insert(rows, plan);
        }
        Ok(())
    }
}

fn build(mlp: &GpuMlp, rows: usize) -> Result<Plan> {
    let steps = mlp.spec.forward_steps();
    let inputs = steps.iter().map(|s| s.input).collect();
    let mut b = PlanBuilder {
        mlp,
        rows,
        inputs,
        uniforms: Vec::new(),
        dropout: vec![None; mlp.spec.num_batchnorm()],
        out: Vec::new(),
    };
    let forward = |b: &mut PlanBuilder, train: bool| -> Result<Vec<Dispatch>> {
        for step in &steps {
            b.linear_forward(step)?;
            if step.batchnorm {
                b.batchnorm_forward(step, train);
            }
        }
        Ok(std::mem::take(&mut b.out))
    };
    let train_forward = forward(&mut b, true)?;
    let eval_forward = forward(&mut b, false)?;
    for step in mlp.spec.backward_steps() {
        match step {
            BackwardStep::Linear { layer, dz, dx } => b.linear_backward(layer, dz, dx)?,
            BackwardStep::ActBatchnorm { layer, da, dz } => b.batchnorm_backward(layer, da, dz),
            BackwardStep::Residual { dbranch, dh, dskip, .. } => {
                b.residual_backward(dbranch, dh, dskip)
            }
        }
    }
    let uniforms = b.uniforms.into_iter().chain(b.dropout.into_iter().flatten()).collect();
    Ok(Plan { train_forward, eval_forward, backward: b.out, _uniforms: uniforms })
}

struct PlanBuilder<'a> {
    mlp: &'a GpuMlp,
    rows: usize,
    /// The input of each linear layer (the wiring's, read again by the backward products).
    inputs: Vec<Act>,
    uniforms: Vec<wgpu::Buffer>,
    /// The training dropout uniform of each batch-norm layer, made on first use (the forward
    /// and the backward pass share it).
    dropout: Vec<Option<wgpu::Buffer>>,
    out: Vec<Dispatch>,
}

impl<'a> PlanBuilder<'a> {
    /// A uniform holding `value`, kept alive by the plan.
    fn uniform<T: Pod>(&mut self, value: &T) -> wgpu::Buffer {
        let u = buffers::uniform(&self.mlp.ctx, "plan uniform", value);
        self.uniforms.push(u.clone());
        u
    }

    /// The dropout uniform of layer `l` in training.
    fn dropout(&mut self, l: usize) -> wgpu::Buffer {
        if self.dropout[l].is_none() {
            let p = self.mlp.spec.dropout;
            let u = DropoutUniform {
                layer: l as u32,
                threshold: dropout_threshold(p),
                scale: dropout_scale(p),
                _pad: 0,
            };
            self.dropout[l] = Some(buffers::uniform(&self.mlp.ctx, "plan dropout uniform", &u));
        }
        self.dropout[l].clone().expect("made above")
    }

    /// The first `rows x cols` floats of `buf`.
    fn rows(&self, buf: &'a wgpu::Buffer, cols: usize) -> Bind<'a> {
        Bind::first(buf, self.rows * cols)
    }

    /// Parameter tensor `i` of a buffer in the parameter layout (params or grads).
    fn param(&self, buf: &'a wgpu::Buffer, i: usize) -> Bind<'a> {
        let t = &self.mlp.pl.layout.tensors[i];
        Bind::range(buf, t.offset, t.len())
    }

    fn lin_dims(&self, l: usize) -> LinearDims {
        let lin = self.mlp.pl.linears[l];
        LinearDims::new(self.rows, lin.in_dim, lin.out_dim)
    }

    /// The uniform of batch-norm layer `l`: beta (dbeta) `beta_offset` floats after gamma
    /// (dgamma), as the parameter layout places them; `residual` 0 (the forward sets it).
    fn bn_dims(&self, l: usize) -> BatchnormDims {
        let (gamma, beta) = self.bn_tensors(l);
        let beta_offset = (beta.offset - gamma.offset) as u32;
        BatchnormDims {
            rows: self.rows as u32,
            features: self.mlp.spec.hidden as u32,
            eps: BN_EPS,
            momentum: BN_MOMENTUM,
            beta_offset,
            frozen: self.mlp.frozen_bn as u32,
            residual: 0,
            _pad: 0,
        }
    }

    /// gamma's and beta's tensors of batch-norm layer `l` in the parameter layout.
    fn bn_tensors(&self, l: usize) -> (&'a TensorInfo, &'a TensorInfo) {
        let (bn, t) = (self.mlp.pl.batchnorms[l], &self.mlp.pl.layout.tensors);
        (&t[bn.gamma], &t[bn.beta])
    }

    /// One binding from the start of gamma's tensor to the end of beta's in `buf` (params or
    /// grads): gamma (dgamma) at 0, beta (dbeta) at `beta_offset`.
    fn affine(&self, buf: &'a wgpu::Buffer, l: usize) -> Bind<'a> {
        let (gamma, beta) = self.bn_tensors(l);
        Bind::range(buf, gamma.offset, beta.offset + beta.len() - gamma.offset)
    }

    /// The batch's row mask (rows): 1 = real row, 0 = padding view.
    fn row_mask(&self) -> Bind<'a> {
        Bind::first(&self.mlp.row_mask, self.rows)
    }

    /// Linear layer `l`: z[l] from its input and W.
    fn linear_forward(&mut self, step: &ForwardStep) -> Result<()> {
        let (m, l) = (self.mlp, step.layer);
        let (lin, input) = (m.pl.linears[l], m.act(step.input));
        let bias = match lin.bias {
            Some(b) => self.param(&m.params, b),
            None => Bind::first(&m.zeros, lin.out_dim),
        };
        let (k, ctx) = (&m.kernels, &*m.ctx);
        let d = self.lin_dims(l);
        let u = self.uniform(&d);
        let b = linear::LinearForward {
            dims: Bind::whole(&u),
            lhs: self.rows(input, lin.in_dim),
            rhs: self.param(&m.params, lin.weight),
            bias,
            result: self.rows(&m.z[l], lin.out_dim),
        };
        self.out.push(linear::linear_forward(k, ctx, b, d, m.tile(l, Product::Forward))?);
        Ok(())
    }

    /// Batch norm, ReLU and dropout of layer `l` in one pass, z[l] -> a[l]; at the end of block
    /// k the same kernel also writes h_{k+1} = a[l] + h_k.
    fn batchnorm_forward(&mut self, step: &ForwardStep, train: bool) {
        let (m, l, hd) = (self.mlp, step.layer, self.mlp.spec.hidden);
        let t = &m.state_layout.tensors[l];
        let running = Bind::range(&m.bn_state, t.offset, t.len());
        let (z, affine, a) =
            (self.rows(&m.z[l], hd), self.affine(&m.params, l), self.rows(&m.a[l], hd));
        let (skip, hsum) = match step.block_end {
            Some(end) => (self.rows(m.act(end.skip), hd), self.rows(&m.hsum[end.block], hd)),
            None => (Bind::whole(&m.zeros), Bind::whole(&m.hsum_stand_in)),
        };
        let d = BatchnormDims { residual: step.block_end.is_some() as u32, ..self.bn_dims(l) };
        let (k, ctx) = (&m.kernels, &*m.ctx);
        let dims = self.uniform(&d);
        let dims = Bind::whole(&dims);
        let dispatch = if train {
            let dropout = self.dropout(l);
            let b = batchnorm::BatchnormForwardTrain {
                dims,
                dropout: Bind::whole(&dropout),
                step: Bind::whole(&m.step_uniform),
                z,
                affine,
                stats: Bind::whole(&m.stats[l]),
                running,
                a,
                row_mask: self.row_mask(),
                skip,
                hsum,
            };
            batchnorm::batchnorm_forward_train(k, ctx, b, d)
        } else {
            let b = batchnorm::BatchnormForwardEval {
                dims,
                z,
                affine,
                a,
                running_in: running,
                skip,
                hsum,
            };
            batchnorm::batchnorm_forward_eval(k, ctx, b, d)
        };
        self.out.push(dispatch);
    }

    /// Block k's skip connection backward: dh_k = dbranch_k + dh_{k+1}.
    fn residual_backward(&mut self, dbranch: Grad, dh: Grad, dskip: Grad) {
        let (m, hd) = (self.mlp, self.mlp.spec.hidden);
        let p = ResidualParams { n: (self.rows * hd) as u32, _pad: [0; 3] };
        let u = self.uniform(&p);
        let b = residual::ResidualBackward {
            params: Bind::whole(&u),
            a: self.rows(m.grad(dbranch), hd),
            b: self.rows(m.grad(dh), hd),
            out: self.rows(m.grad(dskip), hd),
        };
        self.out.push(residual::residual_backward(&m.kernels, &m.ctx, b, p));
    }

    /// Linear layer `l`: weight and bias gradients from `dz`, and the input gradient into `dx`.
    fn linear_backward(&mut self, l: usize, dz: Grad, dx: Option<Grad>) -> Result<()> {
        let m = self.mlp;
        let (lin, d, dz, dx) =
            (m.pl.linears[l], self.lin_dims(l), m.grad(dz), dx.map(|g| m.grad(g)));
        let (k, ctx) = (&m.kernels, &*m.ctx);
        let input = m.act(self.inputs[l]);
        let u = self.uniform(&d);
        let b = linear::LinearBackwardWeight {
            dims: Bind::whole(&u),
            lhs: self.rows(dz, lin.out_dim),
            rhs: self.rows(input, lin.in_dim),
            result: self.param(&m.grads, lin.weight),
        };
        let tile = m.tile(l, Product::BackwardWeight);
        self.out.push(linear::linear_backward_weight(k, ctx, b, d, tile)?);
        if let Some(dx) = dx {
            let u = self.uniform(&d);
            let b = linear::LinearBackwardInput {
                dims: Bind::whole(&u),
                lhs: self.rows(dz, lin.out_dim),
                rhs: self.param(&m.params, lin.weight),
                result: self.rows(dx, lin.in_dim),
            };
            let tile = m.tile(l, Product::BackwardInput);
            self.out.push(linear::linear_backward_input(k, ctx, b, d, tile)?);
        }
        if let Some(bias) = lin.bias {
            let u = self.uniform(&d);
            let b = linear::LinearBackwardBias {
                dims: Bind::whole(&u),
                lhs: self.rows(dz, lin.out_dim),
                result: self.param(&m.grads, bias),
            };
            self.out.push(linear::linear_backward_bias(k, ctx, b, d));
        }
        Ok(())
    }

    /// ReLU + dropout then batch norm of layer `l`, one fused pass: from `da` to `dz` (the ReLU
    /// and dropout mask read from a[l] itself, xhat recomputed from z[l]); dgamma and dbeta
    /// through one binding from dgamma's start to dbeta's end.
    fn batchnorm_backward(&mut self, l: usize, da: Grad, dz: Grad) {
        let (m, hd) = (self.mlp, self.mlp.spec.hidden);
        let d = self.bn_dims(l);
        let (u, dropout) = (self.uniform(&d), self.dropout(l));
        let b = batchnorm::BatchnormBackward {
            dims: Bind::whole(&u),
            dropout: Bind::whole(&dropout),
            z: self.rows(&m.z[l], hd),
            affine: self.affine(&m.params, l),
            da: self.rows(m.grad(da), hd),
            a_in: self.rows(&m.a[l], hd),
            stats_in: Bind::whole(&m.stats[l]),
            dz: self.rows(m.grad(dz), hd),
            dparams: self.affine(&m.grads, l),
            row_mask: self.row_mask(),
        };
        self.out.push(batchnorm::batchnorm_backward(&m.kernels, &m.ctx, b, d));
    }
}
