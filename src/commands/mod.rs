//! CLI subcommands: each a `clap::Args` struct and a `run` function, wired in `main.rs`.

pub mod bench;
pub mod check;
pub mod compare;
pub mod eval;
pub mod export;
pub mod info;
pub mod predict;
pub mod synth;
pub mod train;
pub mod triangulate;
pub mod view;
