//! Ctrl-C and SIGTERM during a training: the first one asks the run to stop, and the training loop
//! (which checks [`requested`] between two optimiser steps and after preparing the dataset) marks
//! its folder `interrupted` with the epochs and steps it did, and exits non-zero; `--resume`
//! continues it from its `last` checkpoint. A second signal quits at once (exit status 130),
//! for a run stuck somewhere the flag is not checked; its folder then still says `running`, but
//! its lock is free, which is how a dead run is told from a live one.
//!
//! Only `mvlift train` and `mvlift compare` install the handlers; every other command keeps the
//! default action and ends at once: its outputs are written atomically or through a staging
//! folder, so nothing half-written is ever in an output's place (a `.NAME.tmp-PID` beside it may
//! stay behind).

use std::sync::atomic::{AtomicBool, Ordering};

static REQUESTED: AtomicBool = AtomicBool::new(false);

/// Exit status of a process ended by a second signal: 128 + SIGINT, as shells report Ctrl-C.
pub const EXIT_AT_ONCE: i32 = 130;

/// Installs the handlers of SIGINT and SIGTERM (see the module docs).
pub fn install() -> std::io::Result<()> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    for sig in [SIGINT, SIGTERM] {
        // the shutdown first: it fires only when the flag was already set by an earlier signal
        signal_hook::flag::register_conditional_shutdown(sig, EXIT_AT_ONCE, &REQUESTED)?;
        signal_hook::flag::register(sig, &REQUESTED)?;
    }
    Ok(())
}

/// Whether a stop was asked for.
pub fn requested() -> bool {
    REQUESTED.load(Ordering::SeqCst)
}
