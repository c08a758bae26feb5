//! A process of the same user that changes the policy weights in shared memory after the
//! learner sent them, racing the actors that read them. An actor copies a weights sample out
//! of shared memory and then checks the copy, so what it checked is what it acts on: a NaN
//! written between a check and a copy cannot reach its actions (an actor that checked first
//! and copied after sent NaN actions here within seconds).

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{python, temp_dir, workspace_root};
use hiu_algo::tasks::build_policy;
use hiu_config::Config;
use hiu_shared::transition::TransitionLayout;
use hiu_shared::wire::{LearnerStatus, PolicyWeightsHeader, Transport, LEARNER_NODE};
use iceoryx2::port::update_connections::UpdateConnections;
use waiting::output_within;

// Not every helper of the shared test modules serves these tests.
#[allow(dead_code)]
mod common;

use common::waiting;

/// How long the stand-in learner keeps sending and flipping.
const RACE: Duration = Duration::from_secs(4);

#[test]
fn weights_changed_in_shared_memory_after_sending_never_reach_a_rust_actors_actions() {
    let run = temp_dir("weights-race-rust");
    let mut actor = Command::new(env!("CARGO_BIN_EXE_hiu"));
    actor.arg("actor");
    // It refuses a copy with a NaN and keeps the weights it has.
    race_the_actor(&run, actor, |n| format!("parameter {} is NaN", n - 1));
}

#[test]
fn weights_changed_in_shared_memory_after_sending_never_reach_a_python_actors_actions() {
    let run = temp_dir("weights-race-python");
    let mut actor = Command::new(python());
    actor.args(["-m", "hiu_actor", "--env", "hiu_actor.envs:Navigation2D"]);
    // It acts at random on a copy with a NaN, until the next weights.
    race_the_actor(&run, actor, |_| "(finite: False)".to_string());
}

/// Runs `actor` (`--run`, `--id` and `--seed` appended) against a stand-in learner whose sent
/// weights change under it for `RACE`: no action it sends is NaN, and its log shows that it
/// caught the race (`refusal` of the parameter count).
fn race_the_actor(run: &Path, mut actor: Command, refusal: impl Fn(usize) -> String) {
    std::fs::create_dir_all(run).unwrap();
    // Navigation2D without random first steps: every batch after the first weights is acted
    // by the policy.
    let base = std::fs::read_to_string(workspace_root().join("configs/nav2d.toml")).unwrap();
    let text = base.replace("random_steps = 1000 ", "random_steps = 0 ");
    assert_ne!(text, base, "configs/nav2d.toml sets random_steps = 1000");
    std::fs::write(run.join("config.toml"), &text).unwrap();
    let config = Config::load(&run.join("config.toml")).unwrap();
    let spec = config.env.spec().unwrap();
    let n = build_policy(&config, &spec).unwrap().0.n_params();
    let layout = TransitionLayout::of(&spec);

    // The stand-in learner: its node and the run's services.
    let transport = Transport::create_for_run(run).unwrap();
    let node = transport.node(LEARNER_NODE).unwrap();
    let ports = transport.learner_ports(&node, n, None).unwrap();
    let log = run.join("actor.log");
    let actor = actor
        .arg("--run")
        .arg(run)
        .args(["--id", "0", "--seed", "1"])
        .stdout(std::fs::File::create(&log).unwrap())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();

    let status = |stopping: u32, version: u64| {
        ports.status.update_connections().unwrap();
        let sample = ports.status.loan_slice_uninit(0).unwrap();
        let mut sample = sample.write_from_slice(&[]);
        *sample.user_header_mut() = LearnerStatus {
            insert_limit: u64::MAX,
            policy_version: version,
            stopping,
            ..Default::default()
        };
        sample.send().unwrap();
    };
    let weights: Vec<f32> = (0..n).map(|i| 0.01 * ((i % 7) as f32 - 3.0)).collect();
    let (mut version, mut acted, mut flips) = (0u64, 0u64, 0u64);
    let start = Instant::now();
    while start.elapsed() < RACE {
        version += 1;
        status(0, version);
        ports.weights.update_connections().unwrap();
        let sample = ports.weights.loan_slice_uninit(n).unwrap();
        let mut sample = sample.write_from_slice(&weights);
        *sample.user_header_mut() = PolicyWeightsHeader {
            version,
            grad_steps: 0,
            param_count: n as u64,
        };
        // The last weight: one of the output layer's, which no ReLU between it and the action
        // could mask.
        let shared = sample.payload_mut()[n - 1..].as_mut_ptr();
        sample.send().unwrap();
        // The race: that weight of the sent sample flips between NaN and its value while the
        // actor may be reading it (the sample stays in the pool until the next loan).
        let until = Instant::now() + Duration::from_millis(2);
        while Instant::now() < until {
            let value = if flips % 2 == 0 {
                f32::NAN
            } else {
                weights[n - 1]
            };
            // SAFETY: the payload of a sample this process loaned; its memory stays mapped.
            unsafe { shared.write_volatile(value) };
            flips += 1;
        }
        // SAFETY: as above; the sample is left as sent.
        unsafe { shared.write_volatile(weights[n - 1]) };
        while let Some(batch) = ports.transitions.receive().unwrap() {
            let header = *batch.user_header();
            for record in batch.payload().chunks_exact(layout.record_len()) {
                let action = &record[layout.action()];
                assert!(
                    action.iter().all(|a| a.is_finite()),
                    "an action of policy version {} is not finite: {action:?}",
                    header.policy_version
                );
                acted += (header.policy_version > 0) as u64;
            }
        }
    }
    status(1, version);
    let out = output_within(actor, Duration::from_secs(30), "the actor, sent a stop,");
    let text = std::fs::read_to_string(&log).unwrap();
    assert!(out.status.success(), "{text}");
    assert!(acted > 100, "{acted} actions by the policy: {text}");
    // The race was run: some copies caught the NaN, and were refused, not acted on.
    assert!(text.contains(&refusal(n)), "{flips} flips:\n{text}");
    drop(ports);
    drop(node);
    transport.remove_files();
    std::fs::remove_dir_all(run).unwrap();
}
