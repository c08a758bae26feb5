//! The `hiu` command as a user runs it: results where it says, errors in one line, the same
//! seed the same run, runs never overwritten, configs as documented. `hiu eval` and
//! `hiu rollout` are in `cli_eval.rs`, `hiu plot` in `cli_plots.rs`.

// Not every helper of the shared test module serves these tests.
// Not every helper of the shared test modules serves these tests.
#[allow(dead_code)]
mod common;

use common::train_nav;

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use common::{hiu, temp_dir, without_wall_time, workspace_root};
use hiu_config::Config;
use hiu_shared::nn::bf16::Bf16Kernel;
use train_nav::train_nav;

#[test]
fn same_seed_gives_identical_progress_except_wall_time() {
    same_seed_same_run("f32");
    if Bf16Kernel::best().is_some() {
        same_seed_same_run("bf16");
    } else {
        eprintln!("SKIPPED the bf16 runs: no bf16 kernel runs on this machine");
    }
}

/// Two runs with one seed, products in `precision`, give the same progress; another seed
/// another; and the resolved config of the first trains to the same progress again.
fn same_seed_same_run(precision: &str) {
    let runs: Vec<PathBuf> = ["a", "b"]
        .iter()
        .map(|n| temp_dir(&format!("same-seed-{precision}-{n}")))
        .collect();
    for run in &runs {
        let out = train_nav(
            run,
            &[
                "--algo",
                "hiusac-1",
                "--seed",
                "7",
                "--steps",
                "1500",
                "--precision",
                precision,
            ],
        );
        assert_eq!(
            String::from_utf8_lossy(&out.stdout).trim(),
            run.to_str().unwrap()
        );
    }
    let csv: Vec<String> = runs
        .iter()
        .map(|r| std::fs::read_to_string(r.join("progress.csv")).unwrap())
        .collect();
    let rows = without_wall_time(&csv[0]);
    assert_eq!(
        rows.len(),
        1 + 16,
        "header, evaluation before training, 15 iterations"
    );
    assert_eq!(rows, without_wall_time(&csv[1]));
    // A different seed gives a different run.
    let other = temp_dir(&format!("other-seed-{precision}"));
    train_nav(
        &other,
        &[
            "--algo",
            "hiusac-1",
            "--seed",
            "8",
            "--steps",
            "1500",
            "--precision",
            precision,
        ],
    );
    assert_ne!(
        without_wall_time(&std::fs::read_to_string(other.join("progress.csv")).unwrap()),
        rows
    );

    // The run folder reproduces the run: its resolved config trains to the same progress.
    let again = temp_dir(&format!("from-run-config-{precision}"));
    let config = runs[0].join("config.toml");
    let out = hiu(&[
        "train",
        "--config",
        config.to_str().unwrap(),
        "--quiet",
        "--run-dir",
        again.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        without_wall_time(&std::fs::read_to_string(again.join("progress.csv")).unwrap()),
        rows
    );
    for dir in runs.iter().chain([&other, &again]) {
        std::fs::remove_dir_all(dir).unwrap();
    }
}

fn assert_one_line_error(out: &Output, expected: &str) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(
        stderr.contains(expected),
        "expected '{expected}' in: {stderr}"
    );
}

/// `configs/nav2d.toml` with one value made bad, trained into `dir/run`: each refused in one
/// line, and no run created.
fn assert_bad_config_values_are_refused(dir: &Path) {
    let nav = std::fs::read_to_string(workspace_root().join("configs/nav2d.toml")).unwrap();
    let cases = [
        (
            "batch_size = 64",
            "batch_size = 0",
            "train.batch_size = 0: must be at least 1",
        ),
        (
            "gamma = 0.99",
            "gamma = 1.5",
            "sac.gamma = 1.5: must be in [0, 1]",
        ),
        (
            "name = \"navigation2d\"",
            "name = \"navigation3d\"",
            "env.name = \"navigation3d\": must be one of",
        ),
        ("hidden = 64", "hiden = 64", "unknown field `hiden`"),
        (
            "lr_q = 3e-4",
            "lr_q = -1.0",
            "sac.lr_q = -1: must be a positive number",
        ),
        (
            "batch_size = 64",
            "batch_size = 64\nnoise_correlation_steps = -20.0",
            "train.noise_correlation_steps = -20: must be a finite number >= 0 (0: independent draws)",
        ),
        (
            "keep_last = 3",
            "keep_last = 0",
            "checkpoint.keep_last = 0: must be at least 1",
        ),
        (
            "batch_size = 64\nreplay_capacity = 1_000_000",
            "batch_size = 1_000_000_000\nreplay_capacity = 2_000_000_000",
            "train.replay_capacity = 2000000000 and train.batch_size = 1000000000 need",
        ),
        (
            "include_replay = true",
            "include_replay = 1",
            "invalid type: integer `1`, expected a boolean",
        ),
        (
            "include_replay = true",
            "include_replay = true\n[actors]\ncommand = [\"\"]\n#",
            "actors.command = [\"\", ...]: the first entry must name the actor program",
        ),
        (
            "include_replay = true",
            "include_replay = true\n[actors]\nnice = 20\n#",
            "actors.nice = 20: must be 0 to 19 (steps of niceness below the learner)",
        ),
    ];
    for (from, to, expected) in cases {
        let path = dir.join("bad.toml");
        std::fs::write(&path, nav.replace(from, to)).unwrap();
        let out = hiu(&[
            "train",
            "--config",
            path.to_str().unwrap(),
            "--run-dir",
            dir.join("run").to_str().unwrap(),
        ]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
        assert_one_line_error(&out, expected);
    }
    assert!(
        !dir.join("run").exists(),
        "a refused config must not create a run"
    );
}

/// Bad arguments of `hiu train`, each refused in one line.
fn assert_bad_arguments_are_refused(dir: &Path) {
    let out = hiu(&[
        "train",
        "--config",
        "configs/nav2d.toml",
        "--algo",
        "hiusac-3",
    ]);
    assert_one_line_error(
        &out,
        "invalid value 'hiusac-3' for '--algo <ALGO>' [possible values: hiusac-1, hiusac-2, sac]",
    );
    assert_eq!(
        String::from_utf8_lossy(&out.stderr).trim().lines().count(),
        1
    );
    let out = hiu(&["train", "--config", "configs/nav2d.toml", "--seed", "abc"]);
    assert_one_line_error(&out, "invalid value 'abc' for '--seed <SEED>'");
    let out = hiu(&["train", "--config", "configs/nav2d.toml", "--steps", "150"]);
    assert_one_line_error(
        &out,
        "--steps 150: must be a positive multiple of train.steps_per_iteration (100)",
    );
    let out = hiu(&[
        "train",
        "--config",
        "configs/nav2d.toml",
        "--algo",
        "hiusac-2",
        "--task",
        "0",
    ]);
    assert_one_line_error(&out, "--task 0: only --algo sac trains on a single task");
    let out = hiu(&[
        "train",
        "--config",
        "configs/nav2d.toml",
        "--algo",
        "sac",
        "--task",
        "z",
        "--run-dir",
        dir.join("run").to_str().unwrap(),
    ]);
    assert_one_line_error(
        &out,
        "task = \"z\": must be one of x, y, compound or an index 0..=2",
    );
    let out = hiu(&["train", "--config", "no/such.toml"]);
    assert_one_line_error(&out, "cannot read config no/such.toml");
    let out = hiu(&["train", "--resume", "no/such/run", "--seed", "3"]);
    assert_one_line_error(
        &out,
        "the argument '--resume <RUN_DIR>' cannot be used with '--seed <SEED>'",
    );
    let out = hiu(&["train", "--quiet"]);
    assert_one_line_error(
        &out,
        "the following required arguments were not provided: --config",
    );
    let out = hiu(&["train", "--resume", "no/such/run"]);
    assert_one_line_error(&out, "cannot read config no/such/run/config.toml");
}

#[test]
fn bad_arguments_and_config_values_are_one_clear_error() {
    let dir = temp_dir("bad-config");
    std::fs::create_dir_all(&dir).unwrap();
    assert_bad_config_values_are_refused(&dir);
    assert_bad_arguments_are_refused(&dir);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_full_or_closed_terminal_does_not_stop_a_run() {
    let full = || {
        std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap()
    };
    let train = |run: &Path, config: &str| {
        let mut command = Command::new(env!("CARGO_BIN_EXE_hiu"));
        command
            .args([
                "train", "--config", config, "--steps", "300", "--actors", "0",
            ])
            .arg("--run-dir")
            .arg(run)
            .current_dir(workspace_root());
        command
    };
    // Every write to stdout and stderr fails (ENOSPC): the run goes on and finishes.
    let run = temp_dir("full-terminal");
    let status = train(&run, "configs/nav2d.toml")
        .stdout(full())
        .stderr(full())
        .status()
        .unwrap();
    assert!(status.success(), "{status}");
    assert_eq!(
        table_rows(&run.join("progress.csv")),
        4,
        "rows of iterations 0-3"
    );
    let log = std::fs::read_to_string(run.join("train.log")).unwrap();
    assert!(log.contains("final evaluation"), "{log}");
    std::fs::remove_dir_all(&run).unwrap();
    // A refused config on a full stderr: its exit code, not a panic's (101).
    let status = train(&run, "configs/no-such-config.toml")
        .stdout(full())
        .stderr(full())
        .status()
        .unwrap();
    assert_eq!(status.code(), Some(2), "{status}");
    // stdout closed by its reader (a pipe whose read end is gone: EPIPE).
    let mut child = train(&run, "configs/nav2d.toml")
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let status = child.wait().unwrap();
    assert!(status.success(), "{status}");
    assert_eq!(table_rows(&run.join("progress.csv")), 4);
    std::fs::remove_dir_all(&run).unwrap();
}

/// The data rows of a CSV file.
fn table_rows(path: &Path) -> usize {
    std::fs::read_to_string(path).unwrap().lines().count() - 1
}

#[test]
fn an_existing_run_is_never_overwritten() {
    let dir = temp_dir("existing");
    let args = [
        "train",
        "--config",
        "configs/nav2d.toml",
        "--steps",
        "100",
        "--actors",
        "0",
        "--quiet",
        "--run-dir",
        dir.to_str().unwrap(),
    ];
    assert!(hiu(&args).status.success());
    let before = std::fs::read_to_string(dir.join("progress.csv")).unwrap();
    let out = hiu(&args);
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("already holds a run"), "{stderr}");
    assert!(
        stderr.contains("continue it with hiu train --resume"),
        "{stderr}"
    );
    assert_eq!(
        std::fs::read_to_string(dir.join("progress.csv")).unwrap(),
        before
    );
    // A run that stopped before its first checkpoint cannot be resumed: the refusal says how
    // to start again instead.
    std::fs::remove_dir_all(dir.join("checkpoints")).unwrap();
    let out = hiu(&args);
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("stopped before its first checkpoint"),
        "{stderr}"
    );
    assert!(
        stderr.contains("delete the folder to start again there"),
        "{stderr}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A run's ingress bounds: the env's own (`Env::value_bounds`) where the config leaves them
/// unset, recorded in the resolved config; a config's own value replaces them; an external env
/// declares none (1e6).
#[test]
fn ingress_bounds_are_the_envs_unless_the_config_gives_its_own() {
    use hiu_config::Config;
    let bounds = |name: &str, extra: &str| {
        let dir = temp_dir(&format!("bounds-{}", name.replace('.', "-")));
        std::fs::create_dir_all(&dir).unwrap();
        let base = std::fs::read_to_string(workspace_root().join("configs").join(name)).unwrap();
        let path = dir.join("config.toml");
        std::fs::write(&path, format!("{base}\n{extra}\n")).unwrap();
        let resolved = Config::load(&path).unwrap().resolved().unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        let ingress = resolved.ingress;
        (ingress.max_abs_obs, ingress.max_abs_reward)
    };
    assert_eq!(bounds("nav2d.toml", ""), (Some(10.0), Some(100.0)));
    assert_eq!(bounds("tray.toml", ""), (Some(100.0), Some(20.0)));
    let wide = "[ingress]\nmax_abs_obs = 1e6";
    assert_eq!(bounds("nav2d.toml", wide), (Some(1e6), Some(100.0)));
    assert_eq!(bounds("gym_reacher.toml", ""), (Some(1e6), Some(1e6)));
}

#[test]
fn the_paper_set_up_and_k_4_configs_are_nav2d_toml_but_for_their_changes() {
    let load = |file: &str| Config::load(&workspace_root().join("configs").join(file)).unwrap();
    let (ours, paper) = (load("nav2d.toml"), load("nav2d_paper.toml"));
    assert!(ours.env.uniform_start);
    assert_eq!(ours.train.random_steps, 1000);
    let mut undone = ours.clone();
    undone.env.uniform_start = false;
    undone.train.random_steps = 0;
    assert_eq!(paper, undone);
    // And K = 4: the env and its compound goal.
    let mut four = ours.clone();
    four.env.name = "navigation2d-4".into();
    four.env.set("compound_goal", vec![-2.0, -2.0]).unwrap();
    assert_eq!(load("nav2d_4.toml"), four);
}

#[test]
fn the_frontier_pusher_config_is_pusher_toml_but_for_its_training_starts() {
    let load = |file: &str| Config::load(&workspace_root().join("configs").join(file)).unwrap();
    let mut frontier = load("pusher.toml");
    frontier.env.train_episode_length = 200;
    frontier.env.set("capture_starts", 1.0).unwrap();
    frontier
        .env
        .set("capture_start_anchor", "cylinder")
        .unwrap();
    frontier.env.set("capture_start_heading", "any").unwrap();
    frontier
        .env
        .set("capture_start_curriculum", "frontier")
        .unwrap();
    assert_eq!(load("pusher_frontier.toml"), frontier);
}

#[test]
fn version_names_the_commit_as_run_folders_record_it() {
    let out = hiu(&["--version"]);
    assert!(out.status.success());
    let printed = String::from_utf8_lossy(&out.stdout);
    assert_eq!(printed.trim(), format!("hiu {}", hiu_run::VERSION));
    assert!(printed.contains(" (commit "), "{printed}");
}
