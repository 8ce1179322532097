//! mvlift: weakly-supervised 2D-to-3D human pose lifting from multi-view consistency
//! (Rochette, Russell, Bowden, BMVC 2019), trained on the GPU through wgpu compute pipelines, with
//! a plain-Rust CPU reference of the same maths.

pub mod error;
pub mod data;
pub mod skeleton;
pub mod camera;
pub mod triangulate;
pub mod commands;

pub use error::{Error, Result};
