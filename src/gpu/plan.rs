//! The dispatch plan of one batch size: the network's wiring (`MlpSpec::forward_steps`,
//! `backward_steps`, the same walk as `cpu::mlp`) turned into dispatches of the kernels of
//! `gpu::kernels`, each with its own small uniform, made once.

use bytemuck::Pod;

use crate::error::Result;
use crate::gpu::buffers;
use crate::gpu::kernels::batchnorm::{self, BatchnormDims, DropoutUniform};
use crate::gpu::kernels::linear::{self, LinearDims};
use crate::gpu::kernels::linear_tex::{self, PackDims, ProductDims};
use crate::gpu::kernels::residual::{self, ResidualParams};
use crate::gpu::kernels::{Bind, Dispatch, MlpKernel as K, Plan};
use crate::gpu::mlp::GpuMlp;
use crate::gpu::packed::PackedOperands;
use crate::model::{dropout_scale, dropout_threshold, Act, BackwardStep, ForwardStep, Grad, BN_EPS, BN_MOMENTUM};

/// Builds the plan for `rows` unless `mlp` has it cached.
pub(crate) fn build_plan(mlp: &mut GpuMlp, rows: usize) -> Result<()> {
    if !mlp.has_plan(rows) {
        let plan = mlp.ctx.scoped(&format!("building the dispatch plan for {rows} rows"), || build(mlp, rows))?;
        mlp.insert_plan(rows, plan);
    }
    Ok(())
}

fn build(mlp: &GpuMlp, rows: usize) -> Plan {
    let steps = mlp.spec.forward_steps();
    let inputs = steps.iter().map(|s| s.input).collect();
    let mut b = PlanBuilder { mlp, rows, inputs, uniforms: Vec::new(), dropout: vec![None; mlp.spec.num_batchnorm()], out: Vec::new() };
    let forward = |b: &mut PlanBuilder, train: bool| {
        for step in &steps {
            b.linear_forward(step);
            if step.batchnorm {
                b.batchnorm_forward(step, train);
            }
        }
        std::mem::take(&mut b.out)
    };
    let train_forward = forward(&mut b, true);
    let eval_forward = forward(&mut b, false);
    for step in mlp.spec.backward_steps() {
        match step {
            BackwardStep::Linear { layer, dz, dx } => b.linear_backward(layer, dz, dx),
            BackwardStep::ActBatchnorm { layer, da, dz } => b.batchnorm_backward(layer, da, dz),
            BackwardStep::Residual { dbranch, dh, dskip, .. } => b.residual_backward(dbranch, dh, dskip),
        }
    }
    let uniforms = b.uniforms.into_iter().chain(b.dropout.into_iter().flatten()).collect();
    Plan { train_forward, eval_forward, backward: b.out, uniforms }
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
            let u = DropoutUniform { layer: l as u32, threshold: dropout_threshold(p), scale: dropout_scale(p), _pad: 0 };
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
        LinearDims { rows: self.rows as u32, in_dim: lin.in_dim as u32, out_dim: lin.out_dim as u32, _pad: 0 }
    }

    fn bn_dims(&self) -> BatchnormDims {
        let frozen = self.mlp.frozen_bn as u32;
        BatchnormDims { rows: self.rows as u32, features: self.mlp.spec.hidden as u32, eps: BN_EPS, momentum: BN_MOMENTUM, beta_offset: 0, frozen, _pad: [0; 2] }
    }

    /// The batch's row mask (rows): 1 = real row, 0 = padding view.
    fn row_mask(&self) -> Bind<'a> {
        Bind::first(&self.mlp.row_mask, self.rows)
    }

    /// Linear layer `l`: z[l] from its input.
    fn linear_forward(&mut self, step: &ForwardStep) {
        let (m, l) = (self.mlp, step.layer);
        let (lin, rows, input) = (m.pl.linears[l], self.rows, m.act(step.input));
        let bias = match lin.bias {
            Some(b) => self.param(&m.params, b),
            None => Bind::first(&m.zeros, lin.out_dim),
        };
        let (k, ctx) = (&m.kernels, &*m.ctx);
        if let Some(p) = &m.packed {
            // Z^T (out, R) = W X^T, stored transposed into Z (R, out), plus the bias.
            let (w, xt) = (Bind::Texture(&p.w[l].view), Bind::Texture(&p.xt[l].view));
            for (src, packed, d) in [
                (self.param(&m.params, lin.weight), w, PackDims::new(lin.out_dim, lin.in_dim, false)),
                (self.rows(input, lin.in_dim), xt, PackDims::new(rows, lin.in_dim, true)),
            ] {
                let u = self.uniform(&d);
                let b = linear_tex::Pack { pack_dims: Bind::whole(&u), src, packed, src4: src.as_vec4() };
                self.out.push(linear_tex::pack(k, ctx, K::PackForward, b, d));
            }
            let d = ProductDims::new(lin.out_dim, rows, lin.in_dim, true, lin.bias.is_some());
            let (u, result) = (self.uniform(&d), self.rows(&m.z[l], lin.out_dim));
            let b = linear_tex::Product { dims: Bind::whole(&u), a_tex: w, b_tex: xt, bias, result, result4: result.as_vec4() };
            self.out.push(linear_tex::product(k, ctx, K::ProductForward, b, d, m.tile.wg_x));
        } else {
            let d = self.lin_dims(l);
            let wt = Bind::first(&m.wt, lin.in_dim * lin.out_dim);
            let u = self.uniform(&d);
            let b = linear::LinearTranspose { dims: Bind::whole(&u), lhs: self.param(&m.params, lin.weight), result: wt };
            self.out.push(linear::linear_transpose(k, ctx, b, d));
            let u = self.uniform(&d);
            let b = linear::LinearForward { dims: Bind::whole(&u), lhs: self.rows(input, lin.in_dim), rhs: wt, bias, result: self.rows(&m.z[l], lin.out_dim) };
            self.out.push(linear::linear_forward(k, ctx, b, d, m.tile));
        }
    }

    /// Batch norm, ReLU and dropout of layer `l` in one pass, z[l] -> a[l]; at the end of block
    /// k also h_{k+1} = a[l] + h_k, in the same kernel where the device allows.
    fn batchnorm_forward(&mut self, step: &ForwardStep, train: bool) {
        let (m, l, hd) = (self.mlp, step.layer, self.mlp.spec.hidden);
        let (bn, t) = (m.pl.batchnorms[l], &m.running_layout.tensors[l]);
        let running = Bind::range(&m.bn_running, t.offset, t.len());
        let (z, gamma, beta, a) = (self.rows(&m.z[l], hd), self.param(&m.params, bn.gamma), self.param(&m.params, bn.beta), self.rows(&m.a[l], hd));
        let (k, ctx, d) = (&m.kernels, &*m.ctx, self.bn_dims());
        let fused = if train { K::BatchnormResidualForwardTrain } else { K::BatchnormResidualForwardEval };
        let skip = step.block_end.map(|end| (self.rows(m.act(end.skip), hd), self.rows(&m.hsum[end.block], hd)));
        let dims = self.uniform(&d);
        let dims = Bind::whole(&dims);
        let dispatch = match (train, skip) {
            (true, Some((skip, hsum))) if k.has(fused) => {
                let (dropout, xhat, stats) = (self.dropout(l), self.rows(&m.xhat[l], hd), Bind::whole(&m.stats[l]));
                let (dropout, step) = (Bind::whole(&dropout), Bind::whole(&m.step_uniform));
                let row_mask = self.row_mask();
                let b = batchnorm::BatchnormResidualTrain { dims, dropout, step, z, gamma, beta, xhat, stats, running, a, row_mask, skip, hsum };
                batchnorm::batchnorm_residual_forward_train(k, ctx, b, d)
            }
            (false, Some((skip, hsum))) if k.has(fused) => {
                let b = batchnorm::BatchnormResidualEval { dims, z, gamma, beta, a, running_in: running, skip, hsum };
                batchnorm::batchnorm_residual_forward_eval(k, ctx, b, d)
            }
            (true, _) => {
                let (dropout, xhat, stats) = (self.dropout(l), self.rows(&m.xhat[l], hd), Bind::whole(&m.stats[l]));
                let (dropout, step) = (Bind::whole(&dropout), Bind::whole(&m.step_uniform));
                let row_mask = self.row_mask();
                let b = batchnorm::BatchnormTrain { dims, dropout, step, z, gamma, beta, xhat, stats, running, a, row_mask };
                batchnorm::batchnorm_forward_train(k, ctx, b, d)
            }
            (false, _) => {
                let b = batchnorm::BatchnormEval { dims, z, gamma, beta, a, running_in: running };
                batchnorm::batchnorm_forward_eval(k, ctx, b, d)
            }
        };
        let unfused_skip = skip.filter(|_| !k.has(fused));
        self.out.push(dispatch);
        if let Some((skip, hsum)) = unfused_skip {
            self.residual(K::ResidualForward, a, skip, hsum);
        }
    }

    /// out = x + y over (rows, H): the skip connection of either pass, unfused.
    fn residual(&mut self, kernel: K, x: Bind<'a>, y: Bind<'a>, out: Bind<'a>) {
        let (m, p) = (self.mlp, ResidualParams { n: (self.rows * self.mlp.spec.hidden) as u32, _pad: [0; 3] });
        let u = self.uniform(&p);
        let b = residual::Residual { params: Bind::whole(&u), a: x, b: y, out };
        let d = match kernel {
            K::ResidualForward => residual::residual_forward(&m.kernels, &m.ctx, b, p),
            _ => residual::residual_backward(&m.kernels, &m.ctx, b, p),
        };
        self.out.push(d);
    }

    /// Block k's skip connection backward: dh_k = dbranch_k + dh_{k+1}.
    fn residual_backward(&mut self, dbranch: Grad, dh: Grad, dskip: Grad) {
        let (m, hd) = (self.mlp, self.mlp.spec.hidden);
        self.residual(K::ResidualBackward, self.rows(m.grad(dbranch), hd), self.rows(m.grad(dh), hd), self.rows(m.grad(dskip), hd));
    }

    /// Linear layer `l`: weight and bias gradients from `dz`, and the input gradient into `dx`.
    fn linear_backward(&mut self, l: usize, dz: Grad, dx: Option<Grad>) {
        let m = self.mlp;
        let (lin, d, dz, dx) = (m.pl.linears[l], self.lin_dims(l), m.grad(dz), dx.map(|g| m.grad(g)));
        let (k, ctx) = (&m.kernels, &*m.ctx);
        if let Some(p) = &m.packed {
            self.linear_backward_textured(l, p, dz, dx);
        } else {
            let input = m.act(self.inputs[l]);
            let u = self.uniform(&d);
            let b = linear::LinearBackwardWeight {
                dims: Bind::whole(&u),
                lhs: self.rows(dz, lin.out_dim),
                rhs: self.rows(input, lin.in_dim),
                result: self.param(&m.grads, lin.weight),
            };
            self.out.push(linear::linear_backward_weight(k, ctx, b, d, m.tile));
            if let Some(dx) = dx {
                let u = self.uniform(&d);
                let b = linear::LinearBackwardInput {
                    dims: Bind::whole(&u),
                    lhs: self.rows(dz, lin.out_dim),
                    rhs: self.param(&m.params, lin.weight),
                    result: self.rows(dx, lin.in_dim),
                };
                self.out.push(linear::linear_backward_input(k, ctx, b, d, m.tile));
            }
        }
        if let Some(bias) = lin.bias {
            let u = self.uniform(&d);
            let b = linear::LinearBackwardBias { dims: Bind::whole(&u), lhs: self.rows(dz, lin.out_dim), result: self.param(&m.grads, bias) };
            self.out.push(linear::linear_backward_bias(k, ctx, b, d));
        }
    }

    /// The textured products of layer `l`'s backward pass, on the W and X^T its forward packed:
    /// dW^T (in, out) = X^T dZ stored transposed into dW, and dX (R, in) = dZ W.
    fn linear_backward_textured(&mut self, l: usize, p: &'a PackedOperands, dz: &'a wgpu::Buffer, dx: Option<&'a wgpu::Buffer>) {
        let m = self.mlp;
        let (lin, rows, wg_x) = (m.pl.linears[l], self.rows, m.tile.wg_x);
        let (k, ctx) = (&m.kernels, &*m.ctx);
        let d = PackDims::new(rows, lin.out_dim, false);
        let (u, src, packed_dz) = (self.uniform(&d), self.rows(dz, lin.out_dim), Bind::Texture(&p.dz.view));
        let b = linear_tex::Pack { pack_dims: Bind::whole(&u), src, packed: packed_dz, src4: src.as_vec4() };
        self.out.push(linear_tex::pack(k, ctx, K::PackBackward, b, d));
        let no_bias = Bind::first(&m.zeros, 1);
        let d = ProductDims::new(lin.in_dim, lin.out_dim, rows, true, false);
        let (u, result) = (self.uniform(&d), self.param(&m.grads, lin.weight));
        let b = linear_tex::Product { dims: Bind::whole(&u), a_tex: Bind::Texture(&p.xt[l].view), b_tex: packed_dz, bias: no_bias, result, result4: result.as_vec4() };
        self.out.push(linear_tex::product(k, ctx, K::ProductBackward, b, d, wg_x));
        if let Some(dx) = dx {
            let d = ProductDims::new(rows, lin.in_dim, lin.out_dim, false, false);
            let (u, result) = (self.uniform(&d), self.rows(dx, lin.in_dim));
            let b = linear_tex::Product { dims: Bind::whole(&u), a_tex: packed_dz, b_tex: Bind::Texture(&p.w[l].view), bias: no_bias, result, result4: result.as_vec4() };
            self.out.push(linear_tex::product(k, ctx, K::ProductBackward, b, d, wg_x));
        }
    }

    /// ReLU + dropout then batch norm of layer `l`, one fused pass: from `da` to `dz` (the ReLU
    /// and dropout mask read from a[l] itself); dgamma and dbeta through one binding from
    /// dgamma's start to dbeta's end.
    fn batchnorm_backward(&mut self, l: usize, da: Grad, dz: Grad) {
        let (m, hd) = (self.mlp, self.mlp.spec.hidden);
        let bn = m.pl.batchnorms[l];
        let (dgamma, dbeta) = (&m.pl.layout.tensors[bn.gamma], &m.pl.layout.tensors[bn.beta]);
        let beta_offset = dbeta.offset - dgamma.offset;
        let d = BatchnormDims { beta_offset: beta_offset as u32, ..self.bn_dims() };
        let (u, dropout) = (self.uniform(&d), self.dropout(l));
        let b = batchnorm::BatchnormBackward {
            dims: Bind::whole(&u),
            dropout: Bind::whole(&dropout),
            gamma: self.param(&m.params, bn.gamma),
            da: self.rows(m.grad(da), hd),
            a_in: self.rows(&m.a[l], hd),
            xhat_in: self.rows(&m.xhat[l], hd),
            stats_in: Bind::whole(&m.stats[l]),
            dz: self.rows(m.grad(dz), hd),
            dparams: Bind::range(&m.grads, dgamma.offset, beta_offset + dbeta.len()),
            row_mask: self.row_mask(),
        };
        self.out.push(batchnorm::batchnorm_backward(&m.kernels, &m.ctx, b, d));
    }
}
