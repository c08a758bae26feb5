//! Runs of an env the learner does not have (`env.external = true`): defined by their spec,
//! stepped by actor processes, evaluated by an evaluator process whose scores become the rows
//! of progress.csv. Here the external env is Navigation2D stepped by Rust actors, so that the
//! rows can be checked against the learner's own evaluation of the same policies.

use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::{Duration, Instant};

use actor_runs::finish;
use common::{hiu, temp_dir, workspace_root};
use hiu_shared::wire::{
    evaluator_node_name, EvalRequestHeader, EvalResultHeader, Transport, WIRE_FORMAT,
};
use nav2d_runs::start_training_with;
use run_tables::{kill_evaluator_after, table, table_returns};
use waiting::output_within;

// Not every helper of the shared test modules serves these tests.
#[allow(dead_code)]
mod common;

use common::{actor_runs, nav2d_runs, run_tables, waiting};

/// Navigation2D's spec, as an external env's config gives it.
const NAV2D_SPEC: &str = "external = true\nobs_dim = 2\naction_low = [-1.0, -1.0]\n\
                          action_high = [1.0, 1.0]\ntasks = [\"x\", \"y\", \"compound\"]\nhorizon = 30\n";

/// `configs/nav2d.toml` with `[env]` starting with `env_lines`, written next to `run`.
fn nav2d_config(run: &Path, env_lines: &str) -> PathBuf {
    let base = std::fs::read_to_string(workspace_root().join("configs/nav2d.toml")).unwrap();
    let path = run.with_extension("toml");
    std::fs::write(
        &path,
        base.replace("[env]\n", &format!("[env]\n{env_lines}")),
    )
    .unwrap();
    path
}

fn refusal(config: &Path, args: &[&str]) -> String {
    let mut all = vec!["train", "--quiet", "--config", config.to_str().unwrap()];
    all.extend(args);
    let out = hiu(&all);
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    String::from_utf8_lossy(&out.stderr).to_string()
}

#[test]
fn an_external_env_needs_its_whole_spec_and_actor_processes() {
    let run = temp_dir("external-refused");
    let without_horizon = NAV2D_SPEC.replace("horizon = 30\n", "");
    let e = refusal(&nav2d_config(&run, &without_horizon), &[]);
    assert!(e.contains("env.horizon: an external env"), "{e}");
    let e = refusal(&nav2d_config(&run, NAV2D_SPEC), &["--actors", "0"]);
    assert!(
        e.contains("actors.count = 0") && e.contains("external"),
        "{e}"
    );
    let e = refusal(&nav2d_config(&run, "obs_dim = 2\n"), &[]);
    assert!(
        e.contains(
            "env.obs_dim: a key of an external env (env.external = true), not of navigation2d"
        ),
        "{e}"
    );
    let bad_box = NAV2D_SPEC.replace("action_high = [1.0, 1.0]", "action_high = [1.0, -1.0]");
    let e = refusal(&nav2d_config(&run, &bad_box), &[]);
    assert!(e.contains("env.action_low[1] = -1"), "{e}");
    let one_task = NAV2D_SPEC.replace("[\"x\", \"y\", \"compound\"]", "[\"compound\"]");
    let e = refusal(&nav2d_config(&run, &one_task), &[]);
    assert!(e.contains("env.tasks: 1 names"), "{e}");
    assert!(!run.exists(), "a refused run wrote {}", run.display());
    // Every registered Gymnasium id fits after the Python actor's `gymnasium:` (the longest
    // MuJoCo one is 35 bytes); an id past the wire's 64 bytes is refused in one line.
    let mut config = hiu_config::Config::load(&nav2d_config(&run, NAV2D_SPEC)).unwrap();
    config.env.name = "gymnasium:InvertedDoublePendulum-v5".to_string();
    assert_eq!(config.env.spec().unwrap().id, config.env.name);
    config.env.name = format!("gymnasium:{}", "x".repeat(55));
    let e = config.env.spec().unwrap_err().to_string();
    assert!(
        e.contains("an external env's id must be 1 to 64 bytes"),
        "{e}"
    );
    // An evaluator for a run whose learner evaluates itself says so at once.
    std::fs::create_dir_all(&run).unwrap();
    std::fs::copy(
        workspace_root().join("configs/nav2d.toml"),
        run.join("config.toml"),
    )
    .unwrap();
    let out = hiu(&["actor", "--run", run.to_str().unwrap(), "--evaluate"]);
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && e.contains("is not external"),
        "{e}"
    );
    std::fs::remove_dir_all(&run).unwrap();
    let _ = std::fs::remove_file(run.with_extension("toml"));
}

/// `hiu eval` of the weights `weights` (a checkpoint folder or a policy file) with the env in
/// this process: the run's config without its external spec, and `args`. Returns its output.
fn local_eval(run: &Path, weights: &Path, args: &[&str]) -> String {
    let local = run.with_file_name(format!(
        "{}-local",
        run.file_name().unwrap().to_string_lossy()
    ));
    std::fs::create_dir_all(&local).unwrap();
    let config = std::fs::read_to_string(run.join("config.toml")).unwrap();
    let mut section = String::new();
    let kept: Vec<&str> = config
        .lines()
        .filter(|line| {
            if line.starts_with('[') {
                section = line.to_string();
            }
            let spec_key = [
                "external",
                "obs_dim",
                "action_low",
                "action_high",
                "tasks",
                "horizon",
            ]
            .iter()
            .any(|k| line.starts_with(&format!("{k} = ")));
            !(section == "[env]" && spec_key)
        })
        .collect();
    std::fs::write(local.join("config.toml"), kept.join("\n")).unwrap();
    let mut all = vec![
        "eval",
        local.to_str().unwrap(),
        "--checkpoint",
        weights.to_str().unwrap(),
    ];
    all.extend(args);
    let out = hiu(&all);
    assert!(out.status.success(), "{out:?}");
    let _ = std::fs::remove_dir_all(&local);
    String::from_utf8_lossy(&out.stdout).to_string()
}

/// `hiu train` of external Navigation2D for `steps` env steps into `run`, 2 Rust actors and the
/// Rust evaluator, in the background (stderr piped).
fn start_external(run: &Path, steps: usize) -> Child {
    let config = nav2d_config(run, NAV2D_SPEC);
    start_training_with(
        &config,
        run,
        &["--actors", "2", "--steps", &steps.to_string()],
    )
}

/// progress.csv holds one row per iteration 0..=`last`, in order, and the rows of
/// `checkpoints` (iteration, folder) are the learner's own evaluation of those weights; the
/// run leaves no shared memory. Removes the run and its config.
fn assert_rows_are_the_evaluators_and_remove(run: &Path, last: usize, checkpoints: &[usize]) {
    let rows = table(&run.join("progress.csv"));
    let iterations: Vec<String> = rows.iter().map(|r| r["iteration"].clone()).collect();
    let expected: Vec<String> = (0..=last).map(|i| i.to_string()).collect();
    assert_eq!(iterations, expected, "one row per iteration, in order");
    for &row in checkpoints {
        let by_evaluator: Vec<String> = ["return_compound", "return_x", "return_y"]
            .iter()
            .map(|c| format!("{:.3}", rows[row][*c].parse::<f64>().unwrap()))
            .collect();
        let checkpoint = run.join("checkpoints").join(format!("iter-{row:06}"));
        let local = table_returns(&local_eval(run, &checkpoint, &[]));
        assert_eq!(by_evaluator, local, "row {row}");
    }
    // The final evaluation (configs/nav2d.toml asks for 100 episodes per task) came from the
    // evaluator too: every episode as the learner's own `hiu eval` runs it.
    let csv = run.with_extension("local.csv");
    let policy = run.join("policy.safetensors");
    let args = ["--episodes", "100", "--episodes-csv", csv.to_str().unwrap()];
    let local = local_eval(run, &policy, &args);
    let final_csv = std::fs::read_to_string(run.join("final_eval_episodes.csv")).unwrap();
    assert_eq!(
        final_csv.lines().count(),
        301,
        "a header and 3 x 100 episodes"
    );
    assert_eq!(final_csv, std::fs::read_to_string(&csv).unwrap());
    let final_table = std::fs::read_to_string(run.join("final_eval.txt")).unwrap();
    assert_eq!(table_returns(&final_table), table_returns(&local));
    assert_hiu_eval_repeats_the_final_evaluation(run, &csv, &final_csv);
    let _ = std::fs::remove_file(&csv);
    let transport = hiu_shared::wire::Transport::create_for_run(run).unwrap();
    assert!(!transport.has_files(), "iceoryx2 files remain");
    std::fs::remove_dir_all(run).unwrap();
    let _ = std::fs::remove_file(run.with_extension("toml"));
}

/// `hiu eval` of the external run itself, by its evaluator: the final evaluation's 100
/// episodes per task again, episode by episode (`final_csv`); more episodes than the
/// evaluator was sized for, and `--sampled`, are refused in one line.
fn assert_hiu_eval_repeats_the_final_evaluation(run: &Path, csv: &Path, final_csv: &str) {
    let dir = run.to_str().unwrap();
    let out = hiu(&[
        "eval",
        dir,
        "--episodes",
        "100",
        "--episodes-csv",
        csv.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{out:?}");
    assert!(
        stderr.contains("evaluating on the run's evaluator (pid "),
        "{stderr}"
    );
    assert_eq!(std::fs::read_to_string(csv).unwrap(), final_csv);
    let table = String::from_utf8_lossy(&out.stdout);
    let final_table = std::fs::read_to_string(run.join("final_eval.txt")).unwrap();
    assert_eq!(table_returns(&table), table_returns(&final_table));
    for (args, says) in [
        (
            vec!["--episodes", "101"],
            "answers at most 100 episodes per task",
        ),
        (
            vec!["--sampled"],
            "--sampled: an external env's evaluator acts",
        ),
    ] {
        let out = hiu(&[&["eval", dir][..], &args].concat());
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{out:?}");
        assert!(
            stderr.contains(says) && stderr.lines().count() == 1,
            "{stderr}"
        );
    }
}

#[test]
fn an_evaluator_scores_every_iteration_exactly_and_its_crash_loses_no_row() {
    let run = temp_dir("external-run");
    let child = start_external(&run, 6000);
    let victim = kill_evaluator_after(&run, 3, Duration::from_secs(120));
    finish(child, Duration::from_secs(300));
    let log = std::fs::read_to_string(run.join("train.log")).unwrap();
    assert!(
        log.contains(&format!(
            "the evaluator (pid {victim}) was killed by signal 9: restarting"
        )),
        "{log}"
    );
    assert_rows_are_the_evaluators_and_remove(&run, 60, &[50, 60]);
}

#[test]
fn a_killed_external_run_resumes_and_asks_again_for_the_evaluations_its_checkpoint_held() {
    let run = temp_dir("external-resume");
    let mut child = start_external(&run, 6000);
    // Every checkpoint is taken as its iteration closes, before that iteration's scores are in.
    let start = Instant::now();
    while !run.join("checkpoints/iter-000020").exists() {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "no checkpoint 20"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let state = std::fs::read(run.join("checkpoints/iter-000020/state.safetensors")).unwrap();
    // A safetensors file opens with its JSON header's length (u64, little-endian), then the header.
    let len = u64::from_le_bytes(state[..8].try_into().unwrap()) as usize;
    let header = String::from_utf8_lossy(&state[8..8 + len]).to_string();
    assert!(
        header.contains("pending_params"),
        "checkpoint 20 holds no pending evaluation"
    );
    // Its actors and evaluator notice the learner is gone and leave.
    let transport = hiu_shared::wire::Transport::create_for_run(&run).unwrap();
    let live = || {
        let nodes = transport.nodes();
        nodes
            .iter()
            .any(|(_, s)| matches!(s, iceoryx2::prelude::NodeState::Alive(_)))
    };
    while live() {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "processes of the run stay"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    println!(
        "the killed learner's processes left after {:?}",
        start.elapsed()
    );
    let resumed = hiu(&["train", "--quiet", "--resume", run.to_str().unwrap()]);
    assert!(resumed.status.success(), "{resumed:?}");

    assert_rows_are_the_evaluators_and_remove(&run, 60, &[60]);
}

/// As a buggy second evaluator of the run in `run`: answers the first request it sees with
/// broken scores, and with good-looking ones; returns the request once the learner has read all
/// five results.
fn send_broken_results(run: &Path) -> EvalRequestHeader {
    let start = Instant::now();
    let within_a_minute = |what: &str| {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "{what} after 60 s"
        )
    };
    while !run.join("train.log").exists() {
        within_a_minute("no train.log");
        std::thread::sleep(Duration::from_millis(5));
    }
    let transport = Transport::create_for_run(run).unwrap();
    let node = transport.node(&evaluator_node_name(4_000_000)).unwrap();
    let ports = transport.evaluator_ports(&node, 3, 100).unwrap();
    let request = loop {
        if let Some(sample) = ports.requests.receive().unwrap() {
            break *sample.user_header();
        }
        within_a_minute("no evaluation request");
        std::thread::sleep(Duration::from_millis(1));
    };
    let good = EvalResultHeader {
        format: WIRE_FORMAT,
        n_tasks: 3,
        episodes: request.episodes,
        evaluator_pid: 4_000_000,
        iteration: request.iteration,
        grad_steps: request.grad_steps,
        request_id: request.request_id,
    };
    let nan = f64::NAN;
    // Every episode of every task alike: 30 steps, the return, the success, no gate.
    let episodes = |tasks: usize, total: f64, success: f64| {
        [30.0, total, success, nan].repeat(tasks * request.episodes as usize)
    };
    let broken: [(EvalResultHeader, Vec<f64>); 5] = [
        (
            EvalResultHeader { format: 7, ..good },
            episodes(3, -1.0, nan),
        ),
        (good, episodes(3, nan, nan)),
        (
            EvalResultHeader { n_tasks: 2, ..good },
            episodes(2, -1.0, nan),
        ),
        (good, episodes(3, -1.0, 1.5)),
        // Well-formed episodes for a request the run waits for, but not from its evaluator.
        (good, episodes(3, 12_345.0, nan)),
    ];
    for (header, values) in &broken {
        let sample = ports.results.loan_slice_uninit(values.len()).unwrap();
        let mut sample = sample.write_from_slice(values);
        *sample.user_header_mut() = *header;
        sample.send().unwrap();
    }
    // Samples a subscriber has not received yet go with their publisher (iceoryx2 issue #39):
    // it stays until the learner has read all five (in the CI run that failed, it was dropped
    // first and the learner saw none), and is gone before the run ends, so that the learner
    // removes the run's shared memory.
    let deadline = Instant::now() + Duration::from_secs(120);
    let rejections = || {
        std::fs::read_to_string(run.join("train.log"))
            .unwrap_or_default()
            .matches("rejected the evaluation result")
            .count()
    };
    while rejections() < 5 {
        assert!(
            Instant::now() < deadline,
            "the learner read {} of the 5 results in 120 s",
            rejections()
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    drop(ports);
    drop(node);
    request
}

#[test]
fn malformed_or_foreign_evaluation_results_are_rejected_and_counted_and_the_rows_stay_the_evaluators(
) {
    let run = temp_dir("external-bad-results");
    let child = start_external(&run, 3000);
    let request = send_broken_results(&run);
    finish(child, Duration::from_secs(300));

    let log = std::fs::read_to_string(run.join("train.log")).unwrap();
    let rejected: Vec<&str> = log
        .lines()
        .filter(|l| l.contains("rejected the evaluation result"))
        .collect();
    assert_eq!(rejected.len(), 5, "{log}");
    let two_tasks = format!("2 tasks and {} values", 2 * 4 * request.episodes);
    for why in [
        &format!("format 7, expected {WIRE_FORMAT}"),
        "task x: episode 0: a return of NaN",
        &two_tasks,
        "task x: episode 0: a success of 1.5",
        "not from the run's evaluator (pid ",
    ] {
        assert!(
            rejected.iter().any(|l| l.contains(why)),
            "no rejection for {why}: {log}"
        );
    }
    assert!(log.contains(", 5 rejected"), "{log}");
    let forged = table(&run.join("progress.csv"))
        .iter()
        .any(|r| r["return_compound"].parse::<f64>().unwrap() == 12_345.0);
    assert!(!forged, "a row holds the foreign scores");
    assert_rows_are_the_evaluators_and_remove(&run, 30, &[30]);
}

#[test]
fn a_report_and_a_plot_of_an_external_run_need_no_env_in_the_learner() {
    let parent = temp_dir("external-report");
    let run = parent.join("external-nav2d");
    std::fs::create_dir_all(&parent).unwrap();
    let config = nav2d_config(&parent, NAV2D_SPEC);
    // The config's spec is all that the learner, its run-end plot and hiu report read.
    let cfg = config.to_str().unwrap();
    let out = hiu(&[
        "train",
        "--quiet",
        "--config",
        cfg,
        "--run-dir",
        run.to_str().unwrap(),
        "--steps",
        "1000",
    ]);
    let log = std::fs::read_to_string(run.join("train.log")).unwrap_or_default();
    assert!(out.status.success(), "{out:?} {log}");
    assert!(!log.contains("no learning-curve plot"), "{log}");
    assert!(run.join("plots/learning_curves.png").exists());
    let report = parent.join("report.md");
    let out = hiu(&[
        "report",
        parent.to_str().unwrap(),
        "--out",
        report.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{out:?}");
    let md = std::fs::read_to_string(&report).unwrap();
    assert!(
        md.contains("No random-policy row: the env is external"),
        "{md}"
    );
    assert!(parent.join("figures/navigation2d-1000.png").exists());
    std::fs::remove_dir_all(&parent).unwrap();
    let _ = std::fs::remove_file(parent.with_extension("toml"));
}

/// `hiu train` of external Navigation2D into `run` for `steps` env steps with one actor, whose
/// command is `sh -c SCRIPT hiu ARGS...` (`script` decides what each launched process is) and
/// `eval.timeout_s` 120 s, in the background.
fn start_scripted(run: &Path, script: &str, extra_actors: &str, steps: usize) -> Child {
    let config = nav2d_config(run, NAV2D_SPEC);
    let text = std::fs::read_to_string(&config).unwrap();
    let extra = format!(
        "\n[actors]\ncommand = [\"sh\", \"-c\", {script:?}, {:?}]\n{extra_actors}",
        env!("CARGO_BIN_EXE_hiu")
    );
    let text = text.replace("[eval]\n", "[eval]\ntimeout_s = 120.0\n") + &extra;
    std::fs::write(&config, text).unwrap();
    start_training_with(
        &config,
        run,
        &["--actors", "1", "--steps", &steps.to_string()],
    )
}

#[test]
fn an_evaluator_that_cannot_run_ends_the_run_at_once_not_after_the_timeout() {
    let run = temp_dir("external-no-evaluator");
    // The actors are `hiu actor`; the evaluator (the same command with --evaluate) fails.
    let script = "case \"$*\" in *--evaluate*) echo 'evaluator: cannot load the env' >&2; \
                  exit 4;; esac; exec \"$0\" actor \"$@\"";
    let start = Instant::now();
    let child = start_scripted(&run, script, "max_restarts = 1\n", 2000);
    let out = output_within(child, Duration::from_secs(120), "the run");
    let took = start.elapsed();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("the evaluator is not running and cannot be restarted"),
        "{stderr}"
    );
    // Far sooner than the 120 s the learner would otherwise wait for the rows it owes.
    assert!(took < Duration::from_secs(60), "{took:?}");
    let log = std::fs::read_to_string(run.join("train.log")).unwrap();
    assert!(
        log.contains("the evaluator (pid") && log.contains("ends: evaluator: cannot load the env"),
        "{log}"
    );
    std::fs::remove_dir_all(&run).unwrap();
    let _ = std::fs::remove_file(run.with_extension("toml"));
}

/// SIGTERM while the evaluator owes rows (here it hangs) is heeded at once: the run stops
/// within seconds, not after `eval.timeout_s`, with one line saying what is outstanding, and
/// its checkpoint holds the request for a resume.
#[test]
fn sigterm_while_the_evaluator_owes_rows_stops_the_run_at_once() {
    let run = temp_dir("external-sigterm");
    let script = "case \"$*\" in *--evaluate*) exec sleep 600;; esac; exec \"$0\" actor \"$@\"";
    let child = start_scripted(&run, script, "", 100_000);
    let start = Instant::now();
    while !run.join("checkpoints").exists() || !run.join("train.log").exists() {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "the run never started"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_secs(2));
    let signalled = Instant::now();
    let kill = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let out = output_within(child, Duration::from_secs(120), "the run");
    let took = signalled.elapsed();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("stopped by a signal with the evaluation of iteration"),
        "{stderr}"
    );
    assert!(
        stderr.contains("continue with hiu train --resume"),
        "{stderr}"
    );
    // The learner waited 1.5 s for the rows, not the 120 s of eval.timeout_s.
    assert!(took < Duration::from_secs(30), "{took:?}");
    std::fs::remove_dir_all(&run).unwrap();
    let _ = std::fs::remove_file(run.with_extension("toml"));
}
