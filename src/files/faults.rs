//! A test-only hook that makes chosen writes fail as they do on a full disk, so that the tests of
//! "nothing lost on a full disk" need no privileged set-up (a small tmpfs) and hit the exact write
//! they mean to. It is per thread: tests running in parallel in one process do not see each
//! other's rule, and the library's writers of run files, caches and outputs all write on the
//! thread that called them. Nothing outside the tests sets it: [`fail_writes`] exists only with the
//! `test-hooks` feature (every test build has it); without it [`check`] does nothing, and with it
//! and no rule set, [`check`] is one thread-local read.
//!
//! Chosen over `RLIMIT_FSIZE` (`ulimit -f` on a child process): that limit caps each file's size,
//! not the disk, so it cannot fail the second checkpoint of a run when the first, of the same
//! size, succeeded, and it kills the process with `SIGXFSZ` unless the signal is ignored.

#[cfg(feature = "test-hooks")]
use std::cell::RefCell;
use std::io;
use std::path::Path;

#[cfg(feature = "test-hooks")]
struct Rule {
    suffix: String,
    /// Matching writes still allowed to succeed.
    allowed: usize,
}

#[cfg(feature = "test-hooks")]
thread_local! {
    static RULE: RefCell<Option<Rule>> = const { RefCell::new(None) };
}

/// From now on, on this thread, writes to files whose name ends with `suffix` fail with "no space
/// left on device" once `succeed` of them have gone through; `None` lifts the rule.
#[cfg(feature = "test-hooks")]
#[doc(hidden)]
pub fn fail_writes(rule: Option<(&str, usize)>) {
    RULE.with(|r| {
        *r.borrow_mut() = rule.map(|(suffix, allowed)| Rule { suffix: suffix.to_string(), allowed })
    });
}

/// Called by mvlift's writers with the file about to be written (the destination, not a temporary
/// file beside it): the injected error when the rule says this write fails.
#[cfg(not(feature = "test-hooks"))]
pub fn check(_path: &Path) -> io::Result<()> {
    Ok(())
}

/// Called by mvlift's writers with the file about to be written (the destination, not a temporary
/// file beside it): the injected error when the rule says this write fails.
#[cfg(feature = "test-hooks")]
pub fn check(path: &Path) -> io::Result<()> {
    RULE.with(|r| {
        let mut rule = r.borrow_mut();
        let Some(rule) = rule.as_mut() else { return Ok(()) };
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        if !name.ends_with(&rule.suffix) {
            return Ok(());
        }
        if rule.allowed > 0 {
            rule.allowed -= 1;
            return Ok(());
        }
        Err(io::Error::new(
            io::ErrorKind::StorageFull,
            "No space left on device (injected by a test)",
        ))
    })
}

#[cfg(all(test, feature = "test-hooks"))]
mod tests {
    use super::*;

    #[test]
    fn the_rule_fails_matching_writes_after_the_allowed_ones_on_this_thread_only() {
        fail_writes(Some((".json", 1)));
        assert!(check(Path::new("a/b.toml")).is_ok());
        assert!(check(Path::new("a/b.json")).is_ok());
        let e = check(Path::new("a/c.json")).unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::StorageFull);
        std::thread::spawn(|| assert!(check(Path::new("d.json")).is_ok())).join().unwrap();
        fail_writes(None);
        assert!(check(Path::new("a/c.json")).is_ok());
    }
}
