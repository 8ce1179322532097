//! The files a folder listing hands to a reader are regular files: a FIFO (or a socket, a device)
//! named like a keypoint file would block the reader for good (`read_to_string` on a FIFO waits
//! for a writer that never comes), so it is an error naming it instead. A symbolic link to a
//! regular file is a regular file. Likewise a dataset root handed to a loader is a folder: a
//! missing one or a file is said as such, not as "no known layout here".

use std::path::Path;

use crate::error::{Error, Result};

/// `Ok` when `path` (followed through symbolic links) is a regular file.
pub fn require_regular(path: &Path) -> Result<()> {
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if meta.is_file() {
        return Ok(());
    }
    let kind =
        if meta.is_dir() { "a folder" } else { "not a regular file (a FIFO, socket or device)" };
    Err(Error::data(path, "<file type>", format!("is {kind} but is named like a keypoint file; mvlift reads only regular files: move it away or rename it")))
}

/// An error when the dataset folder `root` (named by `key`: `--data`, `data.path`) is missing or
/// is a file: said as such, not as "no known layout here".
pub fn check_root(root: &Path, key: &str) -> Result<()> {
    if root.is_dir() {
        return Ok(());
    }
    let what = "a Panoptic root (<seq>/calibration_<seq>.json) or sequence folder, or a pose2sim project or batch (calibration/, pose/<camera>_json/)";
    let msg = if root.exists() {
        let parent = root.parent().filter(|p| !p.as_os_str().is_empty());
        let hint = parent.map_or(String::new(), |p| {
            format!(" (the folder holding this file is {})", p.display())
        });
        format!("is a file, not a folder: give the dataset's folder, {what}{hint}")
    } else {
        let cwd =
            std::env::current_dir().map_or(String::new(), |d| format!(", from {}", d.display()));
        format!(
            "does not exist (no such file or folder{}): give the dataset's folder, {what}",
            if root.is_relative() { cwd } else { String::new() }
        )
    };
    Err(Error::data(root, key, msg))
}
