//! `mvlift check`: one weak step per projection and one strong step on a seeded random batch, on
//! the GPU and on the CPU reference from the same starting point, compared tensor by tensor (every
//! loss term, every parameter gradient, the parameters and batch-norm statistics after the step),
//! each with its own tolerance. `dump` writes the step's inputs and the reference's numbers as
//! safetensors files with a README, for checking an independent implementation of the paper.
//!
//! - [`random_batch`]: the seeded random batch of the loss inputs, cameras and targets (shared with
//!   the benchmark and the loss, geometry and backend tests)
//! - [`run`]: preparing the inputs and running the cases on both backends
//! - [`compare`]: the per-tensor comparison and its tolerances
//! - [`table`]: the fixed-width report
//! - [`dump`]: the safetensors files and their README

pub mod compare;
pub mod dump;
pub mod random_batch;
pub mod run;
pub mod table;

pub use compare::{compare_step, StepResult, TensorCheck};
pub use run::{run_check, CheckOptions, CheckReport};
