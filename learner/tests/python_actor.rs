//! The Python actor (`actor/python`, package `hiu_actor`) against the Rust side: its numpy
//! forward pass against `PolicyNet::forward` on the same weights, and Python actor processes
//! feeding a Rust learner over shared memory (learning, joining by hand, SIGTERM, a wrong spec,
//! `kill -9` and restarts, weights and stops from a node other than the learner's).
//!
//! The Python side lives in a virtual environment: `HIU_PYTHON` names its interpreter, else
//! `<workspace>/.venv/bin/python`, which `bash .ci/setup-python` creates.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use common::{python, temp_dir, workspace_root};
use hiu_shared::nn::Rows;
use hiu_shared::policy::{Composition, PolicyBuffers, PolicyNet, LOG_STD_MAX, LOG_STD_MIN};
use hiu_shared::wire::Transport;
use hiu_shared::Rng;
use run_tables::{
    assert_navigation2d_learned, assert_nothing_refused, kill_evaluator_after, num, table,
    wait_for_env_steps, wait_for_live_actors, wait_for_successor,
};
use waiting::output_within;

#[path = "common/waiting.rs"]
mod waiting;
// Not every helper of the shared test module serves these tests.
#[allow(dead_code)]
mod common;
#[allow(dead_code)]
#[path = "common/run_tables.rs"]
mod run_tables;
#[path = "common/squatted.rs"]
mod squatted;

/// The machine has few cores: the trainings of these tests take turns.
static MACHINE: Mutex<()> = Mutex::new(());

/// The Python actor's `--env` for the Navigation2D port.
const NAV2D_PORT: &str = "hiu_actor.envs:Navigation2D";

fn as_bytes(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// Means, stds and actions of every task from the Rust forward and from numpy, for random
/// observations and noise, on initial parameters; with `clamped`, the log-std biases of every
/// Gaussian head are moved past both clamps (alternately +5 and -9 per action dimension), so
/// the log-std clamp and, where the composition makes it, the compound std clamp act.
fn both_forwards(
    algo: &str,
    composition: Option<Composition>,
    clamped: bool,
) -> (Vec<f32>, Vec<f32>) {
    let (obs_dim, action_dim, hidden, rows) = (5, 3, 32, 16);
    let n_composable = if composition.is_some() { 2 } else { 0 };
    let net = PolicyNet::new(obs_dim, action_dim, hidden, n_composable, composition).unwrap();
    let mut rng = Rng::new(17);
    let mut params: Vec<f32> = net.init::<f32>(&mut rng);
    if clamped {
        for head in &net.heads()[..n_composable.max(1)] {
            let bias = head.out.bias_mut(&mut params);
            for (i, b) in bias[action_dim..].iter_mut().enumerate() {
                *b = if i % 2 == 0 { 5.0 } else { -9.0 };
            }
        }
    }
    let obs: Vec<f32> = (0..rows * obs_dim)
        .map(|_| rng.uniform_in(-3.0, 3.0) as f32)
        .collect();
    let mut buf = PolicyBuffers::new(&net, rows);
    buf.sample_noise(&mut rng, rows);
    net.forward(&params, Rows::dense(&obs, rows, obs_dim), &mut buf);
    let tasks = net.n_tasks();
    if clamped {
        // Both clamps act on some entries.
        let stds = &buf.std[0][..rows * action_dim];
        for bound in [LOG_STD_MAX, LOG_STD_MIN] {
            let clamped_std = (bound as f32).exp();
            assert!(stds.contains(&clamped_std), "no std at {clamped_std}");
        }
    }
    let mut rust = Vec::new();
    for field in [&buf.mean, &buf.std, &buf.action] {
        for task in field.iter().take(tasks) {
            rust.extend_from_slice(&task[..rows * action_dim]);
        }
    }

    let dir = temp_dir(&format!("forward-{algo}-{clamped}"));
    std::fs::create_dir_all(&dir).unwrap();
    let mut input = as_bytes(&params);
    input.extend(as_bytes(&obs));
    input.extend(as_bytes(&buf.eps[..rows * action_dim]));
    std::fs::write(dir.join("in.f32"), input).unwrap();
    let env_tasks = if composition.is_some() { 3 } else { 1 };
    let out = Command::new(python())
        .arg(workspace_root().join("actor/python/tests/forward.py"))
        .args([algo, "5", "3", "32", &env_tasks.to_string(), "16"])
        .arg(dir.join("in.f32"))
        .arg(dir.join("out.f32"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let numpy: Vec<f32> = std::fs::read(dir.join("out.f32"))
        .unwrap()
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    std::fs::remove_dir_all(&dir).unwrap();
    (rust, numpy)
}

#[test]
fn the_numpy_forward_pass_matches_rust_to_1e_5() {
    for (algo, composition) in [
        ("hiusac-1", Some(Composition::WeightedSum)),
        ("hiusac-2", Some(Composition::Product)),
        ("sac", None),
    ] {
        for clamped in [false, true] {
            let (rust, numpy) = both_forwards(algo, composition, clamped);
            assert_eq!(rust.len(), numpy.len(), "{algo}");
            let worst = rust
                .iter()
                .zip(&numpy)
                .map(|(r, n)| (r - n).abs() / r.abs().max(1.0))
                .fold(0.0f32, f32::max);
            println!("{algo}, log-stds clamped: {clamped}: largest difference {worst:.2e}");
            assert!(worst <= 1e-5, "{algo}, clamped {clamped}: {worst}");
        }
    }
}

#[test]
fn the_python_package_tests_pass() {
    // The reward-vector protocol on Gymnasium's Reacher-v5, the evaluator's protocol, the
    // actor's exploration noise, its slot, the action-box check, and the ctypes headers against
    // docs/multiprocess.md (actor/python/tests): all eleven of them, so that a file pytest no
    // longer collects fails.
    let out = Command::new(python())
        .args([
            "-m",
            "pytest",
            "-q",
            "-p",
            "no:cacheprovider",
            "actor/python/tests",
        ])
        .current_dir(workspace_root())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    println!("{text}");
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(text.contains("16 passed"), "{text}");
}

/// `hiu train` on Navigation2D into `run` whose `count` actors are Python processes on the
/// Navigation2D port, with `args`, in the background.
fn start_training(run: &Path, count: usize, args: &[&str]) -> Child {
    start_training_on(run, "", count, args)
}

/// As `start_training`, with `env_lines` opening the config's `[env]` table.
fn start_training_on(run: &Path, env_lines: &str, count: usize, args: &[&str]) -> Child {
    training(run, &TrainedOn::nav2d_port(env_lines), count, args)
        .spawn()
        .expect("hiu runs")
}

/// What a test's Python processes run on: their `--env`, the lines that open the config's
/// `[env]` table and those that replace its `final_episodes` line, a folder for PYTHONPATH.
struct TrainedOn<'a> {
    port: &'a str,
    /// The config the run's is made from, under configs/.
    base: &'a str,
    env_lines: &'a str,
    final_eval_lines: &'a str,
    python_path: Option<&'a Path>,
}

impl<'a> TrainedOn<'a> {
    fn nav2d_port(env_lines: &'a str) -> Self {
        TrainedOn {
            port: NAV2D_PORT,
            base: "nav2d.toml",
            env_lines,
            final_eval_lines: "final_episodes = 100",
            python_path: None,
        }
    }
}

/// The `hiu train` command of a run into `run` whose `count` actors are Python processes (and
/// its evaluator too, for an external env) on `on`, with `args`; its config written next to `run`.
fn training(run: &Path, on: &TrainedOn, count: usize, args: &[&str]) -> Command {
    std::fs::create_dir_all(run).unwrap();
    let base = std::fs::read_to_string(workspace_root().join("configs").join(on.base)).unwrap();
    assert!(base.contains("\nfinal_episodes = 100\n"));
    let base = base
        .replace("[env]\n", &format!("[env]\n{}", on.env_lines))
        .replace(
            "\nfinal_episodes = 100\n",
            &format!("\n{}\n", on.final_eval_lines),
        );
    let config = format!(
        "{base}\n[actors]\ncount = {count}\ncommand = [{:?}, \"-m\", \"hiu_actor\", \"--env\", {:?}]\n",
        python().to_string_lossy(),
        on.port
    );
    let config_path = run.with_extension("toml");
    std::fs::write(&config_path, config).unwrap();
    let mut command = Command::new(env!("CARGO_BIN_EXE_hiu"));
    command
        .args(["train", "--quiet", "--config"])
        .arg(&config_path)
        .arg("--run-dir")
        .arg(run)
        .args(args)
        .current_dir(workspace_root())
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    if let Some(dir) = on.python_path {
        command.env("PYTHONPATH", dir);
    }
    command
}

fn finish(child: Child, timeout: Duration) {
    let out = output_within(child, timeout, "hiu train");
    assert!(
        out.status.success(),
        "hiu train failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn transport_of(run: &Path) -> Transport {
    std::fs::create_dir_all(run).unwrap();
    Transport::create_for_run(run).unwrap()
}

/// Nothing of the run's prefix is left in shared memory; removes the run and its config.
fn assert_clean_and_remove(transport: &Transport, run: &Path) {
    assert!(
        !transport.has_files(),
        "iceoryx2 files of prefix {} remain",
        transport.prefix()
    );
    std::fs::remove_dir_all(run).unwrap();
    let _ = std::fs::remove_file(run.with_extension("toml"));
}

/// The number after "sent " in an actor's stop line for `pid`, and whether it was acknowledged.
fn sent_batches(log: &str, pid: &str) -> (f64, bool) {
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

#[test]
fn two_python_actors_learn_navigation2d_within_12000_env_steps() {
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let run = temp_dir("py-learn");
    let transport = transport_of(&run);
    finish(
        start_training(&run, 2, &["--utd", "1", "--steps", "12000"]),
        Duration::from_secs(600),
    );
    // The checks of tests/multiprocess.rs (Rust actors).
    assert_navigation2d_learned(&run);
    let actors = table(&run.join("actors.csv"));
    assert_eq!(actors.len(), 2, "{actors:?}");
    for row in &actors {
        assert_eq!(row["env"], "navigation2d");
        assert_eq!(row["state"], "stopped", "{row:?}");
        // Every batch was taken with weights at most a few broadcasts old.
        assert!(num(row, "policy_lag_max") <= 10.0, "{row:?}");
        let log =
            std::fs::read_to_string(run.join(format!("actors/actor-{}.log", row["actor_id"])))
                .unwrap();
        let (sent, acknowledged) = sent_batches(&log, &row["pid"]);
        assert!(acknowledged, "{log}");
        assert_eq!(num(row, "batches_received"), sent, "{log}");
    }
    assert_clean_and_remove(&transport, &run);
}

/// Free-running Python actors (`--utd 0`) stream until the very end: a batch sent as the
/// learner's subscriber goes away ends the actor's run like the Rust actor's (no `SendError`
/// traceback), and every actor is counted as stopped, not died.
/// K = 4 from Python: the port of navigation2d-4 at the run's compound goal feeds five
/// rewards and done flags per transition, none refused.
#[test]
fn a_python_actor_feeds_navigation2d_4() {
    let run = temp_dir("python-nav4");
    let on = TrainedOn {
        port: "hiu_actor.envs:Navigation2D4",
        base: "nav2d_4.toml",
        env_lines: "",
        final_eval_lines: "final_episodes = 0",
        python_path: None,
    };
    let child = training(&run, &on, 1, &["--steps", "300"]).spawn().unwrap();
    finish(child, Duration::from_secs(120));
    let rows = table(&run.join("progress.csv"));
    assert_eq!(rows.len(), 4);
    let last = &rows[3];
    assert_nothing_refused(last);
    let actors = table(&run.join("actors.csv"));
    assert!(
        actors.iter().all(|a| a["env"] == "navigation2d-4"),
        "{actors:?}"
    );
    std::fs::remove_dir_all(&run).unwrap();
}

#[test]
fn free_running_python_actors_stop_cleanly_at_the_end_of_a_run() {
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let run = temp_dir("py-free");
    let transport = transport_of(&run);
    finish(
        start_training(&run, 2, &["--utd", "0", "--steps", "3000"]),
        Duration::from_secs(300),
    );
    let actors = table(&run.join("actors.csv"));
    assert_eq!(actors.len(), 2, "{actors:?}");
    for row in &actors {
        assert_eq!(row["state"], "stopped", "{row:?}");
        let log =
            std::fs::read_to_string(run.join(format!("actors/actor-{}.log", row["actor_id"])))
                .unwrap();
        assert!(
            !log.contains("Traceback") && !log.contains("SendError"),
            "{log}"
        );
        assert!(log.contains(") stopped ("), "{log}");
    }
    assert_clean_and_remove(&transport, &run);
}

#[test]
fn python_actors_and_a_python_evaluator_train_an_external_env_and_a_killed_evaluator_loses_no_row()
{
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let run = temp_dir("py-external");
    let transport = transport_of(&run);
    let spec =
        "external = true\nobs_dim = 2\naction_low = [-1.0, -1.0]\naction_high = [1.0, 1.0]\n\
                tasks = [\"x\", \"y\", \"compound\"]\nhorizon = 30\n";
    let child = start_training_on(&run, spec, 2, &["--steps", "4000"]);
    let victim = kill_evaluator_after(&run, 3, Duration::from_secs(120));
    finish(child, Duration::from_secs(300));
    let rows = table(&run.join("progress.csv"));
    let iterations: Vec<f64> = rows.iter().map(|r| num(r, "iteration")).collect();
    assert_eq!(iterations, (0..=40).map(f64::from).collect::<Vec<_>>());
    for row in &rows {
        // Navigation2D's returns over 30 steps lie in [-30 * 20, 0].
        for task in ["return_compound", "return_x", "return_y"] {
            assert!((-600.0..=0.0).contains(&num(row, task)), "{row:?}");
        }
    }
    let log = std::fs::read_to_string(run.join("train.log")).unwrap();
    assert!(
        log.contains(&format!(
            "the evaluator (pid {victim}) was killed by signal 9: restarting"
        )),
        "{log}"
    );
    let evaluator = std::fs::read_to_string(run.join("actors/evaluator.log")).unwrap();
    assert!(
        evaluator.contains("iteration 40, 3 episodes per task: "),
        "{evaluator}"
    );
    // The final evaluation (100 episodes per task in configs/nav2d.toml), by the evaluator too.
    assert!(
        evaluator.contains("iteration 40, 100 episodes per task: "),
        "{evaluator}"
    );
    let episodes = table(&run.join("final_eval_episodes.csv"));
    assert_eq!(episodes.len(), 300, "3 tasks x 100 episodes");
    for row in &episodes {
        assert_eq!(num(row, "steps"), 30.0, "{row:?}");
        assert!((-600.0..=0.0).contains(&num(row, "return")), "{row:?}");
    }
    let final_table = std::fs::read_to_string(run.join("final_eval.txt")).unwrap();
    assert!(final_table.contains("| 100 |"), "{final_table}");
    assert_clean_and_remove(&transport, &run);
}

/// A test double for an evaluator whose env fails: Navigation2D that, in the evaluator, raises
/// on any start beyond the first three of an evaluation (the per-iteration evaluations run
/// three, the final one six), so that the evaluator fails on every final request.
const FAILS_ON_THE_FINAL_EVALUATION: &str = r#"
import sys

from hiu_actor.envs import Navigation2D


class FailsOnTheFinalEvaluation(Navigation2D):
    first_seed = None

    def reset(self, seed):
        if "--evaluate" in sys.argv:
            first = FailsOnTheFinalEvaluation.first_seed
            if first is None:
                FailsOnTheFinalEvaluation.first_seed = first = seed
            if (seed - first) % (1 << 64) >= 3:
                raise RuntimeError("this test's env has no start beyond the third")
        return super().reset(seed)
"#;

#[test]
fn an_evaluator_that_fails_the_final_evaluation_costs_only_the_final_evaluation() {
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let run = temp_dir("py-final-fails");
    let transport = transport_of(&run);
    let module_dir = run.with_extension("python");
    std::fs::create_dir_all(&module_dir).unwrap();
    std::fs::write(
        module_dir.join("failing_final.py"),
        FAILS_ON_THE_FINAL_EVALUATION,
    )
    .unwrap();
    let on = TrainedOn {
        port: "failing_final:FailsOnTheFinalEvaluation",
        base: "nav2d.toml",
        env_lines: "external = true\nobs_dim = 2\naction_low = [-1.0, -1.0]\n\
                    action_high = [1.0, 1.0]\ntasks = [\"x\", \"y\", \"compound\"]\nhorizon = 30\n",
        // Six episodes: the learner waits 4 s per 3 (eval.episodes), 8 s in all. The same 4 s
        // bound the wait for the run's last rows, which a slow evaluator start takes from.
        final_eval_lines: "final_episodes = 6\ntimeout_s = 4.0",
        python_path: Some(&module_dir),
    };
    let child = training(&run, &on, 1, &["--steps", "1000"])
        .spawn()
        .expect("hiu runs");
    finish(child, Duration::from_secs(300));
    let rows = table(&run.join("progress.csv"));
    let iterations: Vec<f64> = rows.iter().map(|r| num(r, "iteration")).collect();
    assert_eq!(iterations, (0..=10).map(f64::from).collect::<Vec<_>>());
    let log = std::fs::read_to_string(run.join("train.log")).unwrap();
    assert!(
        log.contains("final evaluation: asked the evaluator for 6 episodes per task"),
        "{log}"
    );
    // The restart fails the request again, the same way: not restarted once more, and the
    // wait ends then (or at its 8 s, on a machine slow enough to start the evaluator late).
    assert!(
        log.contains(") exited with code 1: restarting in 250 ms (1 of 5 restarts)"),
        "{log}"
    );
    assert!(
        log.contains("no final evaluation: the evaluator is not running and cannot be restarted")
            || log.contains("no final evaluation: the evaluator sent none within 8 s"),
        "{log}"
    );
    let evaluator = std::fs::read_to_string(run.join("actors/evaluator.log")).unwrap();
    assert!(
        evaluator.contains("no start beyond the third"),
        "{evaluator}"
    );
    assert!(!run.join("final_eval.txt").exists());
    assert!(!run.join("final_eval_episodes.csv").exists());
    std::fs::remove_dir_all(&module_dir).unwrap();
    assert_clean_and_remove(&transport, &run);
}

#[test]
fn a_python_actor_joins_by_hand_hands_in_its_batches_on_sigterm_and_a_wrong_spec_is_rejected() {
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let run = temp_dir("py-join");
    let transport = transport_of(&run);
    // A budget no machine finishes before the joined actors are done: the test stops the run
    // itself (SIGTERM).
    let child = start_training(&run, 1, &["--steps", "1000000"]);
    wait_for_env_steps(&run, 500.0, Duration::from_secs(120));
    let join = |args: &[&str]| {
        Command::new(python())
            .args(["-m", "hiu_actor", "--run"])
            .arg(&run)
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let joined = join(&["--env", NAV2D_PORT, "--id", "7", "--seed", "5"]);
    // Gymnasium's MuJoCo Reacher through the built-in tasks: 10 observations, not the run's 2.
    let foreign = join(&["--env", "gymnasium:Reacher-v5", "--id", "8"]);
    // Both are streaming (the learner has counted batches of each) before they are stopped.
    let start = Instant::now();
    loop {
        let actors = table(&run.join("actors.csv"));
        let counted = |id: &str, column: &str| {
            actors
                .iter()
                .any(|r| r["actor_id"] == id && num(r, column) > 0.0)
        };
        if counted("7", "batches_received") && counted("8", "batches_rejected") {
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "the joined actors never streamed: {actors:?}"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    let sigterm = |c: &Child| {
        assert!(Command::new("kill")
            .args(["-TERM", &c.id().to_string()])
            .status()
            .unwrap()
            .success())
    };
    sigterm(&joined);
    let joined_pid = joined.id().to_string();
    let out = joined.wait_with_output().unwrap();
    let joined_log = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        out.status.success(),
        "{joined_log}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        joined_log.contains("stopped (termination signal)"),
        "{joined_log}"
    );
    let (sent, acknowledged) = sent_batches(&joined_log, &joined_pid);
    assert!(acknowledged, "{joined_log}");
    assert!(sent > 0.0, "{joined_log}");
    // Told by its ack, the actor of another env exits by itself with the learner's reason.
    let out = foreign.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains("actor 8: the learner refuses this actor's batches"),
        "{err}"
    );
    sigterm(&child);
    finish(child, Duration::from_secs(60));

    let actors = table(&run.join("actors.csv"));
    let seven = actors
        .iter()
        .find(|r| r["actor_id"] == "7")
        .expect("actor 7 counted");
    // Everything it sent before SIGTERM arrived: none lost, none rejected.
    assert_eq!(num(seven, "batches_received"), sent, "{seven:?}");
    assert_eq!(num(seven, "batches_missing"), 0.0);
    assert_eq!(num(seven, "batches_rejected"), 0.0);
    let eight = actors
        .iter()
        .find(|r| r["actor_id"] == "8")
        .expect("actor 8 counted");
    assert_eq!(eight["spec_mismatch"], "true");
    assert_eq!(num(eight, "batches_received"), 0.0);
    assert!(num(eight, "batches_rejected") > 0.0);
    let log = std::fs::read_to_string(run.join("train.log")).unwrap();
    let mismatches: Vec<&str> = log.lines().filter(|l| l.contains("differs")).collect();
    assert_eq!(mismatches.len(), 1, "{log}");
    assert!(mismatches[0].contains("actor 8"), "{}", mismatches[0]);
    assert!(
        mismatches[0].contains("gymnasium:Reacher-v5 (obs 10, actions 2, tasks 3)"),
        "{}",
        mismatches[0]
    );
    assert!(
        mismatches[0].contains("navigation2d (obs 2, actions 2, tasks 3)"),
        "{}",
        mismatches[0]
    );
    assert_clean_and_remove(&transport, &run);
}

#[test]
fn a_killed_python_actor_is_restarted_and_nothing_is_lost() {
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let run = temp_dir("py-kill");
    let transport = transport_of(&run);
    // Enough steps after the kill for a Python successor to start on a fast machine.
    let child = start_training(&run, 2, &["--steps", "12000"]);
    wait_for_env_steps(&run, 1000.0, Duration::from_secs(120));
    let victim = wait_for_live_actors(&run, 2, Duration::from_secs(60))
        .into_iter()
        .find(|r| r["actor_id"] == "0")
        .expect("actor 0 has sent batches");
    let pid = victim["pid"].clone();
    assert!(Command::new("kill")
        .args(["-9", &pid])
        .status()
        .unwrap()
        .success());
    wait_for_successor(&run, "0", &pid, Duration::from_secs(60));
    finish(child, Duration::from_secs(300));

    let rows = table(&run.join("progress.csv"));
    let last = rows.last().unwrap();
    assert_eq!(num(last, "env_steps"), 12000.0);
    assert!(num(last, "actor_restarts") >= 1.0);
    assert_eq!(num(last, "batches_missing"), 0.0);
    let actors = table(&run.join("actors.csv"));
    let killed = actors.iter().find(|r| r["pid"] == pid).unwrap();
    assert_eq!(killed["state"], "died");
    assert!(
        actors
            .iter()
            .any(|r| r["actor_id"] == "0" && r["pid"] != pid && num(r, "batches_received") > 0.0),
        "actor 0 was not restarted: {actors:?}"
    );
    // Every actor that stopped cleanly had all its batches received.
    let logs = std::fs::read_to_string(run.join("actors/actor-0.log")).unwrap()
        + &std::fs::read_to_string(run.join("actors/actor-1.log")).unwrap();
    for row in actors.iter().filter(|r| r["state"] == "stopped") {
        let (sent, acknowledged) = sent_batches(&logs, &row["pid"]);
        assert!(acknowledged, "{logs}");
        assert_eq!(
            num(row, "batches_received") + num(row, "batches_rejected"),
            sent
        );
        assert_eq!(num(row, "batches_missing"), 0.0);
    }
    assert_clean_and_remove(&transport, &run);
}

#[test]
fn a_python_actor_exits_when_the_learner_is_killed() {
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let run = temp_dir("py-orphan");
    let transport = transport_of(&run);
    let mut child = start_training(&run, 1, &["--steps", "20000"]);
    wait_for_env_steps(&run, 500.0, Duration::from_secs(120));
    // Its row, read before the learner dies: the learner lists an actor within 100 ms of its
    // first batch, and killed sooner it leaves a table without it (the CI failure this pins).
    let pid = wait_for_live_actors(&run, 1, Duration::from_secs(60))[0]["pid"].clone();
    child.kill().unwrap();
    child.wait().unwrap();
    let log_path = run.join("actors/actor-0.log");
    let start = Instant::now();
    let log = loop {
        let log = std::fs::read_to_string(&log_path).unwrap();
        if log.contains("stopped (the learner is gone)") {
            break log;
        }
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "the actor did not notice: {log}"
        );
        std::thread::sleep(Duration::from_millis(100));
    };
    // And the process is gone (or a zombie waiting for whoever adopted it).
    let stat = Path::new("/proc").join(&pid).join("stat");
    let start = Instant::now();
    while std::fs::read_to_string(&stat).is_ok_and(|s| !s.contains(") Z ")) {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "actor {pid} still runs after: {log}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    // What the killed learner left is removed as the next run on the folder would.
    std::thread::sleep(Duration::from_millis(500));
    transport.remove_dead_nodes();
    transport.remove_files();
    assert_clean_and_remove(&transport, &run);
}

#[test]
fn a_python_actor_takes_weights_and_a_stop_only_from_the_learners_node() {
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let run = temp_dir("py-fake-learner");
    let transport = transport_of(&run);
    std::fs::copy(
        workspace_root().join("configs/nav2d.toml"),
        run.join("config.toml"),
    )
    .unwrap();
    let mut actor = Command::new(python());
    actor
        .args(["-m", "hiu_actor", "--run"])
        .arg(&run)
        .args(["--env", NAV2D_PORT, "--id", "5", "--seed", "1"]);
    squatted::an_actor_heeds_only_the_learners_node(&run, actor);
    assert_clean_and_remove(&transport, &run);
}
