//! Where a path lies, for the output rule (`outputs.rs`): paths compared the same
//! way whether they exist yet or not, and the places an input folder reaches through symbolic
//! links below it (a camera folder linked in from another disk is read as part of the dataset,
//! so an output there would write into the input as surely as one inside the folder itself).

use std::collections::BTreeSet;
use std::path::{Component, Path, PathBuf};

/// How many folder levels below an input folder its links are looked for (a pose2sim batch's
/// camera folders are 4 or 5 levels down; Panoptic's keypoint files 3).
const MAX_DEPTH: usize = 10;

/// How many entries the walk reads at most, so that a huge folder given as an input cannot make
/// the check itself take long (a whole Panoptic sequence, 31 cameras x 10 000 frames, is far
/// below it).
const MAX_ENTRIES: usize = 4_000_000;

/// `path` made absolute, its longest existing ancestor canonicalised (links resolved), the rest
/// appended as written: `.` dropped and `..` taken lexically (a part that does not exist yet is
/// no link). So `out/new/file.json` and an existing folder compare as the places they are or will
/// be.
pub fn resolve(path: &Path) -> PathBuf {
    let absolute = if path.is_absolute() {
        path.to_path_buf()
    } else {
        std::env::current_dir().unwrap_or_default().join(path)
    };
    let mut existing = absolute.as_path();
    let mut rest: Vec<Component> = Vec::new();
    let base = loop {
        if let Ok(c) = existing.canonicalize() {
            break c;
        }
        match (existing.parent(), existing.components().next_back()) {
            (Some(parent), Some(last)) => {
                rest.push(last);
                existing = parent;
            }
            _ => break PathBuf::from("/"),
        }
    };
    let mut out = base;
    for c in rest.into_iter().rev() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                out.pop();
            }
            other => out.push(other.as_os_str()),
        }
    }
    out
}

/// Whether `inner` is `outer` or lies anywhere below it (both [`resolve`]d).
pub fn lies_within(inner: &Path, outer: &Path) -> bool {
    resolve(inner).starts_with(resolve(outer))
}

/// A place an input folder reaches through a symbolic link below it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Linked {
    /// The link, as found below the folder.
    pub link: PathBuf,
    /// Where it leads (canonical), outside the folder.
    pub target: PathBuf,
}

/// The places outside `dir` that the links below it lead to (files or folders; the folders
/// walked in turn), nearest first. Empty for a file or a missing path. Broken links lead
/// nowhere and are left out.
pub fn linked_from(dir: &Path) -> Vec<Linked> {
    let Ok(root) = dir.canonicalize() else { return Vec::new() };
    if !root.is_dir() {
        return Vec::new();
    }
    let mut walked: BTreeSet<PathBuf> = BTreeSet::from([root.clone()]);
    let mut found = Vec::new();
    let mut queue = std::collections::VecDeque::from([(root, 0usize)]);
    let mut entries = 0usize;
    while let Some((folder, depth)) = queue.pop_front() {
        let Ok(read) = std::fs::read_dir(&folder) else { continue };
        for entry in read.flatten() {
            entries += 1;
            if entries > MAX_ENTRIES {
                return found;
            }
            let Ok(kind) = entry.file_type() else { continue };
            let path = entry.path();
            let next = if kind.is_symlink() {
                let Ok(target) = path.canonicalize() else { continue };
                if walked.iter().any(|w| target.starts_with(w)) {
                    continue; // leads back into a folder already walked
                }
                found.push(Linked { link: path, target: target.clone() });
                target
            } else if kind.is_dir() {
                path
            } else {
                continue;
            };
            if depth + 1 < MAX_DEPTH && next.is_dir() && walked.insert(next.clone()) {
                queue.push_back((next, depth + 1));
            }
        }
    }
    found
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_not_yet_written_compare_as_the_place_they_will_be() {
        let d = std::env::temp_dir().join(format!("mvlift-within-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        let data = d.join("data");
        std::fs::create_dir_all(data.join("pose/cam01_json")).unwrap();
        assert!(lies_within(&data.join("pose/cam01_json/new.json"), &data));
        assert!(lies_within(&data.join("pose/../not/yet/x.json"), &data));
        assert!(lies_within(&d.join("./data/./x"), &data));
        assert!(!lies_within(&d.join("data-3d"), &data), "a sibling with a longer name");
        assert!(!lies_within(&data.join("../elsewhere.json"), &data));
        // a camera folder linked in from elsewhere: its target is a place the folder reaches
        let other = d.join("other-disk/cam02");
        std::fs::create_dir_all(&other).unwrap();
        #[cfg(unix)]
        {
            std::os::unix::fs::symlink(&other, data.join("pose/cam02_json")).unwrap();
            std::os::unix::fs::symlink(&data, data.join("pose/loop")).unwrap();
            let linked = linked_from(&data);
            assert_eq!(linked.len(), 1, "{linked:?}");
            assert_eq!(linked[0].target, other.canonicalize().unwrap());
            assert!(lies_within(&data.join("pose/cam02_json/x.json"), &other));
        }
        let _ = std::fs::remove_dir_all(&d);
    }
}
