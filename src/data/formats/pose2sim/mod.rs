//! pose2sim's formats (see docs/pose2sim.md): where a project or batch keeps its trials
//! ([`layout`]: the one discovery, for the loader and `mvlift predict`), which calibration a
//! trial has ([`calibration`]) and the TOML calibration reader and writer ([`toml_calib`], its
//! keys in [`keys`]; Qualisys' is [`crate::data::formats::qualisys`]), the `Config.toml` keys
//! ([`config`]), the TRC markers of each keypoint set ([`markers`]) and the batch writer
//! ([`write`]).

pub mod calibration;
pub mod config;
pub mod keys;
pub mod layout;
pub mod markers;
pub mod toml_calib;
pub mod write;
