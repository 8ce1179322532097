//! The synthetic Panoptic-like rig (`mvlift synth`): a dome of 31 calibrated HD cameras (or
//! another [`rigs`] rig: `studio4`, `webcam`, a `random` one per sequence), many subjects of
//! different builds moving in the middle, their 3D truth, and OpenPose-like 2D detections of
//! them, written in exactly the Panoptic layout so that the same loader reads it.
//!
//! Pipeline per sequence: [`subjects`] (a body shape) -> motion shots from [`mocap`] (retargeted
//! clips) or [`procedural`] (joint angles within limits) on the shared [`body`] tree ->
//! [`keypoints`] (coco19 body with face points from the head orientation, [`hands`] from the
//! wrists and forearms) -> per camera of the [`rig`], [`detector`] (projection with distortion,
//! [`occlusion`], noise, gross errors, swaps, bystanders) -> [`writer`]. [`generate()`] runs the
//! sequences in parallel into a temporary folder and renames it when complete.
//!
//! Deterministic from `SynthConfig::seed`: every subject, sequence and frame draws from its own
//! RNG stream seeded from (seed, ids), so thread scheduling never changes a byte.

pub mod body;
pub mod config;
pub mod crowd;
pub mod detector;
pub mod family;
pub mod generate;
pub mod hands;
pub mod keypoints;
pub mod mocap;
pub mod noise;
pub mod occlusion;
pub mod placed;
pub mod procedural;
pub mod rig;
pub mod rigs;
pub mod sequence;
pub mod smooth;
pub mod stats;
pub mod subjects;
pub mod writer;

pub use config::{CrowdConfig, MotionMix, SynthConfig};
pub use crowd::Label;
pub use detector::{DetectorStats, Family, NoiseConfig, FAMILIES};
pub use generate::{dome_for, generate, rig_for, SequenceSummary, SynthSummary, MANIFEST};
pub use rig::{DomeConfig, RigCamera};
pub use rigs::{RigKind, RingSpec};
