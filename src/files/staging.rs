//! A folder output written whole or not at all: everything goes into a temporary folder beside the
//! output (`<parent>/.<name>.tmp-<pid>`), which [`Staging::commit`] renames into place at the end.
//! Dropped without a commit (any error, a panic), the temporary folder is removed, so a failed
//! run (a full disk included) neither leaves a folder that looks complete nor one that keeps
//! filling the disk.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::files::outputs;

pub struct Staging {
    out: PathBuf,
    tmp: PathBuf,
    committed: bool,
}

/// `dir`'s parent, `.` for a bare name.
fn parent_of(dir: &Path) -> PathBuf {
    match dir.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// `<parent>/.<name>.<what>-<pid>`, beside `dir`.
fn sibling(dir: &Path, what: &str) -> PathBuf {
    let name = dir.file_name().map_or_else(|| "out".into(), |n| n.to_string_lossy().into_owned());
    parent_of(dir).join(format!(".{name}.{what}-{}", std::process::id()))
}

impl Staging {
    /// A fresh, empty temporary folder for the output `out` (one left by an earlier run of this
    /// process id is replaced); `out`'s parent is created if needed.
    pub fn create(out: &Path) -> Result<Staging> {
        let tmp = sibling(out, "tmp");
        let parent = parent_of(out);
        std::fs::create_dir_all(&parent).map_err(|e| Error::io(&parent, e))?;
        if tmp.exists() {
            std::fs::remove_dir_all(&tmp).map_err(|e| Error::io(&tmp, e))?;
        }
        std::fs::create_dir(&tmp).map_err(|e| Error::io(&tmp, e))?;
        Ok(Staging { out: out.to_path_buf(), tmp, committed: false })
    }

    /// The temporary folder to write into.
    pub fn path(&self) -> &Path {
        &self.tmp
    }

    /// Writes the output marker of `command` (see [`outputs::write_marker`]), then renames the
    /// folder to the output. The output must be missing or empty, unless `replace` (the caller
    /// checked, with [`outputs::check_folder`], that `--force` may replace it): the old folder is
    /// then moved aside first and deleted only once the new one is in place.
    pub fn commit(mut self, command: Option<&str>, replace: bool) -> Result<()> {
        if let Some(c) = command {
            outputs::write_marker(&self.tmp, c)?;
        }
        let out = self.out.clone();
        let old = sibling(&out, "old");
        let occupied = out.exists()
            && std::fs::read_dir(&out).map_err(|e| Error::io(&out, e))?.next().is_some();
        if occupied && !replace {
            return Err(Error::refused(&out, "output", "appeared while this command ran and is not empty; the new output was not put in its place"));
        }
        if occupied {
            std::fs::rename(&out, &old).map_err(|e| Error::io(&out, e))?;
        } else if out.exists() {
            std::fs::remove_dir(&out).map_err(|e| Error::io(&out, e))?;
        }
        if let Err(e) = std::fs::rename(&self.tmp, &out) {
            if occupied {
                // put the old output back where it was: nothing lost
                let _ = std::fs::rename(&old, &out);
            }
            return Err(Error::io(&out, e));
        }
        self.committed = true;
        if occupied {
            std::fs::remove_dir_all(&old).map_err(|e| Error::io(&old, e))?;
        }
        Ok(())
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        if !self.committed {
            // Best effort: the error that ended the command is the one worth reporting.
            let _ = std::fs::remove_dir_all(&self.tmp);
        }
    }
}
