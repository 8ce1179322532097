//! Data: multi-view frames, loaders of the real formats, the synthetic rig, batching.

pub mod batch;
pub mod synth;
