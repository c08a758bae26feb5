//! Lines for the terminal that never stop the program. `println!` panics when stdout is closed
//! or its disk is full, and a training must outlive the terminal it was started from (its
//! train.log records every line); a failed write to the terminal is dropped.

use std::io::{self, Write};

/// `text` and a newline on stdout.
pub fn out(text: &str) {
    let _ = writeln!(io::stdout().lock(), "{text}");
}

/// `text` as it is on stdout.
pub fn out_text(text: &str) {
    let mut stdout = io::stdout().lock();
    let _ = stdout
        .write_all(text.as_bytes())
        .and_then(|()| stdout.flush());
}

/// `text` and a newline on stderr.
pub fn err(text: &str) {
    let _ = writeln!(io::stderr().lock(), "{text}");
}
