//! `hiu sweep`: a grid runs to completion, a second invocation skips what is finished (and
//! `hiu report` of it holds the CSVs' numbers), a run that cannot go on is reported, a sweep
//! killed with SIGKILL resumes to the uninterrupted result, raising its steps lengthens its
//! runs, and SIGTERM stops it at a checkpoint. Sweep files are in `sweep_files.rs`, reports of
//! made-up runs in `sweep_report.rs`.

// Not every helper of the shared test modules serves these tests.
#[allow(dead_code)]
mod common;

use common::sweeps;

use std::fs;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{temp_dir, without_wall_time};
use hiu_report::plots::baselines::{Baseline, RANDOM_SEED_SALT};
use sweeps::{report, stdout, sweep, sweep_file};

const GRID: &str = "methods = [\"hiusac-1\", \"sac:x\"]\nseeds = [1, 2]\n";
const RUNS: [&str; 4] = [
    "navigation2d-hiusac-1-s1",
    "navigation2d-hiusac-1-s2",
    "navigation2d-sac-x-s1",
    "navigation2d-sac-x-s2",
];

fn mtime(path: &Path) -> std::time::SystemTime {
    fs::metadata(path).unwrap().modified().unwrap()
}

/// A CSV column by name.
fn column(csv: &str, name: &str) -> Vec<f64> {
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let i = header.iter().position(|&c| c == name).unwrap();
    csv.lines()
        .skip(1)
        .map(|l| l.split(',').nth(i).unwrap().parse().unwrap())
        .collect()
}

/// Mean of the last 10 evaluations after row 0, per run; then mean and population std.
fn final_mean_std(out: &Path, runs: &[&str], name: &str) -> (f64, f64) {
    let finals: Vec<f64> = runs
        .iter()
        .map(|run| {
            let values = column(
                &fs::read_to_string(out.join(run).join("progress.csv")).unwrap(),
                name,
            );
            let last = &values[1.max(values.len().saturating_sub(10))..];
            last.iter().sum::<f64>() / last.len() as f64
        })
        .collect();
    let mean = finals.iter().sum::<f64>() / finals.len() as f64;
    // The report's spread over runs: the sample std (n - 1).
    let var = finals.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (finals.len() - 1) as f64;
    (mean, var.sqrt())
}

#[test]
fn a_tiny_sweep_completes_is_skipped_when_run_again_and_reports_the_csvs_numbers() {
    let dir = temp_dir("sweep-tiny");
    let file = sweep_file(&dir, &format!("{GRID}steps = 200\n"));
    let out = dir.join("runs");
    let text = stdout(&sweep(&file, &out));
    assert!(text.contains("4 runs into"), "{text}");
    assert!(text.contains("4 of 4 runs finished"), "{text}");
    for run in RUNS {
        let csv = fs::read_to_string(out.join(run).join("progress.csv")).unwrap();
        assert_eq!(
            csv.lines().count(),
            1 + 3,
            "{run}: header, row 0, two iterations"
        );
        assert!(text.contains(&format!("start {run}")), "{text}");
    }
    // Again: every run is found finished and left alone.
    let before: Vec<_> = RUNS
        .iter()
        .map(|r| mtime(&out.join(r).join("progress.csv")))
        .collect();
    let again = stdout(&sweep(&file, &out));
    for (run, time) in RUNS.iter().zip(before) {
        assert!(again.contains(&format!("skip {run}: finished")), "{again}");
        assert_eq!(mtime(&out.join(run).join("progress.csv")), time, "{run}");
    }
    assert!(!again.contains("start "), "{again}");

    assert_report_holds_the_csvs_numbers(&dir, &out);
    assert_a_broken_run_is_reported_and_the_others_done(&file, &out);
    fs::remove_dir_all(&dir).unwrap();
}

/// A report table cell: mean ± std.
fn cell((m, s): (f64, f64)) -> String {
    format!("{m:.2} ± {s:.2}")
}

/// `hiu report` on the tiny sweep in `out`: its table holds the numbers computed here from the CSVs.
fn assert_report_holds_the_csvs_numbers(dir: &Path, out: &Path) {
    let md = report(out, &dir.join("report.md"));
    assert!(dir.join("figures/navigation2d-200.png").is_file());
    assert_the_last_ten_evaluations_are_reported(&md, out);
    assert_the_final_evaluations_are_reported(&md, out);
    assert_the_untrained_runs_and_the_baselines_are_reported(&md, out);
    assert_every_run_is_listed(&md, out);
}

/// The rows of the last ten evaluations: per method and task, mean ± std over the seeds, the
/// mean episode length, and hiusac-1's return over SAC's.
fn assert_the_last_ten_evaluations_are_reported(md: &str, out: &Path) {
    let hiu1 = &RUNS[..2];
    let sac = &RUNS[2..];
    let x_hiu = final_mean_std(out, hiu1, "return_x");
    let x_sac = final_mean_std(out, sac, "return_x");
    let length = |runs, task| format!("{:.0}", final_mean_std(out, runs, task).0);
    let rows = [
        format!(
            "| x | hiusac-1 | 2 | {} | {} | – | {:.3} |",
            cell(x_hiu),
            length(hiu1, "length_x"),
            x_hiu.0 / x_sac.0
        ),
        format!(
            "| x | sac (trained on x) | 2 | {} | {} | – | – |",
            cell(x_sac),
            length(sac, "length_x")
        ),
        format!(
            "| compound | hiusac-1 | 2 | {} | {} | – | – |",
            cell(final_mean_std(out, hiu1, "return_compound")),
            length(hiu1, "length_compound")
        ),
    ];
    for row in rows {
        assert!(md.lines().any(|l| l == row), "no line {row} in:\n{md}");
    }
}

/// Final evaluations (configs/nav2d.toml asks for 100 episodes; Navigation2D defines no
/// success): per run the mean return of its x episodes.
fn assert_the_final_evaluations_are_reported(md: &str, out: &Path) {
    let hiu1 = &RUNS[..2];
    // Per run: the mean return and the mean episode length of task x.
    let x_final: Vec<(f64, f64)> = hiu1
        .iter()
        .map(|run| {
            let csv = fs::read_to_string(out.join(run).join("final_eval_episodes.csv")).unwrap();
            let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
            let at = |name| header.iter().position(|&c| c == name).unwrap();
            let (ret, steps) = (at("return"), at("steps"));
            let x: Vec<(f64, f64)> = csv
                .lines()
                .skip(1)
                .map(|l| l.split(',').collect::<Vec<_>>())
                .filter(|cells| cells[0] == "x")
                .map(|cells| (cells[ret].parse().unwrap(), cells[steps].parse().unwrap()))
                .collect();
            assert_eq!(x.len(), 100, "{run}");
            let sum = x.iter().fold((0.0, 0.0), |(r, s), (a, b)| (r + a, s + b));
            (sum.0 / 100.0, sum.1 / 100.0)
        })
        .collect();
    let mean = (x_final[0].0 + x_final[1].0) / 2.0;
    let std = (x_final.iter().map(|v| (v.0 - mean).powi(2)).sum::<f64>() / 1.0).sqrt();
    let length = (x_final[0].1 + x_final[1].1) / 2.0;
    let final_row = format!(
        "| x | hiusac-1 | 2 | 100 | {} | {length:.0} | – |",
        cell((mean, std))
    );
    assert!(
        md.lines().any(|l| l == final_row),
        "no line {final_row} in:\n{md}"
    );
}

/// Untrained: row 0 of the four runs shown for task x; and the zero-action and uniform-random
/// baselines on the runs' evaluation starts.
fn assert_the_untrained_runs_and_the_baselines_are_reported(md: &str, out: &Path) {
    let row0: Vec<f64> = RUNS
        .iter()
        .map(|r| {
            column(
                &fs::read_to_string(out.join(r).join("progress.csv")).unwrap(),
                "return_x",
            )[0]
        })
        .collect();
    let mean = row0.iter().sum::<f64>() / 4.0;
    let std = (row0.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / 3.0).sqrt();
    let untrained = format!(
        "| x | untrained (iteration 0) | 4 | {} | – | – | – |",
        cell((mean, std))
    );
    assert!(
        md.lines().any(|l| l == untrained),
        "no line {untrained} in:\n{md}"
    );
    // RUNS[0] and RUNS[1]: seeds 1 and 2.
    for baseline in [Baseline::ZeroAction, Baseline::UniformRandom] {
        let row = baseline_row_of_task_x([&out.join(RUNS[0]), &out.join(RUNS[1])], baseline);
        assert!(md.lines().any(|l| l == row), "no line {row} in:\n{md}");
    }
}

/// Every run is listed: complete, its env steps, its wall time and the commit of this test's
/// `hiu`.
fn assert_every_run_is_listed(md: &str, out: &Path) {
    for run in RUNS {
        let wall = column(
            &fs::read_to_string(out.join(run).join("progress.csv")).unwrap(),
            "wall_s",
        );
        // Built by this test's `hiu`: its commit, as the run's config.toml records it.
        let commit = hiu_run::VERSION
            .split_once("(commit ")
            .unwrap()
            .1
            .trim_end_matches(')');
        let line = format!("| `{run}` | complete | 200 | {:.1} | `{commit}` |", wall[2]);
        assert!(md.lines().any(|l| l == line), "no line {line} in:\n{md}");
    }
}

/// A baseline's row for task x, computed here from the configs of the runs' two seeds: each
/// seed's evaluation episodes (start states `eval.seed + e`) with zero actions, or with actions
/// uniform in [-1, 1] from the baseline's own stream, the x reward summed over the full horizon
/// (Navigation2D's protocol ignores dones), mean and std over the episodes of both seeds.
fn baseline_row_of_task_x(runs: [&Path; 2], baseline: Baseline) -> String {
    use hiu_config::Config;
    let (mut returns, mut horizon) = (Vec::new(), 0);
    for run in runs {
        let config = Config::load(&run.join("config.toml")).unwrap();
        let eval = hiu_run::eval::eval_spec(&config, config.eval.episodes);
        horizon = eval.horizon;
        assert!(eval.ignore_done);
        let mut env = config.env.make(Some(eval.horizon)).unwrap();
        let spec = env.spec().clone();
        let mut rng = hiu_shared::Rng::new(eval.seed ^ RANDOM_SEED_SALT);
        let (mut obs, mut next) = (vec![0.0; spec.obs_dim], vec![0.0; spec.obs_dim]);
        let (mut reward, mut done) = (vec![0.0; spec.n_tasks()], vec![false; spec.n_tasks()]);
        for episode in 0..eval.episodes {
            env.reset(eval.seed + episode as u64, &mut obs);
            let mut total = 0.0;
            for _ in 0..eval.horizon {
                let mut action = vec![0.0; spec.action_dim()];
                if baseline == Baseline::UniformRandom {
                    let squashed: Vec<f32> = (0..spec.action_dim())
                        .map(|_| rng.uniform_in(-1.0, 1.0) as f32)
                        .collect();
                    spec.scale_action(&squashed, &mut action);
                }
                env.step(&action, &mut next, &mut reward, &mut done);
                total += reward[0] as f64;
                std::mem::swap(&mut obs, &mut next);
            }
            returns.push(total);
        }
    }
    let n = returns.len() as f64;
    let mean = returns.iter().sum::<f64>() / n;
    let std = (returns.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / n).sqrt();
    // The episodes ignore done: each runs the whole horizon.
    format!(
        "| x | {} | {} episodes | {mean:.2} ± {std:.2} | {} | – | – |",
        baseline.label(),
        returns.len(),
        horizon
    )
}

/// A run that cannot go on is reported with its log; the others are still done.
fn assert_a_broken_run_is_reported_and_the_others_done(file: &Path, out: &Path) {
    let broken = out.join(RUNS[2]);
    fs::remove_dir_all(broken.join("checkpoints")).unwrap();
    fs::create_dir_all(broken.join("checkpoints/iter-000001")).unwrap();
    let csv = fs::read_to_string(broken.join("progress.csv")).unwrap();
    let cut: Vec<&str> = csv.lines().take(2).collect();
    fs::write(broken.join("progress.csv"), cut.join("\n") + "\n").unwrap();
    let failed = sweep(file, out);
    let stderr = String::from_utf8_lossy(&failed.stderr);
    assert_eq!(failed.status.code(), Some(1), "{stderr}");
    let log = broken.join("sweep.log");
    assert!(
        stderr.contains(&format!("1 failed: {}", RUNS[2])),
        "{stderr}"
    );
    assert!(
        stderr.contains(&format!("log {}", log.display())),
        "{stderr}"
    );
    assert!(fs::read_to_string(&log)
        .unwrap()
        .contains("no intact checkpoint"));
    let text = String::from_utf8_lossy(&failed.stdout);
    assert!(text.contains(&format!("resume {}", RUNS[2])), "{text}");
    assert!(
        text.contains(&format!("skip {}: finished", RUNS[3])),
        "{text}"
    );
}

/// Run `dir`'s progress: rows so far, and whether `hiu train` finished it.
fn run_progress(dir: &Path) -> (usize, bool) {
    let rows = fs::read_to_string(dir.join("progress.csv"))
        .map_or(0, |t| t.lines().count().saturating_sub(1));
    let log = fs::read_to_string(dir.join("train.log")).unwrap_or_default();
    (
        rows,
        rows == 31 && log.lines().last().is_some_and(|l| l.starts_with("done:")),
    )
}

#[test]
fn a_sweep_killed_with_sigkill_resumes_to_the_uninterrupted_result() {
    let dir = temp_dir("sweep-kill");
    let file = sweep_file(&dir, &format!("{GRID}steps = 3000\n"));
    let out = dir.join("killed");
    let mut sweep_process = Command::new(env!("CARGO_BIN_EXE_hiu"))
        .args([
            "sweep",
            "--allow-dirty",
            file.to_str().unwrap(),
            "--jobs",
            "2",
            "--out",
            out.to_str().unwrap(),
        ])
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    // Kill it once a run is finished and another one is under way (past its first rows, so
    // that its stop handler is in place).
    let deadline = Instant::now() + Duration::from_secs(600);
    let (finished, interrupted) = loop {
        let states: Vec<(usize, bool)> = RUNS.iter().map(|r| run_progress(&out.join(r))).collect();
        let finished: Vec<&str> = RUNS
            .iter()
            .zip(&states)
            .filter(|(_, s)| s.1)
            .map(|(r, _)| *r)
            .collect();
        let under_way: Vec<&str> = RUNS
            .iter()
            .zip(&states)
            .filter(|(_, s)| !s.1 && (3..25).contains(&s.0))
            .map(|(r, _)| *r)
            .collect();
        if !finished.is_empty() && !under_way.is_empty() {
            sweep_process.kill().unwrap();
            sweep_process.wait().unwrap();
            break (finished, under_way);
        }
        if Instant::now() > deadline || sweep_process.try_wait().unwrap().is_some() {
            let _ = sweep_process.kill();
            sweep_process.wait().unwrap();
            panic!("the sweep ended or timed out before the point to kill it: {states:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let times: Vec<_> = finished
        .iter()
        .map(|r| mtime(&out.join(r).join("progress.csv")))
        .collect();

    // The same command: it waits for the orphaned children to stop at their checkpoints.
    let text = stdout(&sweep(&file, &out));
    for (run, time) in finished.iter().zip(times) {
        assert!(text.contains(&format!("skip {run}: finished")), "{text}");
        assert_eq!(
            mtime(&out.join(run).join("progress.csv")),
            time,
            "{run} was redone"
        );
    }
    for run in &interrupted {
        assert!(text.contains(&format!("resume {run}")), "{text}");
        let log = fs::read_to_string(out.join(run).join("train.log")).unwrap();
        assert!(log.contains("stopped by a signal"), "{run}: {log}");
    }
    assert!(text.contains("4 of 4 runs finished"), "{text}");

    let whole = dir.join("whole");
    stdout(&sweep(&file, &whole));
    for run in RUNS {
        let read = |d: &Path| {
            without_wall_time(&fs::read_to_string(d.join(run).join("progress.csv")).unwrap())
        };
        let rows = read(&out);
        assert_eq!(rows.len(), 1 + 31, "{run}");
        assert_eq!(rows, read(&whole), "{run}");
    }
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn raising_a_sweeps_steps_lengthens_its_finished_runs_to_the_longer_runs_numbers() {
    let dir = temp_dir("sweep-longer");
    let out = dir.join("lengthened");
    let short = sweep_file(&dir.join("short"), &format!("{GRID}steps = 200\n"));
    let long = sweep_file(&dir.join("long"), &format!("{GRID}steps = 400\n"));
    stdout(&sweep(&short, &out));
    let text = stdout(&sweep(&long, &out));
    assert!(
        text.contains("(0 finished, 4 to resume, 0 to start)"),
        "{text}"
    );
    assert!(text.contains("4 of 4 runs finished"), "{text}");
    let whole = dir.join("whole");
    stdout(&sweep(&long, &whole));
    for run in RUNS {
        let read = |d: &Path| {
            without_wall_time(&fs::read_to_string(d.join(run).join("progress.csv")).unwrap())
        };
        assert_eq!(read(&out).len(), 1 + 5, "{run}");
        assert_eq!(read(&out), read(&whole), "{run}");
    }
    // Back to the shorter grid: refused before any run, every run left as it is.
    let again = sweep(&short, &out);
    assert!(!again.status.success());
    let stderr = String::from_utf8_lossy(&again.stderr);
    assert!(
        stderr.contains("holds a longer run (4 iterations) than the sweep file asks for (2)"),
        "{stderr}"
    );
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn sigterm_stops_the_sweep_and_its_runs_at_a_checkpoint() {
    let dir = temp_dir("sweep-term");
    let file = sweep_file(
        &dir,
        "methods = [\"hiusac-2\"]\nseeds = [3]\nsteps = 3000\n",
    );
    let out = dir.join("runs");
    let run = out.join("navigation2d-hiusac-2-s3");
    let sweep_process = Command::new(env!("CARGO_BIN_EXE_hiu"))
        .args([
            "sweep",
            "--allow-dirty",
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(300);
    while run_progress(&run).0 < 3 && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(20));
    }
    // SAFETY: a signal to our own child, not yet reaped.
    unsafe { libc::kill(sweep_process.id() as libc::pid_t, libc::SIGTERM) };
    let result = sweep_process.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(130), "{stderr}");
    assert!(
        stderr.contains("stopped by a signal: 0 of 1 runs finished"),
        "{stderr}"
    );
    let text = String::from_utf8_lossy(&result.stdout);
    assert!(
        text.contains("stopped navigation2d-hiusac-2-s3 at a checkpoint"),
        "{text}"
    );
    let log = fs::read_to_string(run.join("train.log")).unwrap();
    assert!(log.contains("stopped by a signal after"), "{log}");
    assert!(!run_progress(&run).1);
    fs::remove_dir_all(&dir).unwrap();
}
