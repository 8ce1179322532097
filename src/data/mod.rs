//! Data: multi-view frames, loaders of the real formats, the synthetic rig, batching.

pub mod batch;
pub mod batcher;
pub mod cache;
pub mod calibration;
pub mod frame;
pub mod input_norm;
pub mod json;
pub mod layout;
pub mod normalize;
pub mod openpose;
pub mod panoptic;
pub mod panoptic3d;
pub mod people;
pub mod pose2sim;
pub mod pose2sim_calib;
pub mod pose2sim_write;
pub mod split;
pub mod subject;
pub mod synth;
