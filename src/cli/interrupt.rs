//! Ctrl-C (SIGINT) and `kill` (SIGTERM, SIGHUP) for long runs: the first one asks the run to stop at the next safe point (finished
//! work is saved); a second one exits at once (files are still never torn: every write is
//! atomic).

use crate::cli::output::note;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::OnceLock;

static STOP: AtomicBool = AtomicBool::new(false);
static INSTALLED: OnceLock<bool> = OnceLock::new();

/// Installs the handler (once per process) and returns the flag it sets.
pub fn flag() -> &'static AtomicBool {
    INSTALLED.get_or_init(|| {
        ctrlc::set_handler(|| {
            if STOP.swap(true, Ordering::SeqCst) {
                note!("\ninterrupted again: exiting now; finished work is saved");
                std::process::exit(130);
            }
            note!(
                "\ninterrupt: stopping at the next safe point and saving finished work (Ctrl-C again to quit now)"
            );
        })
        .is_ok()
    });
    &STOP
}
