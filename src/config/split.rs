//! `[data.split]`: which frames train, validate and test. By whole sequences (the default), or,
//! for a project of one or a few trials, by cutting every sequence in time
//! (src/data/split_time.rs).

use serde::{Deserialize, Serialize};

/// How `[data.split]` cuts the dataset.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SplitBy {
    /// Whole sequences go to one part (by a stable hash of the name, or by the name lists).
    #[default]
    Sequence,
    /// Every sequence is cut on its frame numbers: the first `train` fraction trains, then `val`,
    /// then `test`, with `gap_frames` frame numbers left out between the parts.
    Time,
}

/// `[data.split]`. Ratios apply unless sequence lists are given (`by = "sequence"` only).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SplitConfig {
    /// `"sequence"` (the default) or `"time"`.
    pub by: SplitBy,
    pub train: f64,
    pub val: f64,
    pub test: f64,
    /// With `by = "time"`: frame numbers left out between two parts (15: half a second at
    /// Panoptic's 29.97 fps), so that near-identical neighbouring frames do not leak across a cut.
    pub gap_frames: u32,
    /// Explicit sequence names; when any of the three lists is non-empty, the lists decide and the
    /// ratios are ignored.
    pub train_sequences: Vec<String>,
    pub val_sequences: Vec<String>,
    pub test_sequences: Vec<String>,
}

/// The default `gap_frames`: half a second at 29.97 fps.
pub const DEFAULT_GAP_FRAMES: u32 = 15;

impl SplitConfig {
    /// True when the split is given by sequence names rather than ratios.
    pub fn is_explicit(&self) -> bool {
        !(self.train_sequences.is_empty()
            && self.val_sequences.is_empty()
            && self.test_sequences.is_empty())
    }
}

impl Default for SplitConfig {
    fn default() -> Self {
        SplitConfig {
            by: SplitBy::Sequence,
            train: 0.8,
            val: 0.1,
            test: 0.1,
            gap_frames: DEFAULT_GAP_FRAMES,
            train_sequences: Vec::new(),
            val_sequences: Vec::new(),
            test_sequences: Vec::new(),
        }
    }
}
