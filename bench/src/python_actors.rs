//! `python`: Python actor processes on Gymnasium's `Reacher-v5` (`configs/gym_reacher.toml`):
//! transitions per second from 1 and 2 actors with the learner running free (utd 0), next to
//! the same env stepped by a plain Gymnasium loop with random actions in one process, so that
//! the ratio is what our actor costs (its numpy policy forward, the batch written into shared
//! memory, the credit) over the env itself.

use std::path::Path;
use std::process::Command;

use hiu_config::Config;

use crate::system::measure;

/// Env steps per measured run (20 iterations of the config's 1000).
const STEPS: usize = 20_000;
const PLAIN_STEPS: usize = 20_000;
/// The envs per actor of the batched rows (a divisor of the config's batch of 32).
const ENVS: usize = 8;

/// A plain Gymnasium loop: `PLAIN_STEPS` random-action steps of Reacher-v5 with resets; prints
/// steps per second.
const PLAIN_LOOP: &str = r#"
import sys, time, gymnasium
env = gymnasium.make("Reacher-v5")
env.reset(seed=0)
env.action_space.seed(0)
n = int(sys.argv[1])
start = time.perf_counter()
for _ in range(n):
    _, _, terminated, truncated, _ = env.step(env.action_space.sample())
    if terminated or truncated:
        env.reset()
print(n / (time.perf_counter() - start))
"#;

pub fn run() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let hiu = std::env::current_exe().expect("exe").with_file_name("hiu");
    let python = std::env::var_os("HIU_PYTHON")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| root.join(".venv/bin/python"));
    if !hiu.exists() || !python.exists() {
        eprintln!(
            "bench python needs the hiu binary next to this one and the Python actor in .venv \
             (cargo build --release -p hiu-cli --bin hiu; bash .ci/setup-python)"
        );
        std::process::exit(2);
    }
    let out = Command::new(&python)
        .args(["-c", PLAIN_LOOP, &PLAIN_STEPS.to_string()])
        .output()
        .expect("python runs");
    let plain: f64 = String::from_utf8_lossy(&out.stdout)
        .trim()
        .parse()
        .unwrap_or_else(|_| {
            panic!(
                "the plain loop failed: {}",
                String::from_utf8_lossy(&out.stderr)
            )
        });
    let mut config =
        Config::load(&root.join("configs/gym_reacher.toml")).expect("a shipped config loads");
    // Its actors' interpreter, ../.venv/bin/python, is relative to the config's folder.
    config.anchor(&root.join("configs"));
    println!("\n## python: Python actors on Gymnasium Reacher-v5 (utd 0, evaluations excluded)\n");
    println!("| stepping | processes | env steps/s | vs plain loop | learner grad steps/s |");
    println!("|---|---|---|---|---|");
    println!("| plain Gymnasium loop, random actions | 1 | {plain:.0} | 1.00 | - |");
    let scratch = std::env::temp_dir().join(format!("hiu-bench-python-{}", std::process::id()));
    for envs in [1, ENVS] {
        // `--envs N`: N envs per actor, one batched policy forward for their N steps.
        let mut config = config.clone();
        config
            .actors
            .command
            .extend(["--envs".into(), envs.to_string()]);
        for actors in [1, 2] {
            let run = scratch.join(format!("reacher-v5-a{actors}-e{envs}"));
            let m = measure(&hiu, root, &config, &run, STEPS, actors, 0.0);
            println!(
                "| hiu_actor --envs {envs} (numpy policy, shared memory) | {actors} | {:.0} | {:.2} | {:.0} |",
                m.env_rate,
                m.env_rate / plain,
                m.grad_rate
            );
        }
    }
    let _ = std::fs::remove_dir_all(&scratch);
}
