//! The Python actor (`actor/python`, package `hiu_actor`) against the Rust side: its numpy
//! forward pass against `PolicyNet::forward` on the same weights, and the package's own tests.
//! Python actor processes feeding a Rust learner are in `python_actor_training.rs` (learning,
//! an external env and its evaluator) and `python_actor_lifecycle.rs` (joining by hand,
//! SIGTERM, a wrong spec, `kill -9` and restarts, weights and stops from a node other than the
//! learner's).
//!
//! The Python side lives in a virtual environment: `HIU_PYTHON` names its interpreter, else
//! `<workspace>/.venv/bin/python`, which `bash .ci/setup-python` creates.

use std::process::Command;

use common::{python, temp_dir, workspace_root};
use hiu_shared::nn::Rows;
use hiu_shared::policy::{Composition, PolicyBuffers, PolicyNet, LOG_STD_MAX, LOG_STD_MIN};
use hiu_shared::Rng;

// Not every helper of the shared test module serves these tests.
#[allow(dead_code)]
mod common;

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
    // actor's exploration noise and its envs side by side, its slot, the action-box check, and
    // the ctypes headers against docs/multiprocess.md (actor/python/tests): all 18 of them, so
    // that a test pytest no longer collects fails.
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
    assert!(text.contains("18 passed"), "{text}");
}
