//! The lifting network (Martinez et al. 2017, as used by the paper) and its flat parameter layout.
//!
//! ```text
//! x (B, in) -> Linear(in, H) -> BN -> ReLU -> Dropout                         = h0
//!   block k (k = 0..blocks):  h_k -> [Linear(H, H) -> BN -> ReLU -> Dropout] x 2 -> + h_k = h_{k+1}
//! h_blocks -> Linear(H, 3J)                                                   = X_N (B, 3J)
//! ```
//! With the default 2 blocks that is six linear layers and five batch norms. `in = 2J`, plus `J`
//! visibility flags when `visibility_input` is set, per frame of the input `window`
//! (`in = window * 2J` or `window * 3J`: a window widens the first linear layer and nothing else).
//!
//! # Layout
//! Both backends hold every parameter in one flat f32 buffer with the same offsets; every tensor
//! starts on a multiple of [`ALIGN`] floats (256 bytes, the storage-binding offset alignment that
//! every wgpu device supports), so a GPU kernel can bind a tensor as its own range. Padding is 0
//! and stays 0 (its gradient is 0). Batch-norm running statistics are not parameters: they live in
//! a second flat buffer, [`MlpSpec::state_layout`].

use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Offsets are multiples of this many floats (256 bytes).
pub const ALIGN: usize = 64;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MlpSpec {
    /// Joints of the skeleton, `J`.
    pub joints: usize,
    /// Whether `J` visibility flags follow the `2J` coordinates in the input.
    pub visibility_input: bool,
    /// Hidden width `H`.
    pub hidden: usize,
    /// Residual blocks (2 in the paper).
    pub blocks: usize,
    /// Dropout probability `p` after every ReLU.
    pub dropout: f32,
    /// Frames of the 2D track in the input (odd; `[model] window`). Checkpoints written before
    /// it existed read as 1, and a window of 1 is not written, so such a spec reads as before.
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub window: usize,
}

fn one() -> usize {
    1
}

fn is_one(w: &usize) -> bool {
    *w == 1
}

/// One tensor of a flat buffer.
#[derive(Debug, Clone, PartialEq)]
pub struct TensorInfo {
    pub name: String,
    pub shape: Vec<usize>,
    /// First float of the tensor in the flat buffer (a multiple of [`ALIGN`]).
    pub offset: usize,
}

impl TensorInfo {
    pub fn len(&self) -> usize {
        self.shape.iter().product()
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    pub fn range(&self) -> std::ops::Range<usize> {
        self.offset..self.offset + self.len()
    }
}

/// Where each tensor of a flat buffer lives.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    pub tensors: Vec<TensorInfo>,
    /// Length of the flat buffer, padding included.
    pub total: usize,
}

impl Layout {
    fn push(&mut self, name: String, shape: Vec<usize>) -> usize {
        let info = TensorInfo { name, shape, offset: self.total };
        self.total = (info.offset + info.len()).div_ceil(ALIGN) * ALIGN;
        self.tensors.push(info);
        self.tensors.len() - 1
    }

    pub fn get(&self, name: &str) -> Option<&TensorInfo> {
        self.tensors.iter().find(|t| t.name == name)
    }
}

/// Indices into [`Layout::tensors`] of one linear layer's parameters.
///
/// Only the output layer has a bias: every other linear layer feeds a batch norm, which removes
/// any constant shift (its `beta` is the bias). A bias there would have a gradient of exactly
/// zero, which Adam would turn into steps of +-lr driven by rounding noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearIdx {
    /// weight: (out, in) row-major
    pub weight: usize,
    /// bias: (out), output layer only
    pub bias: Option<usize>,
    pub in_dim: usize,
    pub out_dim: usize,
}

/// Indices into [`Layout::tensors`] of one batch norm's parameters (gamma, beta: (H)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BatchNormIdx {
    pub gamma: usize,
    pub beta: usize,
}

/// The parameter layout with the role of each tensor.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamLayout {
    pub layout: Layout,
    /// Linear layers in network order: `1 + 2 * blocks + 1` of them.
    pub linears: Vec<LinearIdx>,
    /// Batch norms, one after every linear layer but the last.
    pub batchnorms: Vec<BatchNormIdx>,
}

impl MlpSpec {
    /// The input width of one frame: 2J, or 3J with visibility flags.
    pub fn frame_in_dim(&self) -> usize {
        if self.visibility_input {
            3 * self.joints
        } else {
            2 * self.joints
        }
    }

    /// The network's input width: `window` frames of [`MlpSpec::frame_in_dim`].
    pub fn in_dim(&self) -> usize {
        self.window * self.frame_in_dim()
    }

    pub fn out_dim(&self) -> usize {
        3 * self.joints
    }

    /// Linear layers: the input layer, two per block, the output layer.
    pub fn num_linear(&self) -> usize {
        2 + 2 * self.blocks
    }

    /// Batch norms (and ReLU + dropout layers): one after every linear layer but the last.
    pub fn num_batchnorm(&self) -> usize {
        1 + 2 * self.blocks
    }

    /// Checks that every size is usable; the error names the field.
    pub fn validate(&self) -> Result<()> {
        let bad = |key: &str, msg: String| Err(Error::Config { key: format!("model.{key}"), msg });
        if self.joints == 0 {
            return bad("joints", "must be at least 1".into());
        }
        if self.hidden == 0 {
            return bad("hidden", "must be at least 1".into());
        }
        if !(0.0..1.0).contains(&self.dropout) || !self.dropout.is_finite() {
            return bad("dropout", format!("must be in [0, 1), got {}", self.dropout));
        }
        crate::data::batching::window::validate("model.window", self.window)
    }

    /// The flat parameter layout. Tensor names: `linear{l}.weight` (out, in), `bn{l}.gamma` (H),
    /// `bn{l}.beta` (H), with `bn{l}` following `linear{l}`, and the output layer's
    /// `linear{last}.bias` (3J).
    pub fn param_layout(&self) -> ParamLayout {
        let mut layout = Layout { tensors: Vec::new(), total: 0 };
        let (mut linears, mut batchnorms) = (Vec::new(), Vec::new());
        let h = self.hidden;
        for l in 0..self.num_linear() {
            let in_dim = if l == 0 { self.in_dim() } else { h };
            let out_dim = if l + 1 == self.num_linear() { self.out_dim() } else { h };
            let weight = layout.push(format!("linear{l}.weight"), vec![out_dim, in_dim]);
            let has_bn = l < self.num_batchnorm();
            let bias = (!has_bn).then(|| layout.push(format!("linear{l}.bias"), vec![out_dim]));
            linears.push(LinearIdx { weight, bias, in_dim, out_dim });
            if has_bn {
                let gamma = layout.push(format!("bn{l}.gamma"), vec![h]);
                let beta = layout.push(format!("bn{l}.beta"), vec![h]);
                batchnorms.push(BatchNormIdx { gamma, beta });
            }
        }
        ParamLayout { layout, linears, batchnorms }
    }

    /// The batch-norm state layout: `bn{l}.running` (2, H) = [running mean; running variance].
    pub fn state_layout(&self) -> Layout {
        let mut layout = Layout { tensors: Vec::new(), total: 0 };
        for l in 0..self.num_batchnorm() {
            layout.push(format!("bn{l}.running"), vec![2, self.hidden]);
        }
        layout
    }

    /// Xavier-uniform weights (`U(-a, a)`, `a = sqrt(6 / (fan_in + fan_out))`), zero biases,
    /// gamma 1, beta 0, seeded.
    pub fn init_params(&self, seed: u64) -> Vec<f32> {
        let pl = self.param_layout();
        let mut flat = vec![0.0f32; pl.layout.total];
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        for lin in &pl.linears {
            let a = (6.0 / (lin.in_dim + lin.out_dim) as f64).sqrt() as f32;
            for w in &mut flat[pl.layout.tensors[lin.weight].range()] {
                *w = rng.gen_range(-a..a);
            }
        }
        for bn in &pl.batchnorms {
            flat[pl.layout.tensors[bn.gamma].range()].fill(1.0);
        }
        flat
    }

    /// Running mean 0, running variance 1.
    pub fn init_state(&self) -> Vec<f32> {
        let sl = self.state_layout();
        let mut flat = vec![0.0f32; sl.total];
        for t in &sl.tensors {
            flat[t.offset + self.hidden..t.offset + 2 * self.hidden].fill(1.0);
        }
        flat
    }
}

/// Checks that a flat buffer has the layout's length; the error names the tensor and sizes.
pub fn check_len(what: &str, got: usize, expected: usize) -> Result<()> {
    if got != expected {
        return Err(Error::shape(what, &[expected], &[got]));
    }
    Ok(())
}

/// The counter-based hash behind dropout masks: a function of (seed, step, layer, element) that
/// `shaders/batchnorm.wgsl` computes bit for bit, so both backends drop the same elements.
pub fn dropout_hash(seed: u32, step: u32, layer: u32, element: u32) -> u32 {
    fn mix32(v: u32) -> u32 {
        // lowbias32: a bijective finaliser with good avalanche.
        let mut h = v;
        h ^= h >> 16;
        h = h.wrapping_mul(0x7feb_352d);
        h ^= h >> 15;
        h = h.wrapping_mul(0x846c_a68b);
        h ^= h >> 16;
        h
    }
    let mut h = mix32(seed ^ 0x9e37_79b9);
    h = mix32(h ^ step);
    h = mix32(h ^ layer.wrapping_mul(0x85eb_ca6b));
    mix32(h ^ element)
}

/// An element is dropped when its hash is below this: `p * 2^32`.
pub fn dropout_threshold(p: f32) -> u32 {
    ((p as f64) * 4_294_967_296.0).round().min(u32::MAX as f64) as u32
}

/// The inverted-dropout scale of kept elements, `1 / (1 - p)`.
pub fn dropout_scale(p: f32) -> f32 {
    1.0 / (1.0 - p)
}

/// Batch-norm constants shared by both backends (PyTorch's defaults).
pub const BN_EPS: f32 = 1e-5;
pub const BN_MOMENTUM: f32 = 0.1;

/// A tensor of the forward pass that feeds a linear layer or a skip connection.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Act {
    /// The network input (B, in).
    Input,
    /// `a[l]` (B, H): batch norm, ReLU and dropout of linear layer `l`.
    A(usize),
    /// `hsum[k]` (B, H): the output `h_{k+1}` of residual block `k`.
    BlockOut(usize),
}

/// A gradient tensor of the backward pass.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Grad {
    /// `dL/dX_N` (B, 3J), the loss's output.
    Out,
    /// `dz[l]` (B, H): of linear layer `l`'s output.
    Z(usize),
    /// `da[l]` (B, H): of `a[l]`, where only linear layer `l + 1` reads it (inside a block).
    A(usize),
    /// `dbranch[k]` (B, H): of `h_k` through block `k`'s two layers.
    Branch(usize),
    /// `dh[k]` (B, H): of `h_k`, k = 0..=blocks.
    H(usize),
}

/// Where a residual block ends: after layer `l`'s activation, `h_{k+1} = a[l] + skip`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BlockEnd {
    pub block: usize,
    /// `h_k`, the block's input.
    pub skip: Act,
}

/// One linear layer of the forward pass, with what follows it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ForwardStep {
    pub layer: usize,
    pub input: Act,
    /// Batch norm, ReLU and dropout follow (every layer but the output layer).
    pub batchnorm: bool,
    pub block_end: Option<BlockEnd>,
}

/// One step of the backward pass, in the order both backends run them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BackwardStep {
    /// Linear layer `layer`: its parameter gradients from `dz`, and the gradient of its input
    /// into `dx` (none for the first layer).
    Linear { layer: usize, dz: Grad, dx: Option<Grad> },
    /// ReLU + dropout, then batch norm, of layer `layer`: from `da` to `dz`.
    ActBatchnorm { layer: usize, da: Grad, dz: Grad },
    /// Block `block`'s skip connection: `dskip = dbranch + dh`.
    Residual { block: usize, dbranch: Grad, dh: Grad, dskip: Grad },
}

impl MlpSpec {
    /// `h_k`: the input of block `k`, and the last block's output for `k = blocks`.
    fn block_input(&self, k: usize) -> Act {
        if k == 0 {
            Act::A(0)
        } else {
            Act::BlockOut(k - 1)
        }
    }

    /// The network's wiring, layer by layer: which tensor feeds each linear layer and where a
    /// residual block ends (see the diagram at the top of this file).
    pub fn forward_steps(&self) -> Vec<ForwardStep> {
        let last = self.num_linear() - 1;
        (0..=last)
            .map(|l| {
                let input = if l == 0 {
                    Act::Input
                } else if l == last {
                    self.block_input(self.blocks)
                } else if l % 2 == 1 {
                    self.block_input((l - 1) / 2)
                } else {
                    Act::A(l - 1)
                };
                let block_end = (l >= 2 && l < last && l % 2 == 0).then(|| {
                    let k = (l - 2) / 2;
                    BlockEnd { block: k, skip: self.block_input(k) }
                });
                ForwardStep { layer: l, input, batchnorm: l < last, block_end }
            })
            .collect()
    }

    /// The backward pass, from `dL/dX_N` to the first layer's parameter gradients.
    pub fn backward_steps(&self) -> Vec<BackwardStep> {
        use BackwardStep::{ActBatchnorm, Linear, Residual};
        let blocks = self.blocks;
        let mut steps =
            vec![Linear { layer: self.num_linear() - 1, dz: Grad::Out, dx: Some(Grad::H(blocks)) }];
        for k in (0..blocks).rev() {
            let (l1, l2) = (1 + 2 * k, 2 + 2 * k);
            steps.extend([
                ActBatchnorm { layer: l2, da: Grad::H(k + 1), dz: Grad::Z(l2) },
                Linear { layer: l2, dz: Grad::Z(l2), dx: Some(Grad::A(l1)) },
                ActBatchnorm { layer: l1, da: Grad::A(l1), dz: Grad::Z(l1) },
                Linear { layer: l1, dz: Grad::Z(l1), dx: Some(Grad::Branch(k)) },
                Residual {
                    block: k,
                    dbranch: Grad::Branch(k),
                    dh: Grad::H(k + 1),
                    dskip: Grad::H(k),
                },
            ]);
        }
        steps.extend([
            ActBatchnorm { layer: 0, da: Grad::H(0), dz: Grad::Z(0) },
            Linear { layer: 0, dz: Grad::Z(0), dx: None },
        ]);
        steps
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paper_network_is_wired_as_drawn() {
        let spec = MlpSpec {
            joints: 3,
            visibility_input: false,
            hidden: 8,
            blocks: 2,
            dropout: 0.0,
            window: 1,
        };
        let inputs: Vec<Act> = spec.forward_steps().iter().map(|s| s.input).collect();
        assert_eq!(
            inputs,
            [Act::Input, Act::A(0), Act::A(1), Act::BlockOut(0), Act::A(3), Act::BlockOut(1)]
        );
        let ends: Vec<Option<BlockEnd>> =
            spec.forward_steps().iter().map(|s| s.block_end).collect();
        let end = |block, skip| Some(BlockEnd { block, skip });
        assert_eq!(ends, [None, None, end(0, Act::A(0)), None, end(1, Act::BlockOut(0)), None]);
        assert!(!spec.forward_steps()[5].batchnorm && spec.forward_steps()[4].batchnorm);
        let back = spec.backward_steps();
        assert_eq!(back.len(), 1 + 5 * 2 + 2);
        assert_eq!(back[0], BackwardStep::Linear { layer: 5, dz: Grad::Out, dx: Some(Grad::H(2)) });
        assert_eq!(
            back[5],
            BackwardStep::Residual {
                block: 1,
                dbranch: Grad::Branch(1),
                dh: Grad::H(2),
                dskip: Grad::H(1)
            }
        );
        assert_eq!(back[12], BackwardStep::Linear { layer: 0, dz: Grad::Z(0), dx: None });
    }

    #[test]
    fn a_network_without_blocks_feeds_the_output_layer_from_the_first() {
        let spec = MlpSpec {
            joints: 1,
            visibility_input: false,
            hidden: 3,
            blocks: 0,
            dropout: 0.0,
            window: 1,
        };
        let inputs: Vec<Act> = spec.forward_steps().iter().map(|s| s.input).collect();
        assert_eq!(inputs, [Act::Input, Act::A(0)]);
        assert_eq!(
            spec.backward_steps()[1],
            BackwardStep::ActBatchnorm { layer: 0, da: Grad::H(0), dz: Grad::Z(0) }
        );
    }
}
