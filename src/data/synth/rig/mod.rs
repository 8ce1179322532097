//! The cameras that film a synthetic dataset: [`camera`] (one calibrated camera, and what every
//! rig builds its cameras with), [`dome`] (the Panoptic-like dome), [`rings`] (a ring of a few
//! cameras: `studio4`, `webcam`, and the `random` rig drawn per sequence in [`rings::wide`]),
//! [`placed`] (the hand-placed `rolled4`).

pub mod camera;
pub mod dome;
pub mod placed;
pub mod rings;

pub use camera::RigCamera;
pub use dome::DomeConfig;
pub use rings::{RigKind, RingSpec};
