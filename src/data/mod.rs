//! Data: multi-view frames, loaders of the real formats, the synthetic rig, batching.

pub mod batch;
pub mod batcher;
pub mod cache;
pub mod calibration;
pub mod frame;
pub mod input_norm;
pub mod json;
pub mod layout;
pub mod markers;
pub mod normalize;
pub mod openpose;
pub mod panoptic;
pub mod panoptic3d;
pub mod pose2sim;
pub mod pose2sim_calib;
pub mod pose2sim_calibration;
pub mod pose2sim_config;
pub mod pose2sim_layout;
pub mod pose2sim_write;
pub mod qualisys;
pub mod split;
pub mod split_time;
pub mod subject;
pub mod synth;
