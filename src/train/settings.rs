//! What a config means for the pieces a training run drives: the network's spec, and the losses
//! and Adam's hyper-parameters of an epoch. (The synthetic rig's settings are made in
//! `prepare.rs`, with the dataset.)

use crate::backend::AdamHyper;
use crate::config::Config;
use crate::loss_config::{LossConfig, Projection};
use crate::model::MlpSpec;

/// The network for a skeleton of `joints` joints.
pub fn mlp_spec(cfg: &Config, joints: usize) -> MlpSpec {
    MlpSpec {
        joints,
        visibility_input: cfg.model.visibility_input,
        hidden: cfg.model.hidden,
        blocks: cfg.model.blocks,
        dropout: cfg.model.dropout as f32,
        window: cfg.model.window,
    }
}

/// The losses during epoch `epoch` (0-based): orthographic projection for the first
/// `ortho_epochs`, perspective after.
pub fn loss_at(cfg: &Config, epoch: usize) -> LossConfig {
    let l = &cfg.loss;
    LossConfig {
        supervision: l.supervision,
        projection: if l.orthographic_at(epoch) {
            Projection::Orthographic
        } else {
            Projection::Perspective
        },
        lambda: l.lambda as f32,
        delta: l.huber_delta as f32,
        length_unit: l.length_unit,
        detach_mean: l.detach_mean,
        min_depth_mm: l.min_depth_mm as f32,
    }
}

/// Adam during epoch `epoch`: the learning rate decayed by `gamma^epoch`.
pub fn adam_at(cfg: &Config, epoch: usize) -> AdamHyper {
    let o = &cfg.optim;
    AdamHyper {
        lr: o.lr_at(epoch) as f32,
        beta1: o.beta1 as f32,
        beta2: o.beta2 as f32,
        eps: o.eps as f32,
        weight_decay: o.weight_decay as f32,
    }
}
