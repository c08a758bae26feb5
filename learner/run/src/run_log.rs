//! What `hiu train` prints and logs: every line goes to the run's `train.log`, and to stdout
//! as plain lines or above a live bar.

use std::fs::File;
use std::io::{BufWriter, Write};

use crate::console;

/// How `hiu train` shows progress.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Display {
    /// Nothing on stdout (the run's train.log still gets every line).
    Quiet,
    /// One line per iteration: for logs and CI.
    Lines,
    /// One line per iteration above a live bar with rates, latest returns, alphas and ETA.
    Bar,
}

impl Display {
    /// A live bar when stdout is a terminal, plain lines otherwise; nothing when `quiet`.
    pub fn for_stdout(quiet: bool) -> Self {
        use std::io::IsTerminal;
        if quiet {
            Display::Quiet
        } else if std::io::stdout().is_terminal() {
            Display::Bar
        } else {
            Display::Lines
        }
    }
}

/// Writes lines to the run's log file and shows them (and the live bar) per `Display`.
pub struct RunLog {
    file: BufWriter<File>,
    display: Display,
    bar: Option<indicatif::ProgressBar>,
}

impl RunLog {
    pub fn new(file: File, display: Display, total_env_steps: u64) -> Self {
        let bar = (display == Display::Bar).then(|| {
            let bar = indicatif::ProgressBar::new(total_env_steps);
            let style = indicatif::ProgressStyle::with_template(
                "[{elapsed_precise}] {bar:28} {pos}/{len} env steps, {per_sec}, ETA {eta}\n{msg}",
            )
            .expect("a valid template");
            bar.set_style(style);
            bar
        });
        RunLog {
            file: BufWriter::new(file),
            display,
            bar,
        }
    }

    pub fn line(&mut self, text: &str) {
        match (&self.bar, self.display) {
            (Some(bar), _) => bar.println(text),
            (None, Display::Lines) => console::out(text),
            _ => {}
        }
        // The log is a convenience copy of what was printed; a full disk must not stop training.
        let _ = writeln!(self.file, "{text}").and_then(|_| self.file.flush());
    }

    /// A line the user must see whatever the display (stderr, even when quiet), and the log's.
    pub fn warning(&mut self, text: &str) {
        match &self.bar {
            Some(bar) => bar.suspend(|| console::err(&format!("warning: {text}"))),
            None => console::err(&format!("warning: {text}")),
        }
        let _ = writeln!(self.file, "warning: {text}").and_then(|_| self.file.flush());
    }

    pub fn progress(&self, env_steps: u64) {
        if let Some(bar) = &self.bar {
            bar.set_position(env_steps);
        }
    }

    pub fn status(&self, text: String) {
        if let Some(bar) = &self.bar {
            bar.set_message(text);
        }
    }

    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish();
        }
    }
}
