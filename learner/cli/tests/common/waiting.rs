//! Waiting, with a deadline, for what the processes a test starts do: a process that hangs, or
//! a file that never fills, must fail the test, not stall the suite.

use std::process::{Child, Output};
use std::time::{Duration, Instant};

/// `child`'s output once it has exited; killed, and the test failed naming `what`, when that
/// takes longer than `timeout`.
pub fn output_within(mut child: Child, timeout: Duration, what: &str) -> Output {
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > timeout {
            let _ = child.kill();
            panic!("{what} did not end within {timeout:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

/// What `found` returns once it returns something, asked every 20 ms; the test fails with
/// `missing()` after `timeout`.
pub fn wait_until<T>(
    timeout: Duration,
    mut found: impl FnMut() -> Option<T>,
    missing: impl Fn() -> String,
) -> T {
    let start = Instant::now();
    loop {
        if let Some(value) = found() {
            return value;
        }
        assert!(
            start.elapsed() < timeout,
            "after {timeout:?}: {}",
            missing()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}
