//! What a prediction is scored against: the dataset's 3D truth, or the 3D triangulated from the
//! 2D detections (the only 3D a weakly-supervised user has). The test split is scored against
//! the truth when there is one; `[train] select_on` says which one validation (early stopping and
//! the `best` checkpoint) uses.

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Reference {
    Truth,
    Triangulated,
}

impl Reference {
    /// The reference used when `self` is wanted: the truth only where the frames have it.
    pub fn given(self, has_truth: bool) -> Reference {
        if self == Reference::Truth && has_truth {
            Reference::Truth
        } else {
            Reference::Triangulated
        }
    }

    /// What a heading says the scores are against.
    pub fn described(self) -> &'static str {
        match self {
            Reference::Truth => "the 3D truth",
            Reference::Triangulated => "the 3D triangulated from the detections",
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Reference::Truth => "truth",
            Reference::Triangulated => "triangulated",
        }
    }
}
