//! Runs with actor processes (Rust or Python ones): the tests take turns on the machine, wait
//! for `hiu train` with a deadline, read the actors' stop lines, and leave no shared memory.

use std::path::Path;
use std::process::Child;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use hiu_shared::wire::Transport;

use super::waiting::output_within;

/// The machine has few cores: the trainings of a test binary take turns (some tests run two).
pub static MACHINE: Mutex<()> = Mutex::new(());

/// Waits for a run that must succeed; returns its stderr.
pub fn finish(child: Child, timeout: Duration) -> String {
    let (success, stderr) = wait_for(child, timeout);
    assert!(success, "hiu train failed: {stderr}");
    stderr
}

/// Waits for a run that must fail; returns its stderr.
pub fn finish_failing(child: Child, timeout: Duration) -> String {
    let (success, stderr) = wait_for(child, timeout);
    assert!(!success, "hiu train succeeded: {stderr}");
    stderr
}

/// Whether the process exited with success, and its stderr.
fn wait_for(child: Child, timeout: Duration) -> (bool, String) {
    let start = Instant::now();
    let out = output_within(child, timeout, "hiu train");
    println!(
        "hiu train ended after {:.1} s",
        start.elapsed().as_secs_f64()
    );
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).to_string(),
    )
}

/// The run's iceoryx2 transport (its folder created if need be).
pub fn transport_of(run: &Path) -> Transport {
    std::fs::create_dir_all(run).unwrap();
    Transport::create_for_run(run).unwrap()
}

/// Nothing of the run's prefix is left in /dev/shm or iceoryx2's folder; removes the run (and
/// the config a test wrote next to it).
pub fn assert_clean_and_remove(transport: &Transport, run: &Path) {
    assert!(
        !transport.has_files(),
        "iceoryx2 files of prefix {} remain",
        transport.prefix()
    );
    std::fs::remove_dir_all(run).unwrap();
    let _ = std::fs::remove_file(run.with_extension("toml"));
}

/// The number after "sent " in an actor's stop line for `pid` in `log`, and whether the line
/// says all of them were acknowledged.
pub fn sent_batches(log: &str, pid: &str) -> (f64, bool) {
    let line = log
        .lines()
        .find(|l| l.contains(&format!("(pid {pid}) stopped")))
        .unwrap_or_else(|| panic!("no stop line for pid {pid}: {log}"));
    let n = line
        .split("sent ")
        .nth(1)
        .unwrap()
        .split(' ')
        .next()
        .unwrap();
    (n.parse().unwrap(), line.contains("all acknowledged"))
}
