//! mvlift: weakly-supervised 2D-to-3D human pose lifting from multi-view consistency
//! (Rochette, Russell, Bowden, BMVC 2019), trained on the GPU through wgpu compute pipelines, with
//! a plain-Rust CPU reference of the same maths.

pub mod associate;
pub mod backend;
pub mod backend_select;
pub mod bench;
pub mod camera;
pub mod check;
pub mod checkpoint;
pub mod commands;
pub mod config;
pub mod cpu;
pub mod data;
pub mod error;
pub mod eval;
pub mod export;
pub mod files;
pub mod fisheye;
pub mod gpu;
pub mod interrupt;
pub mod keypoint_sets;
pub mod loader;
pub mod loss_config;
pub mod loss_counts;
pub mod model;
pub mod predict;
pub mod prepare;
pub mod report;
pub mod skeleton;
pub mod threads;
pub mod tolerance;
pub mod train;
pub mod triangulate;
pub mod view;

pub use error::{Error, Result};
