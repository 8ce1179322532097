//! Exclusive OS file locks (`flock` on Linux, through `std::fs::File::try_lock`), held for as long
//! as the [`FileLock`] lives and released by the OS when the process ends however it ends (a kill
//! included), so a crashed run never leaves a folder locked for good.
//!
//! Lock files are never deleted: removing one while another process waits on it would let a third
//! take a fresh lock on a new file beside the waiting one. They hold the holder's process id, so
//! that a refusal can say who holds the lock.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Seek, Write};
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// The name of a run folder's or an output folder's own lock file.
pub const LOCK_FILE: &str = ".mvlift.lock";

/// A lock held by this process.
#[derive(Debug)]
pub struct FileLock {
    /// Kept open: closing the file would release the lock.
    _file: File,
    pub path: PathBuf,
}

fn open(path: &Path) -> Result<File> {
    OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(path)
        .map_err(|e| Error::io(path, e))
}

/// Records this process as the holder (best effort: the lock itself is what counts).
fn held(mut file: File, path: &Path) -> FileLock {
    let _ = file
        .set_len(0)
        .and_then(|_| file.rewind())
        .and_then(|_| writeln!(file, "process {}", std::process::id()));
    FileLock { _file: file, path: path.to_path_buf() }
}

/// Takes the lock at `path` (the file is created if needed), or `None` when another process holds
/// it. A filesystem without locks (some network mounts) gives the lock as if taken.
pub fn try_lock(path: &Path) -> Result<Option<FileLock>> {
    let file = open(path)?;
    match file.try_lock() {
        Ok(()) => Ok(Some(held(file, path))),
        Err(TryLockError::WouldBlock) => Ok(None),
        Err(TryLockError::Error(e)) if e.kind() == std::io::ErrorKind::Unsupported => {
            Ok(Some(FileLock { _file: file, path: path.to_path_buf() }))
        }
        Err(TryLockError::Error(e)) => Err(Error::io(path, e)),
    }
}

/// Takes the lock at `path`, waiting for the process that holds it; `waiting` is called once,
/// with the holder, before waiting (to say why nothing happens).
pub fn lock_waiting(path: &Path, waiting: impl FnOnce(&str)) -> Result<FileLock> {
    if let Some(lock) = try_lock(path)? {
        return Ok(lock);
    }
    waiting(&holder(path));
    let file = open(path)?;
    file.lock().map_err(|e| Error::io(path, e))?;
    Ok(held(file, path))
}

/// Who holds the lock at `path`, as its file says (`process 1234`), for messages.
pub fn holder(path: &Path) -> String {
    match std::fs::read_to_string(path) {
        Ok(text) if !text.trim().is_empty() => text.trim().to_string(),
        _ => "another process".to_string(),
    }
}

/// The lock file of a folder being written as a whole by one process (a dataset being generated):
/// `<parent>/.<name>.lock`, beside it, so that it survives the folder being replaced.
pub fn beside(dir: &Path) -> PathBuf {
    let name =
        dir.file_name().map_or_else(|| "folder".into(), |n| n.to_string_lossy().into_owned());
    dir.with_file_name(format!(".{name}.lock"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_held_lock_is_refused_until_released() {
        let dir = std::env::temp_dir().join(format!("mvlift-lock-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(LOCK_FILE);
        let first = try_lock(&path).unwrap().expect("free");
        // flock locks belong to the open file, so a second open in this process contends too
        assert!(try_lock(&path).unwrap().is_none());
        assert_eq!(holder(&path), format!("process {}", std::process::id()));
        drop(first);
        assert!(try_lock(&path).unwrap().is_some());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
