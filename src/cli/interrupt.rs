//! Ctrl-C and SIGTERM. One handler for the whole process: a command that can stop cleanly
//! (finish the step in progress, keep what it has, mark its files incomplete) registers with
//! [`stoppable`] and polls [`requested`]; any other command ends at once with exit status 130,
//! which is safe since every file is written atomically. A second Ctrl-C always ends at once.

use std::sync::atomic::{AtomicBool, AtomicU8, Ordering};

/// Exit status of a run ended by Ctrl-C or SIGTERM (128 + SIGINT).
pub const EXIT_INTERRUPTED: i32 = 130;

/// Set by the first Ctrl-C or SIGTERM.
static REQUESTED: AtomicBool = AtomicBool::new(false);
/// Whether the running command stops by itself when asked.
static STOPPABLE: AtomicBool = AtomicBool::new(false);
/// Signals seen.
static SEEN: AtomicU8 = AtomicU8::new(0);

/// A run that was stopped by Ctrl-C or SIGTERM; `main` exits with [`EXIT_INTERRUPTED`].
#[derive(Debug, thiserror::Error)]
#[error("interrupted (Ctrl-C or SIGTERM): {0}")]
pub struct Interrupted(pub String);

/// Installs the handler (once, at start-up). Without it (another one was installed) the
/// signals keep their default action, which also ends the process.
pub fn install() {
    // If a handler cannot be installed the default action of the signals stays in force.
    let _ = ctrlc::set_handler(|| {
        let seen = SEEN.fetch_add(1, Ordering::SeqCst);
        REQUESTED.store(true, Ordering::SeqCst);
        if seen > 0 || !STOPPABLE.load(Ordering::SeqCst) {
            rotorscope::report::remove_temporaries();
            eprintln!("\ninterrupted: no file was left half-written");
            std::process::exit(EXIT_INTERRUPTED);
        }
        eprintln!(
            "\nstopping after the step or frame in progress, keeping what is done (Ctrl-C again to quit at once)…"
        );
    });
}

/// Declares that the running command polls [`requested`] and stops cleanly.
pub fn stoppable() {
    STOPPABLE.store(true, Ordering::SeqCst);
}

/// Whether Ctrl-C or SIGTERM asked the run to stop.
pub fn requested() -> bool {
    REQUESTED.load(Ordering::Relaxed)
}

/// The flag itself, for library functions that take a cancellation flag.
pub fn flag() -> &'static AtomicBool {
    &REQUESTED
}
