//! `[data.mix]`: a second dataset whose batches are mixed into training (src/train/mix.rs),
//! e.g. the synthetic data a model was trained on, so that adapting it to a rig's footage does
//! not forget what that data taught.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MixSection {
    /// The dataset to mix in: a Panoptic root (a synthetic dataset folder, `synth-<hash>`, is
    /// one), or a pose2sim project or batch; every frame of it is used. Absent: no mixing.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub path: Option<PathBuf>,
    /// Share of the training batches drawn from it, in [0, 1): each epoch holds the training
    /// part's `n` batches and `round(n fraction / (1 - fraction))` of these, spread evenly.
    pub fraction: f64,
}

impl Default for MixSection {
    fn default() -> Self {
        MixSection { path: None, fraction: 0.5 }
    }
}
