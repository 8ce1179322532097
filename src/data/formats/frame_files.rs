//! The files a folder listing hands to a reader are regular files: a FIFO (or a socket, a device)
//! named like a keypoint file would block the reader for good (`read_to_string` on a FIFO waits
//! for a writer that never comes), so it is an error naming it instead. A symbolic link to a
//! regular file is a regular file.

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
