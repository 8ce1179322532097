//! Data: multi-view frames, loaders of the real formats, the synthetic rig, batching.

pub mod batch;
pub mod frame;
pub mod openpose;
pub mod panoptic;
pub mod subject;
pub mod split;
pub mod normalize;
pub mod batcher;
pub mod cache;
pub mod panoptic3d;
pub mod synth;
