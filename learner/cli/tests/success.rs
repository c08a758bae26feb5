//! Success, capture and the sparse-reward gate as a run records them: progress.csv, train.log,
//! `hiu eval`, and the Pusher's observation layouts in the config.

// Not every helper of the shared test modules serves these tests.
#[allow(dead_code)]
mod common;

use common::pusher_config;

use std::path::Path;

use common::{hiu, temp_dir};
use pusher_config::{pusher_config, train_small_pusher};

fn columns(csv: &str) -> (Vec<String>, Vec<Vec<String>>) {
    let mut lines = csv.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (header, rows)
}

/// The fraction of `records` whose next observation (relative layout: obj - ee at 6..8 of the
/// next-obs block) has the cylinder within 3 cm of the end effector.
fn gate_fraction(records: &[f32], record_len: usize, next_obs: usize) -> f64 {
    let n = records.len() / record_len;
    let open = records
        .chunks_exact(record_len)
        .filter(|r| (r[next_obs + 6] as f64).hypot(r[next_obs + 7] as f64) < 0.03)
        .count();
    open as f64 / n as f64
}

/// Column `name` of `header`.
fn column_index(header: &[String], name: &str) -> usize {
    header.iter().position(|c| c == name).expect(name)
}

/// `hiu train` of `config` in-process for 300 env steps into `run`.
fn train_300_steps(config: &std::path::Path, run: &std::path::Path) -> std::process::Output {
    hiu(&[
        "train",
        "--config",
        config.to_str().unwrap(),
        "--actors",
        "0",
        "--quiet",
        "--steps",
        "300",
        "--run-dir",
        run.to_str().unwrap(),
    ])
}

/// `out`, the `hiu train` of a config that must be refused: exit code 2, `expected` on
/// stderr, and no run folder `run`.
fn assert_refused(out: &std::process::Output, run: &std::path::Path, expected: &str) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains(expected), "{stderr}");
    assert!(!run.exists());
}

/// `hiu train` of configs/reacher.toml with `env_line` added to its `[env]` (a Pusher-only
/// option): refused with `expected`.
fn assert_reacher_refuses(dir: &std::path::Path, env_line: &str, expected: &str) {
    let reacher = std::fs::read_to_string(common::workspace_root().join("configs/reacher.toml"))
        .unwrap()
        .replace("[env]\n", &format!("[env]\n{env_line}\n"));
    let path = dir.join("reacher-pusher-option.toml");
    std::fs::write(&path, reacher).unwrap();
    let run = dir.join("reacher-run");
    let out = hiu(&[
        "train",
        "--config",
        path.to_str().unwrap(),
        "--actors",
        "0",
        "--run-dir",
        run.to_str().unwrap(),
    ]);
    assert_refused(&out, &run, expected);
}

/// The gate fraction of each iteration, computed again from the replay buffer's records
/// (inserted in order: iteration 1 is records 0..300, iteration 2 is 300..600), and the
/// training episodes and their success so far.
fn assert_the_gate_and_train_episodes_are_the_replays(
    run: &Path,
    header: &[String],
    rows: &[Vec<String>],
) {
    let col = |name: &str| column_index(header, name);
    let bytes = std::fs::read(run.join("checkpoints/iter-000002/replay.safetensors")).unwrap();
    let tensors = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    let records = tensors.tensor("records").unwrap();
    let values: Vec<f32> = records
        .data()
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
        .collect();
    // obs 10 | action 3 | reward 3 | done 3 | next_obs 10 | truncated 1.
    let (record_len, next_obs) = (30, 19);
    let (done_compound, truncated) = (18, 29);
    assert_eq!(records.shape(), &[600, record_len]);
    assert_eq!(rows[0][col("train_episodes")], "0");
    let mut episodes = 0;
    for (iteration, row) in rows.iter().enumerate().skip(1) {
        let chunk = &values[(iteration - 1) * 300 * record_len..iteration * 300 * record_len];
        let expected = gate_fraction(chunk, record_len, next_obs);
        let logged: f64 = row[col("gate_open_fraction")].parse().unwrap();
        assert!((logged - expected).abs() < 1e-6, "{logged} vs {expected}");
        // Training episodes so far: the records that end one (terminated or truncated).
        let ends: Vec<&[f32]> = chunk
            .chunks_exact(record_len)
            .filter(|r| r[done_compound] != 0.0 || r[truncated] != 0.0)
            .collect();
        episodes += ends.len();
        assert_eq!(row[col("train_episodes")], episodes.to_string());
        // And the iteration's ended episodes whose last next state has the cylinder within
        // 5 cm of the goal (next_obs[8..10] = goal - obj): the compound task acts.
        let arrived = ends
            .iter()
            .filter(|r| (r[next_obs + 8] as f64).hypot(r[next_obs + 9] as f64) <= 0.05)
            .count();
        let expected = (!ends.is_empty()).then(|| arrived as f64 / ends.len() as f64);
        let logged = row[col("train_success")].parse::<f64>().ok();
        assert_eq!(
            logged.map(|v| (v * 1e6).round()),
            expected.map(|v| (v * 1e6).round())
        );
    }
    assert!(episodes >= 2, "{episodes} episodes in 600 steps");
}

/// hiu eval with the run's episode count evaluates the same start states as the last row.
fn assert_hiu_eval_repeats_the_last_row(run: &Path, header: &[String], rows: &[Vec<String>]) {
    let col = |name: &str| column_index(header, name);
    let out = hiu(&["eval", run.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let table = String::from_utf8_lossy(&out.stdout);
    let last = rows.last().unwrap();
    let percent = |v: &str| format!("{:.1}%", 100.0 * v.parse::<f64>().unwrap());
    let compound_line = table
        .lines()
        .find(|l| l.starts_with("| compound |"))
        .expect("a compound row");
    assert!(
        compound_line.contains(&format!(
            "| {} | {} |",
            percent(&last[col("success_compound")]),
            percent(&last[col("capture_compound")])
        )),
        "{table}"
    );
    // Captured episodes: a third of the 3 episodes each, and some exactly when some steps are.
    let cells: Vec<&str> = compound_line.split('|').map(str::trim).collect();
    let (capture, captured) = (cells[7], cells[8]);
    // The mean episode length is progress.csv's.
    let length: f64 = cells[5].parse().unwrap();
    let logged: f64 = last[col("length_compound")].parse().unwrap();
    assert!(
        (length - logged).abs() < 0.05,
        "{length} vs {logged}: {table}"
    );
    assert!(
        ["0.0%", "33.3%", "66.7%", "100.0%"].contains(&captured),
        "{table}"
    );
    assert_eq!(capture == "0.0%", captured == "0.0%", "{table}");
    assert_eq!(
        captured,
        percent(&last[col("captured_compound")]),
        "{table}"
    );
}

/// The final evaluation (eval.final_episodes = 4) left what hiu eval prints and writes of
/// the final policy over 4 episodes, outcome table included, and logged it (`log`).
fn assert_the_final_evaluation_is_hiu_evals(dir: &Path, run: &Path, log: &str) {
    let csv = dir.join("eval-4.csv");
    let out = hiu(&[
        "eval",
        run.to_str().unwrap(),
        "--episodes",
        "4",
        "--episodes-csv",
        csv.to_str().unwrap(),
    ]);
    assert!(out.status.success());
    let printed = String::from_utf8_lossy(&out.stdout);
    let final_eval = std::fs::read_to_string(run.join("final_eval.txt")).unwrap();
    assert_eq!(
        printed,
        format!("{final_eval}per-episode rows: {}\n", csv.display())
    );
    assert!(
        final_eval.contains("| compound | compound |"),
        "{final_eval}"
    );
    assert!(final_eval.contains("never touched"), "{final_eval}");
    assert_eq!(
        std::fs::read_to_string(run.join("final_eval_episodes.csv")).unwrap(),
        std::fs::read_to_string(&csv).unwrap()
    );
    assert!(
        log.contains("final evaluation, 4 episodes per task"),
        "{log}"
    );
    assert!(log.contains(final_eval.lines().nth(4).unwrap()), "{log}");
}

#[test]
fn a_pusher_run_records_success_capture_and_the_gate_and_hiu_eval_reproduces_them() {
    let dir = temp_dir("success-pusher");
    let run = train_small_pusher(&dir);
    let resolved = std::fs::read_to_string(run.join("config.toml")).unwrap();
    assert!(resolved.contains("obs_layout = \"relative\""), "{resolved}");

    let (header, rows) = columns(&std::fs::read_to_string(run.join("progress.csv")).unwrap());
    let col = |name: &str| column_index(&header, name);
    assert_eq!(rows.len(), 3);
    for row in &rows {
        for measure in ["success", "capture"] {
            for task in ["compound", "x", "y"] {
                let v: f64 = row[col(&format!("{measure}_{task}"))].parse().unwrap();
                assert!((0.0..=1.0).contains(&v), "{measure}_{task} = {v}");
                if measure == "success" {
                    // A fraction of 3 episodes.
                    assert!(((v * 3.0).round() - v * 3.0).abs() < 1e-5, "{v}");
                }
            }
        }
    }
    // No transitions before training: the gate column starts empty.
    assert_eq!(rows[0][col("gate_open_fraction")], "");

    assert_the_gate_and_train_episodes_are_the_replays(&run, &header, &rows);
    let log = std::fs::read_to_string(run.join("train.log")).unwrap();
    assert!(log.contains("| success x "), "{log}");
    assert!(log.contains("| gate open "), "{log}");

    assert_hiu_eval_repeats_the_last_row(&run, &header, &rows);
    assert_the_final_evaluation_is_hiu_evals(&dir, &run, &log);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn navigation2d_defines_no_success_so_its_cells_stay_empty() {
    let run = temp_dir("success-nav");
    let out = hiu(&[
        "train",
        "--config",
        "configs/nav2d.toml",
        "--actors",
        "0",
        "--quiet",
        "--steps",
        "200",
        "--run-dir",
        run.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (header, rows) = columns(&std::fs::read_to_string(run.join("progress.csv")).unwrap());
    for row in &rows {
        for (name, cell) in header.iter().zip(row) {
            if name.starts_with("success_")
                || name.starts_with("capture_")
                || name == "gate_open_fraction"
            {
                assert_eq!(cell, "", "{name}");
            }
        }
    }
    let out = hiu(&["eval", run.to_str().unwrap(), "--episodes", "1"]);
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(table.contains("| - | - | - |"), "{table}");
    std::fs::remove_dir_all(&run).unwrap();
}

#[test]
fn observation_layouts_are_checked_by_name_and_env() {
    let dir = temp_dir("success-layouts");
    for (extra, expected) in [
        (
            "obs_layout = \"diagonal\"",
            "env.obs_layout = \"diagonal\": must be one of relative, absolute, relative-dm",
        ),
        ("obs_layout = \"absolute\"", ""),
    ] {
        let config = pusher_config(&dir, extra);
        let run = dir.join("layout-run");
        let _ = std::fs::remove_dir_all(&run);
        let out = train_300_steps(&config, &run);
        let stderr = String::from_utf8_lossy(&out.stderr);
        if expected.is_empty() {
            assert!(out.status.success(), "{stderr}");
            let (header, rows) =
                columns(&std::fs::read_to_string(run.join("progress.csv")).unwrap());
            assert_eq!(rows.len(), 2, "{header:?}");
        } else {
            assert_refused(&out, &run, expected);
        }
    }
    assert_reacher_refuses(
        &dir,
        "obs_layout = \"absolute\"",
        "env.obs_layout: a key of pusher, not of reacher (reacher has no keys besides those of \
         every env: name, train_episode_length, uniform_start, external)",
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The gate fraction and the compound capture of run `run`'s last progress.csv row.
fn gate_and_capture(run: &Path) -> (f64, f64) {
    let (header, rows) = columns(&std::fs::read_to_string(run.join("progress.csv")).unwrap());
    let col = |name: &str| header.iter().position(|c| c == name).unwrap();
    let last = rows.last().unwrap();
    let value = |name: &str| last[col(name)].parse::<f64>().unwrap();
    (value("gate_open_fraction"), value("capture_compound"))
}

/// Capture starts open the gate in training and not in the evaluation, by how much their
/// reach, ramp and anchor say; each option recorded in the resolved config.
fn assert_capture_starts_open_the_gate_in_training(dir: &Path) {
    let paper_run = dir.join("paper");
    assert!(train_300_steps(&pusher_config(dir, ""), &paper_run)
        .status
        .success());
    let resolved = std::fs::read_to_string(paper_run.join("config.toml")).unwrap();
    assert!(!resolved.contains("capture_starts"), "{resolved}");

    // Every training episode (2 of 150 steps) starts with the cylinder in the pocket, and the
    // untrained policy holds it for a while; the evaluation starts as the paper's run.
    let captured_run = dir.join("captured");
    let out = train_300_steps(&pusher_config(dir, "capture_starts = 1.0"), &captured_run);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let resolved = std::fs::read_to_string(captured_run.join("config.toml")).unwrap();
    assert!(resolved.contains("capture_starts = 1.0"), "{resolved}");
    let (paper_gate, _) = gate_and_capture(&paper_run);
    let (gate, capture) = gate_and_capture(&captured_run);
    assert_eq!(paper_gate, 0.0);
    assert!(
        gate > 0.01,
        "gate open in {gate} of the training transitions"
    );
    assert!(capture < gate, "evaluation capture {capture}");

    // With a reach of 0.5 m most starts put the cylinder ahead of the pocket, out of the gate.
    let ahead_run = dir.join("ahead");
    let ahead = "capture_starts = 1.0\ncapture_start_reach = 0.5\ncapture_start_across = 0.1";
    assert!(train_300_steps(&pusher_config(dir, ahead), &ahead_run)
        .status
        .success());
    let resolved = std::fs::read_to_string(ahead_run.join("config.toml")).unwrap();
    assert!(resolved.contains("capture_start_reach = 0.5"), "{resolved}");
    assert!(
        resolved.contains("capture_start_across = 0.1"),
        "{resolved}"
    );
    let (ahead_gate, _) = gate_and_capture(&ahead_run);
    assert!(
        ahead_gate < gate,
        "gate open in {ahead_gate} against {gate}"
    );

    // A ramp of one episode: the first starts in the pocket, the second as the paper's.
    let ramp_run = dir.join("ramp");
    let ramp = "capture_starts = 1.0\ncapture_start_ramp = 1";
    assert!(train_300_steps(&pusher_config(dir, ramp), &ramp_run)
        .status
        .success());
    let resolved = std::fs::read_to_string(ramp_run.join("config.toml")).unwrap();
    assert!(resolved.contains("capture_start_ramp = 1"), "{resolved}");
    let (ramp_gate, _) = gate_and_capture(&ramp_run);
    assert!(
        0.0 < ramp_gate && ramp_gate < gate,
        "gate open in {ramp_gate} against {gate}"
    );

    // Anchored at the cylinder with a long ramp: the first episodes start in a capture pose,
    // its heading drawn.
    let anchored_run = dir.join("anchored");
    let anchored = "capture_starts = 1.0\ncapture_start_anchor = \"cylinder\"\n\
                    capture_start_heading = \"any\"\ncapture_start_ramp = 1000";
    assert!(
        train_300_steps(&pusher_config(dir, anchored), &anchored_run)
            .status
            .success()
    );
    let resolved = std::fs::read_to_string(anchored_run.join("config.toml")).unwrap();
    assert!(
        resolved.contains("capture_start_anchor = \"cylinder\"")
            && resolved.contains("capture_start_heading = \"any\""),
        "{resolved}"
    );
    let (anchored_gate, _) = gate_and_capture(&anchored_run);
    assert!(anchored_gate > 0.01, "gate open in {anchored_gate}");
}

/// Capture-start options refused with these errors on the Pusher.
const REFUSED: [(&str, &str); 15] = [
    (
        "capture_starts = 0.5\ncapture_start_anchor = \"table\"",
        "env.capture_start_anchor = \"table\": must be one of arm, cylinder",
    ),
    (
        "capture_start_anchor = \"cylinder\"",
        "env.capture_start_anchor = \"cylinder\": anchors capture starts, and \
         env.capture_starts is 0 (set a fraction of training episodes)",
    ),
    (
        "capture_starts = 0.5\ncapture_start_anchor = \"cylinder\"\ncapture_start_reach = 0.1",
        "env.capture_start_reach must be 0 with capture_start_anchor = \"cylinder\": such \
         starts place the arm between a capture pose and the paper's pose, not the cylinder",
    ),
    (
        "capture_starts = 0.5\ncapture_start_anchor = \"cylinder\"\ncapture_start_heading = \"up\"",
        "env.capture_start_heading = \"up\": must be one of goal, any",
    ),
    (
        "capture_starts = 0.5\ncapture_start_heading = \"any\"",
        "env.capture_start_heading = \"any\" needs capture_start_anchor = \"cylinder\": \
         only starts that place the arm choose its heading and its way back",
    ),
    (
        "capture_starts = 0.5\ncapture_start_curriculum = \"frontier\"",
        "env.capture_start_curriculum = \"frontier\" needs capture_start_anchor = \
         \"cylinder\": only starts that place the arm choose its heading and its way back",
    ),
    (
        "capture_starts = 0.5\ncapture_start_anchor = \"cylinder\"\n\
         capture_start_curriculum = \"frontier\"\ncapture_start_ramp = 100",
        "env.capture_start_curriculum = \"frontier\" draws the way back from the capture \
         itself: capture_start_ramp must be 0",
    ),
    (
        "capture_starts = 0.5\ncapture_start_anchor = \"cylinder\"\n\
         capture_start_curriculum = \"adaptive\"",
        "env.capture_start_curriculum = \"adaptive\": must be one of uniform, frontier",
    ),
    (
        "capture_starts = 1.5",
        "env.capture_starts = 1.5: must be a fraction of training episodes, in [0, 1]",
    ),
    (
        "capture_starts = -0.1",
        "env.capture_starts = -0.1: must be a fraction of training episodes, in [0, 1]",
    ),
    (
        "capture_starts = 0.5\ncapture_start_reach = 0.6",
        "env.capture_start_reach = 0.6: must be a distance in [0, 0.5] m",
    ),
    (
        "capture_starts = 0.5\ncapture_start_across = -0.2",
        "env.capture_start_across = -0.2: must be a distance in [0, 0.5] m",
    ),
    (
        "capture_start_reach = 0.1",
        "env.capture_start_reach = 0.1: places capture starts, and env.capture_starts is \
         0 (set a fraction of training episodes)",
    ),
    (
        "capture_start_across = 0.1",
        "env.capture_start_across = 0.1: places capture starts, and env.capture_starts is \
         0 (set a fraction of training episodes)",
    ),
    (
        "capture_start_ramp = 100",
        "env.capture_start_ramp = 100: places capture starts, and env.capture_starts is \
         0 (set a fraction of training episodes)",
    ),
];

/// Every option of `REFUSED` on the Pusher, and the capture-start options on Reacher, are refused.
fn assert_capture_start_options_are_refused(dir: &Path) {
    for (extra, expected) in REFUSED {
        let run = dir.join("refused");
        assert_refused(
            &train_300_steps(&pusher_config(dir, extra), &run),
            &run,
            expected,
        );
    }
    assert_reacher_refuses(
        dir,
        "capture_start_anchor = \"cylinder\"",
        "env.capture_start_anchor: a key of pusher, not of reacher",
    );
    assert_reacher_refuses(
        dir,
        "capture_starts = 0.2",
        "env.capture_starts: a key of pusher, not of reacher",
    );
    assert_reacher_refuses(
        dir,
        "capture_start_reach = 0.1",
        "env.capture_start_reach: a key of pusher, not of reacher",
    );
    assert_reacher_refuses(
        dir,
        "capture_start_ramp = 10",
        "env.capture_start_ramp: a key of pusher, not of reacher",
    );
}

#[test]
fn capture_starts_open_the_gate_in_training_only_and_are_checked_by_value_and_env() {
    let dir = temp_dir("success-capture-starts");
    assert_capture_starts_open_the_gate_in_training(&dir);
    assert_capture_start_options_are_refused(&dir);
    std::fs::remove_dir_all(&dir).unwrap();
}
