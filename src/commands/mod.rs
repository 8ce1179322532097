//! CLI subcommands.

pub mod triangulate;
