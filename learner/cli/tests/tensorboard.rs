//! TensorBoard event files read with TensorBoard's own reader (the Python test environment):
//! every evaluation of progress.csv is in them at its env step, and a run killed and resumed
//! shows each step once.

// Not every helper of the shared test modules serves these tests.
#[allow(dead_code)]
mod common;

use common::run_tables;

use std::collections::BTreeMap;
use std::fs;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{hiu_ok, python, temp_dir, workspace_root};
use run_tables::{num, table};

/// Per run (its folder under the log folder) and tag, the (step, value) points in read order.
type Scalars = BTreeMap<(String, String), Vec<(u64, f64)>>;

/// What TensorBoard's `EventMultiplexer` reads from `logdir`: the scalars and the texts.
fn read_board(logdir: &Path) -> (Scalars, Vec<(String, String, u64, String)>) {
    let out = Command::new(python())
        .arg(workspace_root().join("learner/cli/tests/tensorboard_read.py"))
        .arg(logdir)
        .output()
        .expect("python runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (mut scalars, mut texts) = (Scalars::new(), Vec::new());
    for line in String::from_utf8(out.stdout).unwrap().lines() {
        let f: Vec<&str> = line.split(' ').collect();
        let (run, tag, step) = (f[1].to_string(), f[2].to_string(), f[3].parse().unwrap());
        match f[0] {
            "S" => scalars
                .entry((run, tag))
                .or_default()
                .push((step, f[4].parse().unwrap())),
            _ => {
                let bytes = (0..f[4].len())
                    .step_by(2)
                    .map(|i| u8::from_str_radix(&f[4][i..i + 2], 16).unwrap())
                    .collect();
                texts.push((run, tag, step, String::from_utf8(bytes).unwrap()));
            }
        }
    }
    (scalars, texts)
}

/// Checks that run `run` of `scalars` holds every evaluation of its progress.csv once, at
/// its env step, as a 32-bit float of the CSV's number; returns how many points it compared.
fn assert_matches_progress(scalars: &Scalars, run: &str, run_dir: &Path) -> usize {
    let rows = table(&run_dir.join("progress.csv"));
    let steps: Vec<u64> = rows.iter().map(|r| num(r, "env_steps") as u64).collect();
    let mut compared = 0;
    for (column, tag) in [
        ("return_compound", "return/compound"),
        ("return_x", "return/x"),
        ("return_y", "return/y"),
        ("length_compound", "episode_length/compound"),
        ("alpha_compound", "temperature/compound"),
    ] {
        let points = &scalars[&(run.to_string(), tag.to_string())];
        let at: Vec<u64> = points.iter().map(|p| p.0).collect();
        assert_eq!(at, steps, "{run} {tag}: each step once, in order");
        for (row, &(step, value)) in rows.iter().zip(points) {
            let csv = num(row, column);
            assert!(
                (value - csv as f32 as f64).abs() <= 1e-6 * csv.abs().max(1.0),
                "{run} {tag} at {step}: {value} against {csv}"
            );
            compared += 1;
        }
    }
    // Rates and the data path start with the first iteration.
    let rates = &scalars[&(run.to_string(), "speed/grad_steps_per_s".to_string())];
    let at: Vec<u64> = rates.iter().map(|p| p.0).collect();
    assert_eq!(at, steps[1..], "{run}");
    let (first, last) = (rates[0].1, rates[rates.len() - 1].1);
    assert!(first >= 0.0 && last > 0.0, "{run}: {rates:?}");
    compared
}

fn nav_config(dir: &Path, iterations: usize, checkpoint_every: usize) -> String {
    let base = fs::read_to_string(workspace_root().join("configs/nav2d.toml")).unwrap();
    let mut config: toml::Table = base.parse().unwrap();
    let train = config["train"].as_table_mut().unwrap();
    train.insert("iterations".into(), (iterations as i64).into());
    train.insert("learner_threads".into(), 1.into());
    let eval = config["eval"].as_table_mut().unwrap();
    eval.insert("final_episodes".into(), 5.into());
    let mut checkpoint = toml::Table::new();
    checkpoint.insert("every_iterations".into(), (checkpoint_every as i64).into());
    config.insert("checkpoint".into(), checkpoint.into());
    let path = dir.join(format!("nav-{iterations}.toml"));
    fs::create_dir_all(dir).unwrap();
    fs::write(&path, toml::to_string(&config).unwrap()).unwrap();
    path.to_str().unwrap().to_string()
}

/// `hiu train --config CONFIG` in process into `run`, which must succeed.
fn train(config: &str, run: &Path) {
    let args = [
        "train",
        "--config",
        config,
        "--actors",
        "0",
        "--quiet",
        "--run-dir",
    ];
    hiu_ok(&[&args[..], &[run.to_str().unwrap()]].concat());
}

/// A run of `config` in `killed` with an actor process, killed between two checkpoints (rows
/// written after the second are redone), then resumed; returns the checkpoint it resumed from.
fn kill_between_checkpoints_and_resume(config: &str, killed: &Path) -> usize {
    let mut child = Command::new(env!("CARGO_BIN_EXE_hiu"))
        .args([
            "train",
            "--config",
            config,
            "--actors",
            "1",
            "--quiet",
            "--run-dir",
        ])
        .arg(killed)
        .current_dir(workspace_root())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Row 4 written (iteration 4), the last checkpoint after iteration 3.
    let deadline = Instant::now() + Duration::from_secs(120);
    while table(&killed.join("progress.csv")).len() < 5 {
        assert!(
            Instant::now() < deadline,
            "the run did not reach iteration 4"
        );
        assert!(child.try_wait().unwrap().is_none(), "the run ended early");
        std::thread::sleep(Duration::from_millis(2));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let rows_at_kill = table(&killed.join("progress.csv")).len();
    let (before, _) = read_board(killed);
    let points_at_kill = before[&("tb".to_string(), "return/compound".to_string())].len();
    // An iteration's event follows its progress.csv row: the kill may fall between them.
    assert!(
        points_at_kill == rows_at_kill || points_at_kill + 1 == rows_at_kill,
        "{points_at_kill} events, {rows_at_kill} rows"
    );
    // Its actor sees the learner gone and exits; the resume starts another.
    std::thread::sleep(Duration::from_millis(500));
    hiu_ok(&["train", "--resume", killed.to_str().unwrap(), "--quiet"]);
    let log = fs::read_to_string(killed.join("train.log")).unwrap();
    let resumed_at: usize = log
        .lines()
        .find_map(|l| l.split("/iter-").nth(1))
        .and_then(|rest| rest.get(..6)?.parse().ok())
        .expect("the log names the checkpoint");
    assert!(
        rows_at_kill > resumed_at + 1,
        "the kill left rows after checkpoint {resumed_at} to redo: {rows_at_kill} rows"
    );
    resumed_at
}

/// The resumed process's actor, iteration by iteration: every transition the resume inserted
/// after checkpoint `resumed_at`, and no more than actors.csv counts it delivered (some after
/// the last row).
fn assert_the_resumed_actor_s_transitions_are_shown(
    scalars: &Scalars,
    killed: &Path,
    resumed_at: usize,
) {
    let actors = table(&killed.join("actors.csv"));
    let delivered: f64 = actors.iter().map(|a| num(a, "transitions")).sum();
    let tag = ("killed/tb".to_string(), "actors/0/transitions".to_string());
    let after: Vec<&(u64, f64)> = scalars[&tag]
        .iter()
        .filter(|p| p.0 > 100 * resumed_at as u64)
        .collect();
    assert_eq!(after.len(), 20 - resumed_at);
    let sum: f64 = after.iter().map(|p| p.1).sum();
    let inserted = 2000.0 - 100.0 * resumed_at as f64;
    assert!(
        sum >= inserted && sum <= delivered,
        "{sum} of {delivered}, {after:?}"
    );
}

/// The final evaluation, at the last step, as final_eval_episodes.csv averages it; and the
/// resolved config, as text at step 0.
fn assert_the_final_evaluation_and_the_config_are_shown(
    scalars: &Scalars,
    texts: &[(String, String, u64, String)],
    whole: &Path,
) {
    let final_return = &scalars[&("whole/tb".to_string(), "final/return/compound".to_string())];
    let episodes = table(&whole.join("final_eval_episodes.csv"));
    let compound: Vec<f64> = episodes
        .iter()
        .filter(|e| e["task"] == "compound")
        .map(|e| num(e, "return"))
        .collect();
    let mean = compound.iter().sum::<f64>() / compound.len() as f64;
    assert_eq!(final_return.len(), 1);
    assert_eq!(final_return[0].0, 800);
    assert!(
        (final_return[0].1 - mean).abs() < 1e-3 * mean.abs(),
        "{final_return:?} {mean}"
    );

    // The resolved config, as text at step 0.
    let config_toml = fs::read_to_string(whole.join("config.toml")).unwrap();
    let shown: Vec<_> = texts.iter().filter(|t| t.0 == "whole/tb").collect();
    assert_eq!(shown.len(), 1);
    assert_eq!((shown[0].1.as_str(), shown[0].2), ("config", 0));
    assert_eq!(shown[0].3, format!("```toml\n{config_toml}```"));
}

#[test]
fn the_events_hold_every_evaluation_of_progress_csv_and_a_killed_run_each_step_once() {
    let dir = temp_dir("tensorboard");
    let runs = dir.join("runs");

    // In process, to its end: the evaluations, the final one and the resolved config.
    let whole = runs.join("whole");
    let config = nav_config(&dir, 8, 0);
    train(&config, &whole);

    // With an actor process, killed between two checkpoints, then resumed.
    let killed = runs.join("killed");
    let resumed_at = kill_between_checkpoints_and_resume(&nav_config(&dir, 20, 3), &killed);

    // Both runs of the folder, side by side as a sweep's, in one reading.
    let (scalars, texts) = read_board(&runs);
    let whole_points = assert_matches_progress(&scalars, "whole/tb", &whole);
    let killed_points = assert_matches_progress(&scalars, "killed/tb", &killed);
    assert_eq!((whole_points, killed_points), (5 * 9, 5 * 21));
    assert_the_resumed_actor_s_transitions_are_shown(&scalars, &killed, resumed_at);
    assert_the_final_evaluation_and_the_config_are_shown(&scalars, &texts, &whole);
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn events_turned_off_are_not_written_and_a_failed_write_leaves_the_run_going() {
    let dir = temp_dir("tensorboard-off");
    let config = nav_config(&dir, 2, 0);
    // Off through the config file, as a user sets it.
    let text = fs::read_to_string(&config).unwrap();
    let config_off = dir.join("off.toml");
    fs::write(
        &config_off,
        text.replace("[run]\n", "[run]\ntensorboard = false\n"),
    )
    .unwrap();
    let off = dir.join("off");
    train(config_off.to_str().unwrap(), &off);
    assert!(!off.join("tb").exists());
    let resolved = fs::read_to_string(off.join("config.toml")).unwrap();
    assert!(resolved.contains("tensorboard = false"), "{resolved}");

    // A file where the folder should be: one warning, and the run trains to its end.
    let blocked = dir.join("blocked");
    fs::create_dir_all(&blocked).unwrap();
    fs::write(blocked.join("tb"), "in the way").unwrap();
    train(&config, &blocked);
    let log = fs::read_to_string(blocked.join("train.log")).unwrap();
    assert_eq!(
        log.matches("cannot write TensorBoard events in").count(),
        1,
        "{log}"
    );
    assert!(log.contains("the run goes on without them"), "{log}");
    assert_eq!(table(&blocked.join("progress.csv")).len(), 3);
    fs::remove_dir_all(&dir).unwrap();
}
