//! Damaged checkpoints: refused by file (by `hiu eval` and by a resume, which uses the newest
//! intact one and keeps the refused ones aside), and a kill while a checkpoint is written costs
//! at most that checkpoint.

// Not every helper of the shared test modules serves these tests.
#[allow(dead_code)]
mod common;

use common::checkpoints;

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use hiu_run::checkpoint::{CHECKPOINTS_DIR, META_FILE};
use hiu_run::state::{REPLAY_FILE, STATE_FILE};
use hiu_run::train::{no_pictures, train, Display};

use checkpoints::{
    checkpoint_dir, checkpoint_names, config, final_state, nav_config, progress, stopped_copy,
};
use common::{hiu, temp_dir};

/// `hiu train --resume run`, quietly; returns (success, stderr).
fn resume_cli(run: &Path) -> (bool, String) {
    let out = hiu(&["train", "--resume", run.to_str().unwrap(), "--quiet"]);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!stderr.contains("panicked"), "{stderr}");
    (out.status.success(), stderr)
}

/// Run `run`, a copy of `whole` stopped after checkpoint 5 with checkpoints 1-4 copied back,
/// with three checkpoints damaged. Newest: the state file cut short. Next: one byte flipped in
/// the replay buffer. Next: one byte flipped in checkpoint.toml, in a number. Returns the three
/// damaged files, newest first.
fn damage_checkpoints(whole: &Path, run: &Path) -> [PathBuf; 3] {
    stopped_copy(whole, run, "iter-000005");
    for k in 1..5 {
        let name = format!("iter-{k:06}");
        let dir = checkpoint_dir(run, &name);
        fs::create_dir(&dir).unwrap();
        for file in [STATE_FILE, REPLAY_FILE, META_FILE] {
            fs::copy(checkpoint_dir(whole, &name).join(file), dir.join(file)).unwrap();
        }
    }
    let state5 = checkpoint_dir(run, "iter-000005").join(STATE_FILE);
    let bytes = fs::read(&state5).unwrap();
    fs::write(&state5, &bytes[..bytes.len() - 1000]).unwrap();
    let replay4 = checkpoint_dir(run, "iter-000004").join(REPLAY_FILE);
    let mut bytes = fs::read(&replay4).unwrap();
    let at = bytes.len() - 77;
    bytes[at] ^= 0x10;
    fs::write(&replay4, bytes).unwrap();
    let meta3 = checkpoint_dir(run, "iter-000003").join(META_FILE);
    let text = fs::read_to_string(&meta3).unwrap();
    fs::write(&meta3, text.replace("env_steps = 300", "env_steps = 301")).unwrap();
    [state5, replay4, meta3]
}

#[test]
fn damaged_checkpoints_are_refused_by_file_and_resume_uses_the_newest_intact_one() {
    let mut config = nav_config();
    config.train.iterations = 5;
    let whole = temp_dir("damaged-whole");
    train(&config, &whole, Display::Quiet, no_pictures).unwrap();
    let run = temp_dir("damaged");
    let [state5, replay4, meta3] = damage_checkpoints(&whole, &run);

    // Evaluating a damaged checkpoint is refused by file, too.
    let out = hiu(&[
        "eval",
        run.to_str().unwrap(),
        "--checkpoint",
        checkpoint_dir(&run, "iter-000005").to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.starts_with(&format!("error: {} is ", state5.display())),
        "{stderr}"
    );

    let (ok, stderr) = resume_cli(&run);
    assert!(ok, "{stderr}");
    let expected = [
        format!(
            "{} is {} bytes, checkpoint.toml says {} (truncated?)",
            state5.display(),
            bytes_len(&whole, "iter-000005") - 1000,
            bytes_len(&whole, "iter-000005")
        ),
        format!(
            "{}: checksum mismatch (the file is damaged)",
            replay4.display()
        ),
        format!(
            "{}: checksum mismatch (the file is damaged)",
            meta3.display()
        ),
        format!(
            "resuming from the newest intact checkpoint, {}",
            checkpoint_dir(&run, "iter-000002").display()
        ),
    ];
    for line in &expected {
        assert!(
            stderr.contains(line.as_str()),
            "expected '{line}' in:\n{stderr}"
        );
    }
    assert_eq!(stderr.lines().count(), 4, "{stderr}");
    // The refused ones are kept aside, the redone ones written anew; the run is the same.
    for k in 3..=5 {
        assert!(run
            .join(CHECKPOINTS_DIR)
            .join(format!("iter-{k:06}.refused"))
            .is_dir());
    }
    assert_eq!(progress(&run), progress(&whole));
    assert_eq!(final_state(&run, 5), final_state(&whole, 5));

    // With nothing intact left, resume stops with one line.
    for k in 1..=5 {
        let meta = checkpoint_dir(&run, &format!("iter-{k:06}")).join(META_FILE);
        if meta.exists() {
            fs::write(&meta, "checksum = \"crc32:00000000\"\n").unwrap();
        }
    }
    let (ok, stderr) = resume_cli(&run);
    assert!(!ok);
    assert!(
        stderr
            .lines()
            .last()
            .unwrap()
            .starts_with("error: no intact checkpoint left in"),
        "{stderr}"
    );
    for dir in [whole, run] {
        fs::remove_dir_all(dir).unwrap();
    }
}

/// The size of checkpoint `name`'s state file.
fn bytes_len(run: &Path, name: &str) -> u64 {
    fs::metadata(checkpoint_dir(run, name).join(STATE_FILE))
        .unwrap()
        .len()
}

/// Checkpoint 2's folder while it is being written.
fn tmp(run: &Path) -> PathBuf {
    run.join(CHECKPOINTS_DIR).join(".tmp-iter-000002")
}

/// After `point` of checkpoint 2's write was killed: checkpoint 1 is intact and loads, an
/// interrupted checkpoint 2 is never listed, and the resume continues the rows and the counters,
/// and cleans up.
fn assert_checkpoint_1_loads_and_the_resume_goes_on(run: &Path, point: &str) {
    let first = checkpoint_dir(run, "iter-000001");
    let out = hiu(&[
        "eval",
        run.to_str().unwrap(),
        "--checkpoint",
        first.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{point}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (ok, stderr) = resume_cli(run);
    assert!(ok, "{point}: {stderr}");
    assert_eq!(stderr, "", "{point}: nothing was refused");
    let rows = progress(run);
    assert_eq!(rows.len(), 1 + 4, "{point}");
    let grad_steps = rows[0].split(',').position(|c| c == "grad_steps").unwrap();
    for (r, row) in rows[1..].iter().enumerate() {
        let cells: Vec<&str> = row.split(',').collect();
        assert_eq!(
            (cells[0], cells[1], cells[grad_steps]),
            (
                r.to_string().as_str(),
                (r * 100_000).to_string().as_str(),
                "0"
            ),
            "{point}: {row}"
        );
    }
    assert!(!tmp(run).exists(), "{point}");
    assert_eq!(
        checkpoint_names(run),
        ["iter-000003", "iter-000002"],
        "{point}"
    );
    let log = fs::read_to_string(run.join("train.log")).unwrap();
    assert!(log.contains("resumed from"), "{log}");
}

#[test]
fn a_kill_during_a_checkpoint_write_leaves_the_previous_checkpoint_loadable() {
    // No gradient steps and big iterations: the replay (4.8 MB per iteration) makes a
    // checkpoint write long enough to be killed inside.
    let mut config = config("nav2d.toml");
    config.train.iterations = 3;
    config.train.steps_per_iteration = 100_000;
    config.train.gradient_steps_per_env_step = 0;
    config.checkpoint.keep_last = 2;
    let dir = temp_dir("kill");
    fs::create_dir_all(&dir).unwrap();
    let config_path = dir.join("kill.toml");
    fs::write(&config_path, config.to_toml()).unwrap();

    // Kill while checkpoint 2 is being written: as soon as its temporary folder appears, and
    // once each of its files has appeared in it.
    type Watched = fn(&Path) -> PathBuf;
    let points: [(&str, Watched); 4] = [
        ("folder created", |t| t.to_path_buf()),
        ("state file begun", |t| t.join(STATE_FILE)),
        ("replay file begun", |t| t.join(REPLAY_FILE)),
        ("checkpoint.toml begun", |t| t.join(META_FILE)),
    ];
    let mut inside = 0;
    for (i, (point, watched)) in points.iter().enumerate() {
        let run = dir.join(format!("run-{i}"));
        let mut child = Command::new(env!("CARGO_BIN_EXE_hiu"))
            .args(["train", "--quiet", "--actors", "0", "--config"])
            .arg(&config_path)
            .arg("--run-dir")
            .arg(&run)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let target = watched(&tmp(&run));
        let committed = checkpoint_dir(&run, "iter-000002");
        let deadline = Instant::now() + Duration::from_secs(120);
        // A point only microseconds wide (checkpoint.toml just before the rename) can be missed
        // on a loaded machine: then the kill lands just after the commit.
        while !target.exists() && !committed.exists() {
            assert!(Instant::now() < deadline, "{point}: never seen");
            assert!(
                child.try_wait().unwrap().is_none(),
                "{point}: hiu ended first"
            );
            std::thread::sleep(Duration::from_micros(200));
        }
        child.kill().unwrap(); // SIGKILL
        child.wait().unwrap();
        if tmp(&run).exists() {
            inside += 1;
        }
        assert_checkpoint_1_loads_and_the_resume_goes_on(&run, point);
    }
    // Most kills land inside the write (one may land just after its commit, which is fine too).
    assert!(
        inside >= 2,
        "only {inside} of 4 kills hit a checkpoint write"
    );
    fs::remove_dir_all(&dir).unwrap();
}
