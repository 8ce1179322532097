//! CLI subcommands.

pub mod synth;
pub mod triangulate;
