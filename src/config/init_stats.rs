//! `[train] init_input_stats` and `init_bn_stats`: what a run started from a checkpoint
//! (src/train/init.rs) does with the checkpoint's input statistics and batch norm.

use serde::{Deserialize, Serialize};

/// `[train] init_input_stats`: what a run started from a checkpoint normalises its input with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum InputStats {
    /// The checkpoint's mean and std of the 2D input.
    #[default]
    Keep,
    /// Mean and std refitted on this run's training split.
    Refit,
}

/// `[train] init_bn_stats`: batch norm in the training steps of a run started from a checkpoint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BnStats {
    /// The checkpoint's running statistics normalise in training too, as in evaluation, and never
    /// change (`Backend::set_frozen_batchnorm`); gamma and beta still train. A batch of one
    /// person's frames varies less than the population the model learnt from: normalising with
    /// its own statistics trains the network for inputs it will not see, and updating the running
    /// averages with them (momentum 0.1: within some 20 steps) changes the evaluated network.
    #[default]
    Frozen,
    /// Each batch's own statistics in training and the running averages updated, as in a run from
    /// scratch.
    Batch,
}
