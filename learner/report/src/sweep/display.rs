//! What `hiu sweep` prints: a line per run started, skipped, finished, stopped or failed, and
//! on a terminal an overall bar of env steps with the ETA (plain lines otherwise, the ETA in
//! each run's `done` line).

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use super::grid::SweepRun;
use hiu_run::progress::ProgressTable;
use hiu_run::progress_file::PROGRESS_FILE;

pub struct SweepDisplay {
    /// Per run: its folder, total env steps, env steps done, whether finished.
    dirs: Vec<PathBuf>,
    totals: Vec<u64>,
    done: Vec<u64>,
    finished: Vec<bool>,
    names: Vec<String>,
    /// Env steps done when the sweep started, and when: the ETA counts only this sweep's.
    start_steps: u64,
    start: Instant,
    last_update: Option<Instant>,
    bar: Option<indicatif::ProgressBar>,
}

/// Env steps in run folder `dir`'s progress.csv so far (0 before its first row).
fn env_steps(dir: &Path) -> u64 {
    ProgressTable::read(&dir.join(PROGRESS_FILE))
        .ok()
        .and_then(|t| t.column("env_steps")?.last().copied().flatten())
        .map_or(0, |s| s as u64)
}

impl SweepDisplay {
    pub fn new(runs: &[SweepRun], out: &Path) -> Self {
        let dirs: Vec<PathBuf> = runs.iter().map(|r| out.join(&r.name)).collect();
        let totals: Vec<u64> = runs
            .iter()
            .map(|r| r.config.total_env_steps() as u64)
            .collect();
        let done: Vec<u64> = dirs
            .iter()
            .zip(&totals)
            .map(|(d, &t)| env_steps(d).min(t))
            .collect();
        let bar = std::io::stdout().is_terminal().then(|| {
            let bar = indicatif::ProgressBar::new(totals.iter().sum());
            let style = indicatif::ProgressStyle::with_template(
                "[{elapsed_precise}] {bar:28} {pos}/{len} env steps, ETA {eta}\n{msg}",
            )
            .expect("a valid template");
            bar.set_style(style);
            bar.set_position(done.iter().sum());
            bar.reset_eta();
            bar
        });
        SweepDisplay {
            start_steps: done.iter().sum(),
            start: Instant::now(),
            last_update: None,
            finished: vec![false; runs.len()],
            names: runs.iter().map(|r| r.name.clone()).collect(),
            dirs,
            totals,
            done,
            bar,
        }
    }

    pub fn line(&self, text: &str) {
        match &self.bar {
            Some(bar) => bar.println(text),
            None => hiu_run::console::out(text),
        }
    }

    /// Run `index` is finished (now, or found so): `text` with the count and the ETA.
    pub fn finished(&mut self, index: usize, text: &str) {
        self.finished[index] = true;
        self.done[index] = self.totals[index];
        let n = self.finished_runs();
        let eta = self
            .eta()
            .map_or(String::new(), |s| format!(", ETA {}", duration(s)));
        self.line(&format!("[{n}/{}] {text}{eta}", self.finished.len()));
        self.set_position();
    }

    pub fn finished_runs(&self) -> usize {
        self.finished.iter().filter(|&&f| f).count()
    }

    /// Reads the running runs' env steps again (once a second at most).
    pub fn update(&mut self, running: &[usize]) {
        if self
            .last_update
            .is_some_and(|t| t.elapsed() < Duration::from_secs(1))
        {
            return;
        }
        self.last_update = Some(Instant::now());
        for &i in running {
            self.done[i] = env_steps(&self.dirs[i]).min(self.totals[i]);
        }
        self.set_position();
        if let Some(bar) = &self.bar {
            let names: Vec<&str> = running.iter().map(|&i| self.names[i].as_str()).collect();
            bar.set_message(format!("running: {}", names.join(", ")));
        }
    }

    fn set_position(&self) {
        if let Some(bar) = &self.bar {
            bar.set_position(self.done.iter().sum());
        }
    }

    /// Seconds left at this sweep's rate so far; `None` before it has done anything.
    fn eta(&self) -> Option<f64> {
        let done: u64 = self.done.iter().sum();
        let total: u64 = self.totals.iter().sum();
        let since = done.saturating_sub(self.start_steps);
        (since > 0)
            .then(|| self.start.elapsed().as_secs_f64() * (total - done) as f64 / since as f64)
    }

    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

/// `1h02m`, `12m05s` or `40s`.
pub(super) fn duration(secs: f64) -> String {
    let s = secs.round() as u64;
    match (s / 3600, s % 3600 / 60, s % 60) {
        (0, 0, s) => format!("{s}s"),
        (0, m, s) => format!("{m}m{s:02}s"),
        (h, m, _) => format!("{h}h{m:02}m"),
    }
}
