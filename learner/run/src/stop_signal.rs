//! Ctrl-C and SIGTERM for the in-process loop: the first one asks the run to stop at the next
//! env step (it then writes a checkpoint and its results); the multi-process learner gets the
//! same from its iceoryx2 node.

use std::sync::atomic::{AtomicBool, Ordering};

static REQUESTED: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    REQUESTED.store(true, Ordering::Relaxed);
}

/// Routes SIGINT and SIGTERM to `requested()` instead of ending the process.
pub fn install() {
    let handler = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
    // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, handler);
        libc::signal(libc::SIGTERM, handler);
    }
}

/// Whether a stop was asked for since `install()`.
pub fn requested() -> bool {
    REQUESTED.load(Ordering::Relaxed)
}
