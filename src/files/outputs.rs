//! The one rule for everything a command writes (`predict --out`, `export --onnx`, `eval --json`,
//! `train --out`, `compare --out`, `triangulate --out`, `synth --out`, `check --dump`, `view --out`):
//!
//! 1. an output that already exists is refused with an error naming it, unless `--force` is given;
//! 2. an output that is one of the same command's inputs (the same file by any path: after
//!    canonicalising, through a symbolic or a hard link), or that lies inside a folder the
//!    command reads (`--data`, `--openpose`, `--init`'s and `--mix`'s, a config's paths, and the
//!    places those folders reach through links: [`crate::files::within`]), is refused even with
//!    `--force`, and so is a folder output that holds one of its inputs: a file written inside
//!    an input could replace one of its files, or be read as one the next time (a `pred.json`
//!    among a camera's frames);
//! 3. `--force` replaces an output *file* (atomically: the old one stays whole until the new one
//!    is complete); it replaces an output *folder* only when that folder is provably an output
//!    of the same command: its marker (a run's `status.json`, a synthetic dataset's
//!    `synth_manifest.json`, or [`MARKER`]) is mvlift's JSON naming the command. A folder that is
//!    not, a user's folder holding a file of that name included, is never deleted: mvlift says
//!    so and leaves it to the user.
//!
//! Every check happens before any work is done, so a refused command has changed nothing.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::files::atomic::write_atomically;
use crate::files::lock::LOCK_FILE;
use crate::files::within;

/// The file that marks a folder as an output of one mvlift command (`{"command": "triangulate"}`),
/// for the commands whose folders have no marker of their own.
pub const MARKER: &str = "mvlift-output.json";

/// One input of a command, by the flag that named it (for messages).
#[derive(Debug, Clone, Copy)]
pub struct Input<'a> {
    pub flag: &'a str,
    pub path: &'a Path,
}

/// The inputs among `named` that were given (`None`s are left out).
pub fn inputs<'a>(named: &[(&'a str, Option<&'a Path>)]) -> Vec<Input<'a>> {
    named.iter().filter_map(|&(flag, path)| path.map(|path| Input { flag, path })).collect()
}

/// Whether `a` and `b` are the same existing file or folder, by whatever path each is named: on
/// Unix the same device and inode (so hard links count), elsewhere the same canonical path.
pub fn same_file(a: &Path, b: &Path) -> bool {
    let (Ok(x), Ok(y)) = (std::fs::metadata(a), std::fs::metadata(b)) else { return false };
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        x.dev() == y.dev() && x.ino() == y.ino()
    }
    #[cfg(not(unix))]
    {
        let _ = (x, y);
        a.canonicalize().ok() == b.canonicalize().ok()
    }
}

fn refuse(out: &Path, flag: &str, msg: impl Into<String>) -> Error {
    Error::refused(out, flag, msg)
}

/// A place an input covers: the input itself, or a place its folder reaches through a link.
struct Place {
    /// Which input, for messages (`--data P`, or the link's target and the link).
    what: String,
    path: PathBuf,
}

/// Every place of `inputs`: each input, then what the links below each input folder lead to.
fn places(inputs: &[Input]) -> Vec<Place> {
    let mut all = Vec::new();
    for i in inputs {
        let named = format!("{} {}", i.flag, i.path.display());
        for l in within::linked_from(i.path) {
            all.push(Place {
                what: format!(
                    "{}, which {named} reaches through its link {}",
                    l.target.display(),
                    l.link.display()
                ),
                path: l.target,
            });
        }
        all.insert(0, Place { what: named, path: i.path.to_path_buf() });
    }
    all
}

/// The first place of `inputs` that `out` lies inside (or is).
fn input_around(out: &Path, inputs: &[Input]) -> Option<Place> {
    places(inputs).into_iter().find(|p| within::lies_within(out, &p.path))
}

/// The rule for a file output named by `flag` (see the module docs). Also refuses a folder in
/// its place and a missing parent folder, so that nothing is computed only to fail at the write.
pub fn check_file(flag: &str, out: &Path, force: bool, inputs: &[Input]) -> Result<()> {
    if let Some(i) = inputs.iter().find(|i| same_file(i.path, out)) {
        return Err(refuse(out, flag, format!(
            "is the same file as {} {}: writing it would destroy this command's input (refused even with --force); choose another file",
            i.flag,
            i.path.display()
        )));
    }
    if let Some(p) = input_around(out, inputs) {
        return Err(refuse(out, flag, format!(
            "lies inside {}, which this command reads: a file written there could replace one of its files or be read as one (refused even with --force); write it outside that folder",
            p.what
        )));
    }
    if out.is_dir() {
        return Err(refuse(out, flag, "is a folder; give the name of the file to write"));
    }
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        if !dir.is_dir() {
            return Err(refuse(out, flag, format!("the folder {} does not exist", dir.display())));
        }
    }
    if out.exists() && !force {
        return Err(refuse(out, flag, "exists; mvlift does not replace an output without --force (give --force to replace it, or choose another name)"));
    }
    Ok(())
}

/// What a folder output's check found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Folder {
    /// Missing or empty (a lock file aside): write it.
    Fresh,
    /// An output of this command, to be replaced as `--force` asked.
    Replace,
}

/// The entries of `dir` other than mvlift's lock file, sorted, for messages; empty if `dir` is
/// missing.
pub fn entries(dir: &Path) -> Result<Vec<String>> {
    if !dir.exists() {
        return Ok(Vec::new());
    }
    let mut names = Vec::new();
    for e in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let name = e.map_err(|e| Error::io(dir, e))?.file_name().to_string_lossy().into_owned();
        if name != LOCK_FILE {
            names.push(name);
        }
    }
    names.sort();
    Ok(names)
}

/// Whether `dir` is provably an output of `command`: its marker `marker` is a JSON object naming
/// the command as mvlift writes it (`"command": "train"`; a synthetic dataset's manifest says
/// `"generator": "mvlift synth"`). A file of that name with anything else in it (a web app's
/// `status.json`, a run written before mvlift named the command) is not.
pub fn is_output_of(dir: &Path, command: &str, marker: &str) -> bool {
    let Ok(text) = std::fs::read_to_string(dir.join(marker)) else { return false };
    let Ok(v) = serde_json::from_str::<serde_json::Value>(&text) else { return false };
    let says = |key: &str, value: &str| v.get(key).and_then(|c| c.as_str()) == Some(value);
    says("command", command) || says("generator", &format!("mvlift {command}"))
}

/// Writes [`MARKER`] for `command` into `dir`.
pub fn write_marker(dir: &Path, command: &str) -> Result<()> {
    let path = dir.join(MARKER);
    let text =
        serde_json::json!({ "command": command, "mvlift_version": env!("CARGO_PKG_VERSION") })
            .to_string()
            + "\n";
    write_atomically(&path, |w| w.write_all(text.as_bytes()).map_err(|e| Error::io(&path, e)))
}

/// The input half of [`check_folder`]: an error when the folder output `out` is, lies inside or
/// holds one of `inputs` (refused even with `--force`).
pub fn check_folder_inputs(flag: &str, out: &Path, inputs: &[Input]) -> Result<()> {
    if let Some(p) = input_around(out, inputs) {
        let how =
            if within::resolve(out) == within::resolve(&p.path) { "is" } else { "lies inside" };
        return Err(refuse(out, flag, format!(
            "{how} {}, which this command reads: an output written there could replace its files or be read as one of them (refused even with --force); choose a folder outside it",
            p.what
        )));
    }
    if let Some(p) = places(inputs).into_iter().find(|p| within::lies_within(&p.path, out)) {
        return Err(refuse(out, flag, format!(
            "holds this command's input {}: writing the output here could destroy it (refused even with --force); choose another folder",
            p.what
        )));
    }
    Ok(())
}

/// The rule for a folder output named by `flag`, written by `mvlift <command>`, whose own outputs
/// hold the file `marker` (see the module docs).
pub fn check_folder(
    flag: &str,
    out: &Path,
    force: bool,
    inputs: &[Input],
    command: &str,
    marker: &str,
) -> Result<Folder> {
    if out.exists() && !out.is_dir() {
        return Err(refuse(out, flag, "is a file, not a folder; give a new or empty folder"));
    }
    check_folder_inputs(flag, out, inputs)?;
    let names = entries(out)?;
    if names.is_empty() {
        return Ok(Folder::Fresh);
    }
    let shown = listing(&names);
    let ours = is_output_of(out, command, marker);
    match (force, ours) {
        (true, true) => Ok(Folder::Replace),
        (false, true) => Err(refuse(out, flag, format!("already holds an output of `mvlift {command}` ({shown}); give --force to replace it, or choose another folder"))),
        (false, false) => Err(refuse(out, flag, format!("exists and is not empty ({shown}); give a new or empty folder"))),
        (true, false) => {
            let why = if out.join(marker).exists() {
                format!("its {marker} is not one mvlift wrote for `mvlift {command}`")
            } else {
                format!("no {marker} in it")
            };
            Err(refuse(out, flag, format!(
                "is not an output of `mvlift {command}` ({why}; it holds {shown}): --force replaces only those, so nothing was deleted; move it away yourself if it should go"
            )))
        }
    }
}

/// Takes the folder output `out` of `mvlift <command>`, written in place (not staged), under the
/// rule of [`check_folder`] with [`MARKER`]: new or empty, or an earlier output that `force`
/// replaces. It is locked while the returned lock lives, emptied under the lock when replaced,
/// and marked at once, so that `--force` can replace even an output that stopped part-way.
pub fn claim_folder(
    flag: &str,
    out: &Path,
    force: bool,
    inputs: &[Input],
    command: &str,
) -> Result<crate::files::lock::FileLock> {
    use crate::files::lock;
    // checked once before anything is created in `out`, and again under its lock
    check_folder(flag, out, force, inputs, command, MARKER)?;
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let path = out.join(LOCK_FILE);
    let held = lock::try_lock(&path)?.ok_or_else(|| {
        Error::refused(
            out,
            flag,
            format!(
                "is in use: {} is writing `mvlift {command}`'s output in it",
                lock::holder(&path)
            ),
        )
    })?;
    if check_folder(flag, out, force, inputs, command, MARKER)? == Folder::Replace {
        empty_folder(out)?;
    }
    write_marker(out, command)?;
    Ok(held)
}

/// A few names of a folder's entries, for messages.
fn listing(names: &[String]) -> String {
    const SHOWN: usize = 4;
    let mut s = names.iter().take(SHOWN).cloned().collect::<Vec<_>>().join(", ");
    if names.len() > SHOWN {
        s += &format!(" and {} more", names.len() - SHOWN);
    }
    s
}

/// Removes everything in `dir` but its lock file: a folder output being replaced in place (a run
/// folder, whose lock must stay held while it is emptied).
pub fn empty_folder(dir: &Path) -> Result<()> {
    for name in entries(dir)? {
        let p: PathBuf = dir.join(name);
        let r = if p.is_dir() && !p.is_symlink() {
            std::fs::remove_dir_all(&p)
        } else {
            std::fs::remove_file(&p)
        };
        r.map_err(|e| Error::io(&p, e))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("mvlift-outputs-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_file_output_is_refused_when_it_exists_or_is_an_input_by_any_path() {
        let d = scratch("file");
        let ck = d.join("ck.safetensors");
        std::fs::write(&ck, b"x").unwrap();
        let input = [Input { flag: "--checkpoint", path: &ck }];
        let fresh = d.join("new.onnx");
        assert!(check_file("--onnx", &fresh, false, &input).is_ok());
        let e = check_file("--onnx", &ck, true, &input).unwrap_err().to_string();
        assert!(e.contains("--checkpoint") && e.contains("even with --force"), "{e}");
        // through another path and through a hard link
        let other = d.join(".").join("ck.safetensors");
        assert!(check_file("--onnx", &other, true, &input).is_err());
        let link = d.join("hard.safetensors");
        std::fs::hard_link(&ck, &link).unwrap();
        let e = check_file("--onnx", &link, true, &input).unwrap_err().to_string();
        assert!(e.contains("same file"), "{e}");
        // an existing output: refused, then replaced with --force
        std::fs::write(&fresh, b"old").unwrap();
        let e = check_file("--onnx", &fresh, false, &input).unwrap_err().to_string();
        assert!(e.contains("new.onnx") && e.contains("--force"), "{e}");
        assert!(check_file("--onnx", &fresh, true, &input).is_ok());
        assert!(check_file("--onnx", &d, true, &input)
            .unwrap_err()
            .to_string()
            .contains("is a folder"));
        assert!(check_file("--onnx", &d.join("no/such.onnx"), true, &input)
            .unwrap_err()
            .to_string()
            .contains("does not exist"));
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_folder_output_is_replaced_only_when_it_is_this_commands_output() {
        let d = scratch("folder");
        let out = d.join("out");
        assert_eq!(
            check_folder("--out", &out, false, &[], "triangulate", MARKER).unwrap(),
            Folder::Fresh
        );
        std::fs::create_dir_all(&out).unwrap();
        std::fs::write(out.join("notes.txt"), b"mine").unwrap();
        for force in [false, true] {
            let e = check_folder("--out", &out, force, &[], "triangulate", MARKER)
                .unwrap_err()
                .to_string();
            assert!(e.contains("notes.txt"), "{e}");
        }
        write_marker(&out, "compare").unwrap();
        assert!(
            check_folder("--out", &out, true, &[], "triangulate", MARKER).is_err(),
            "another command's output"
        );
        write_marker(&out, "triangulate").unwrap();
        assert!(check_folder("--out", &out, false, &[], "triangulate", MARKER)
            .unwrap_err()
            .to_string()
            .contains("--force"));
        assert_eq!(
            check_folder("--out", &out, true, &[], "triangulate", MARKER).unwrap(),
            Folder::Replace
        );
        // never a folder holding an input, nor the input itself
        let data = out.join("data");
        std::fs::create_dir_all(&data).unwrap();
        let input = [Input { flag: "--data", path: &data }];
        for o in [&out, &data] {
            let e = check_folder("--out", o, true, &input, "triangulate", MARKER)
                .unwrap_err()
                .to_string();
            assert!(e.contains("--data") && e.contains("even with --force"), "{e}");
        }
        let _ = std::fs::remove_dir_all(&d);
    }
}
