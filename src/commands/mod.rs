//! CLI subcommands.

pub mod synth;
