//! How mvlift treats the files it writes and the folders it works in, in one place:
//!
//! - [`outputs`]: the rule every command's output obeys (an existing output is refused unless
//!   `--force`; an output that is one of the command's inputs, or lies inside one, is refused
//!   even with `--force`); [`within`]: where a path lies, and where an input folder's links lead;
//! - [`staging`]: a folder output is written into a temporary folder beside it and renamed into
//!   place at the end, the temporary folder removed on every error;
//! - [`lock`]: OS file locks (released when the process dies) on run folders and on datasets or
//!   caches being written, so two processes never write one folder at once;
//! - [`atomic`]: one file written into a temporary file beside it and renamed over it, so that
//!   no reader sees half of it (checkpoints, configs, reports, pages, caches);
//! - [`checksum`]: SHA-256 of what a cache or a checkpoint holds, checked when it is read;
//! - [`faults`]: a test-only hook that makes a chosen write fail as a full disk does.

pub mod atomic;
pub mod checksum;
pub mod faults;
pub mod lock;
pub mod outputs;
pub mod staging;
pub mod within;
