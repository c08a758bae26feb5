//! The `hiu` command as a user runs it: results where it says, errors in one line.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use common::{hiu, temp_dir, without_wall_time, workspace_root};
use hiu_learner::config::Config;
use hiu_learner::plots::q_contours::{MARGIN_LEFT, MARGIN_TOP, PANEL, POSITIONS, SAMPLE_COLOUR};
use hiu_shared::nn::bf16::Bf16Kernel;

/// `hiu train` on Navigation2D into `run`, quietly, with `args` added; asserts it succeeded.
fn train_nav(run: &Path, args: &[&str]) -> Output {
    let mut all = vec![
        "train",
        "--config",
        "configs/nav2d.toml",
        "--actors",
        "0",
        "--quiet",
        "--run-dir",
        run.to_str().unwrap(),
    ];
    all.extend_from_slice(args);
    let out = hiu(&all);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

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

#[test]
fn bad_arguments_and_config_values_are_one_clear_error() {
    let dir = temp_dir("bad-config");
    std::fs::create_dir_all(&dir).unwrap();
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
    assert!(String::from_utf8_lossy(&out.stderr).contains("already holds a run"));
    assert_eq!(
        std::fs::read_to_string(dir.join("progress.csv")).unwrap(),
        before
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn rollout_records_an_episode_and_draws_it() {
    let dir = temp_dir("rollout");
    let run = dir.join("run");
    train_nav(&run, &["--steps", "200"]);
    let (csv, png) = (dir.join("episode.csv"), dir.join("episode.png"));
    let out = hiu(&[
        "rollout",
        "--config",
        "configs/nav2d.toml",
        "--policy",
        run.to_str().unwrap(),
        "--out",
        csv.to_str().unwrap(),
        "--png",
        png.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines[0].starts_with(
        "step,effector_x,effector_y,object_x,object_y,goal_x,goal_y,action_0,action_1,reward_x"
    ));
    assert_eq!(lines.len(), 1 + 30, "the evaluation horizon, done ignored");
    // The recorded compound rewards are the env's for the recorded states and actions.
    let cells: Vec<f64> = lines[1]
        .split(',')
        .map(|c| c.parse().unwrap_or(f64::NAN))
        .collect();
    let tasks = hiu_envs::NavTasks::paper();
    let expected: Vec<f64> = tasks
        .rewards([cells[1], cells[2]], [cells[7], cells[8]])
        .collect();
    assert!(
        (cells[11] - expected[2]).abs() < 1e-4,
        "{} vs {}",
        cells[11],
        expected[2]
    );
    let picture = image::open(&png).unwrap().to_rgb8();
    assert_eq!(picture.dimensions(), (800, 800));
    let drawn = picture.pixels().filter(|p| p.0 != [255, 255, 255]).count();
    assert!(
        drawn > 500,
        "only {drawn} non-white pixels: the picture is (nearly) blank"
    );
    assert!(
        picture.pixels().any(|p| p.0 == [0, 255, 0]),
        "the goal (green) is missing"
    );
    assert!(
        picture.pixels().any(|p| p.0 == [0, 0, 255]),
        "the trajectory (blue) is missing"
    );

    // A run of another env is refused by name.
    let out = hiu(&[
        "rollout",
        "--config",
        "configs/reacher.toml",
        "--policy",
        run.to_str().unwrap(),
        "--out",
        csv.to_str().unwrap(),
    ]);
    assert!(String::from_utf8_lossy(&out.stderr)
        .contains("trained on navigation2d, the config is for reacher"));
    // Random actions need no run, and work on the robot envs too.
    let out = hiu(&[
        "rollout",
        "--config",
        "configs/pusher.toml",
        "--seed",
        "3",
        "--out",
        csv.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        std::fs::read_to_string(&csv).unwrap().lines().count(),
        1 + 1000
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn eval_of_a_finished_run_reproduces_its_last_evaluation_row() {
    for algo in ["hiusac-1", "sac"] {
        let run = temp_dir(&format!("eval-{algo}"));
        train_nav(&run, &["--algo", algo, "--steps", "800"]);
        let csv = std::fs::read_to_string(run.join("progress.csv")).unwrap();
        let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
        let last: Vec<f64> = csv
            .lines()
            .last()
            .unwrap()
            .split(',')
            .map(|c| c.parse().unwrap_or(f64::NAN))
            .collect();
        let column = |name: &str| last[header.iter().position(|&c| c == name).unwrap()];
        let expected = [
            ("compound", column("return_compound")),
            ("x", column("return_x")),
            ("y", column("return_y")),
        ];

        let out = hiu(&["eval", run.to_str().unwrap()]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let table = String::from_utf8_lossy(&out.stdout).to_string();
        for (task, value) in expected {
            let row = table
                .lines()
                .find(|l| l.starts_with(&format!("| {task} |")))
                .unwrap_or_else(|| panic!("{table}"));
            let cells: Vec<&str> = row.split('|').map(str::trim).collect();
            let mean: f64 = cells[3].parse().unwrap();
            assert!(
                (mean - value).abs() < 1e-3,
                "{algo} {task}: eval {mean} vs progress.csv {value}\n{table}"
            );
            // | task | policy | mean return | std | mean length | success | capture | captured
            // | episodes |: Navigation2D runs its whole horizon.
            assert_eq!((cells[5], cells[9]), ("30.0", "3"), "{table}");
            // Beside it, what doing nothing scores on the same three starts.
            let zero = format!("| {task} | zero action |");
            let zero_row = table.lines().find(|l| l.starts_with(&zero));
            assert!(zero_row.is_some_and(|l| l.ends_with("| 3 |")), "{table}");
        }
        // More episodes are a different (larger) sample, and each one is a row of the CSV
        // whose returns average to the table's.
        let rows = run.join("episodes.csv");
        let out = hiu(&[
            "eval",
            run.to_str().unwrap(),
            "--episodes",
            "5",
            "--episodes-csv",
            rows.to_str().unwrap(),
        ]);
        let five = String::from_utf8_lossy(&out.stdout).to_string();
        assert!(five.contains("| 5 |"), "{five}");
        let rows = std::fs::read_to_string(&rows).unwrap();
        let mut lines = rows.lines();
        assert_eq!(
            lines.next(),
            Some(
                "task,episode,seed,steps,return,success,gate_open_steps,first_gate_open_step,\
                 object_moved_m,object_to_effector_m,object_to_arm_m,object_to_goal_m,outcome"
            )
        );
        let cells: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
        assert_eq!(cells.len(), 3 * 5);
        for task in ["compound", "x", "y"] {
            let returns: Vec<f64> = cells
                .iter()
                .filter(|c| c[0] == task)
                .map(|c| c[4].parse().unwrap())
                .collect();
            assert_eq!(returns.len(), 5);
            let mean = returns.iter().sum::<f64>() / 5.0;
            let row = five
                .lines()
                .find(|l| l.starts_with(&format!("| {task} |")))
                .unwrap();
            let table_mean: f64 = row
                .split('|')
                .map(str::trim)
                .nth(3)
                .unwrap()
                .parse()
                .unwrap();
            assert!((mean - table_mean).abs() < 1e-3, "{task}: {mean} vs {row}");
        }
        // Navigation2D runs the full horizon and has neither gate nor object: empty cells, and
        // no outcome table.
        for c in &cells {
            assert_eq!(c[3], "30", "{c:?}");
            assert_eq!(c[6..], ["", "", "", "", "", "", ""], "{c:?}");
        }
        assert!(!five.contains("never touched"), "{five}");
        // An unwritable CSV is refused before the evaluation runs.
        let out = hiu(&[
            "eval",
            run.to_str().unwrap(),
            "--episodes-csv",
            run.join("no-such-dir/episodes.csv").to_str().unwrap(),
        ]);
        assert_eq!(out.status.code(), Some(1));
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains("no-such-dir/episodes.csv"), "{stderr}");
        // Sampled actions: other returns than the deterministic ones, the same ones again.
        let sampled = || {
            let out = hiu(&["eval", run.to_str().unwrap(), "--sampled"]);
            assert!(out.status.success());
            String::from_utf8_lossy(&out.stdout).to_string()
        };
        let first = sampled();
        assert!(
            first.contains(", actions sampled from the policies"),
            "{first}"
        );
        assert_eq!(first, sampled());
        let compound_mean = |t: &str| {
            let row = t.lines().find(|l| l.starts_with("| compound |")).unwrap();
            row.split('|')
                .map(str::trim)
                .nth(3)
                .unwrap()
                .parse::<f64>()
                .unwrap()
        };
        assert_ne!(compound_mean(&first), compound_mean(&table), "{first}");
        // configs/nav2d.toml's final evaluation: what hiu eval prints over 100 episodes.
        let out = hiu(&["eval", run.to_str().unwrap(), "--episodes", "100"]);
        assert_eq!(
            std::fs::read_to_string(run.join("final_eval.txt")).unwrap(),
            String::from_utf8_lossy(&out.stdout)
        );
        // A damaged weights file is refused by name.
        let weights = run.join("policy.safetensors");
        let bytes = std::fs::read(&weights).unwrap();
        std::fs::write(&weights, &bytes[..bytes.len() / 2]).unwrap();
        let out = hiu(&["eval", run.to_str().unwrap()]);
        assert_eq!(out.status.code(), Some(1));
        assert!(
            String::from_utf8_lossy(&out.stderr).contains("policy.safetensors"),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        std::fs::remove_dir_all(&run).unwrap();
    }
}

/// `hiu plot RUNS --out png`, which must succeed; the picture it drew.
fn plot(runs: &[String], png: &std::path::Path) -> image::RgbImage {
    let mut args = vec!["plot".to_string()];
    args.extend(runs.iter().cloned());
    args.extend(["--out".to_string(), png.to_str().unwrap().to_string()]);
    let out = hiu(&args.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    image::open(png).unwrap().to_rgb8()
}

#[test]
fn plot_combines_seeded_runs_per_method_into_learning_curves() {
    let dir = temp_dir("plot");
    let mut runs = Vec::new();
    for algo in ["hiusac-1", "hiusac-2", "sac"] {
        for seed in ["1", "2", "3"] {
            let run = dir.join(format!("{algo}-{seed}"));
            train_nav(&run, &["--algo", algo, "--seed", seed, "--steps", "300"]);
            // Every run draws its own curves at the end, and its Q contours: a row per policy.
            assert!(run.join("plots/learning_curves.png").exists());
            let rows = if algo == "sac" { 1 } else { 3 };
            let contours = image::image_dimensions(run.join("plots/q_contours.png")).unwrap();
            assert_eq!(contours.1, MARGIN_TOP + rows * PANEL.1);
            runs.push(run.to_str().unwrap().to_string());
        }
    }
    let picture = plot(&runs, &dir.join("curves.png"));
    assert_eq!(
        picture.dimensions(),
        (3 * 560, 460),
        "one panel per task: compound, task 0, task 1"
    );
    let drawn = picture.pixels().filter(|p| p.0 != [255, 255, 255]).count();
    assert!(drawn > 20_000, "only {drawn} non-white pixels");
    // Each method's mean line is drawn in its own colour.
    for algo in ["hiusac-1", "hiusac-2", "sac"] {
        let c = hiu_learner::plots::curves::method_colour(algo);
        assert!(
            picture.pixels().any(|p| p.0 == [c.0, c.1, c.2]),
            "{algo}'s curve is missing"
        );
    }
    // A folder that holds no run is refused.
    let out = hiu(&["plot", &runs[0], "no/such/run"]);
    assert_eq!(out.status.code(), Some(1));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn plot_keeps_sac_runs_of_different_tasks_apart() {
    // `hiu plot` once averaged SAC trained on x with SAC trained on y as if they were seeds.
    let dir = temp_dir("plot-sac");
    let mut runs = Vec::new();
    for task in ["x", "y"] {
        let run = dir.join(format!("sac-{task}"));
        train_nav(&run, &["--algo", "sac", "--task", task, "--steps", "300"]);
        runs.push(run.to_str().unwrap().to_string());
    }
    let picture = plot(&runs, &dir.join("curves.png"));
    let sac = hiu_learner::plots::curves::method_colour("sac");
    let further = hiu_learner::plots::curves::SAC_FURTHER_TASKS[0];
    for (c, which) in [(sac, "SAC on x"), (further, "SAC on y")] {
        assert!(
            picture.pixels().any(|p| p.0 == [c.0, c.1, c.2]),
            "{which} has no curve of its own"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn q_contours_are_drawn_at_the_end_of_a_run_and_again_by_plot() {
    let run = temp_dir("q-contours");
    train_nav(&run, &["--steps", "300"]);
    let png = run.join("plots/q_contours.png");
    let picture = image::open(&png).unwrap().to_rgb8();
    // One row per policy (compound, x, y), one column per position.
    let size = (
        MARGIN_LEFT + POSITIONS.len() as u32 * PANEL.0,
        MARGIN_TOP + 3 * PANEL.1,
    );
    assert_eq!(picture.dimensions(), size);
    let drawn = picture.pixels().filter(|p| p.0 != [255, 255, 255]).count();
    let share = drawn as f64 / (size.0 * size.1) as f64;
    assert!(
        share > 0.5,
        "only {:.0}% of the picture is drawn",
        share * 100.0
    );
    // Heat maps: many colours; sampled actions: in every one of the 15 panels.
    let colours: std::collections::HashSet<[u8; 3]> = picture.pixels().map(|p| p.0).collect();
    assert!(colours.len() > 200, "only {} colours", colours.len());
    let panels_with_samples = (0..3u32)
        .flat_map(|r| (0..POSITIONS.len() as u32).map(move |c| (r, c)))
        .filter(|&(r, c)| {
            let (x0, y0) = (MARGIN_LEFT + c * PANEL.0, MARGIN_TOP + r * PANEL.1);
            (x0..x0 + PANEL.0)
                .flat_map(|x| (y0..y0 + PANEL.1).map(move |y| (x, y)))
                .any(|(x, y)| {
                    picture.get_pixel(x, y).0 == [SAMPLE_COLOUR.0, SAMPLE_COLOUR.1, SAMPLE_COLOUR.2]
                })
        })
        .count();
    assert_eq!(panels_with_samples, 15);

    // `hiu plot` draws it again from the run's last checkpoint: the same picture, so the
    // checkpoint holds the Q nets exactly.
    let first = std::fs::read(&png).unwrap();
    std::fs::remove_file(&png).unwrap();
    let out = hiu(&["plot", run.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains(png.to_str().unwrap()));
    assert_eq!(std::fs::read(&png).unwrap(), first);
    std::fs::remove_dir_all(&run).unwrap();
}

/// A run's ingress bounds: the env's own (`Env::value_bounds`) where the config leaves them
/// unset, recorded in the resolved config; a config's own value replaces them; an external env
/// declares none (1e6).
#[test]
fn ingress_bounds_are_the_envs_unless_the_config_gives_its_own() {
    use hiu_learner::config::Config;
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
    four.env.compound_goal = Some([-2.0, -2.0]);
    assert_eq!(load("nav2d_4.toml"), four);
}
