//! The people of a synthetic dataset: [`tree`] (the 21-joint body every motion source moves, and
//! the stage and world frames), [`subjects`] (each subject's build), [`hands`] (the hand
//! keypoints hanging from the wrists).

pub mod hands;
pub mod subjects;
pub mod tree;
