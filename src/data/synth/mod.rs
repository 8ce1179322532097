//! The synthetic Panoptic-like rig (`mvlift synth`): a dome of 31 calibrated HD cameras (or
//! another [`rig`]: `studio4`, `webcam`, a `random` one per sequence, `rolled4`), many subjects
//! of different builds moving in the middle, their 3D truth, and OpenPose-like 2D detections of
//! them, written in exactly the Panoptic layout so that the same loader reads it.
//!
//! Rooms: [`body`] (who the people are), [`motion`] (how they move), [`rig`] (the cameras),
//! [`detector`] (what an OpenPose-like detector reports of them); [`config`] says what to
//! generate, [`generate()`] generates it, [`writer`] writes the files.
//!
//! Pipeline per sequence: [`body::subjects`] (a body shape) -> motion shots from
//! [`motion::mocap`] (retargeted clips) or [`motion::procedural`] (joint angles within limits)
//! on the shared [`body::tree`] -> [`keypoints`] (coco19 body with face points from the head
//! orientation, [`body::hands`] from the wrists and forearms) -> per camera of the [`rig`],
//! [`detector`] (projection with distortion, [`detector::occlusion`], noise, gross errors,
//! swaps, bystanders; a whole frame in [`detector::frame`]) -> [`writer`]. [`generate()`] runs
//! the sequences in parallel into a temporary folder and renames it when complete.
//!
//! Deterministic from `SynthConfig::seed`: every subject, sequence and frame draws from its own
//! RNG stream seeded from (seed, ids), so thread scheduling never changes a byte.

pub mod body;
pub mod config;
pub mod detector;
pub mod generate;
pub mod keypoints;
pub mod motion;
pub mod rig;
pub mod smooth;
pub mod writer;

pub use config::{CrowdConfig, MotionMix, Preset, SynthConfig};
pub use detector::frame::Label;
pub use detector::{DetectorStats, Family, NoiseConfig, FAMILIES};
pub use generate::{dome_for, generate, rig_for, SequenceSummary, SynthSummary, MANIFEST};
pub use rig::{DomeConfig, RigCamera, RigKind, RingSpec};
