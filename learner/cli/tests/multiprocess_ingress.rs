//! What a foreign publisher sends the learner over iceoryx2: malformed batches, values beyond
//! the env's bounds and spoofed sequences are rejected and counted while training goes on, and
//! finite values that make the losses non-finite roll the run back to its newest checkpoint
//! (quarantining the publisher) or, without one, stop it.

// Not every helper of the shared test modules serves these tests.
#[allow(dead_code)]
mod common;

use common::{actor_runs, nav2d_runs, run_tables, waiting};

use std::time::{Duration, Instant};

use actor_runs::{assert_clean_and_remove, finish, finish_failing, transport_of, MACHINE};
use common::{hiu, temp_dir};
use hiu_shared::wire::{
    env_id_bytes, ActorPorts, TransitionBatchHeader, Transport, TRANSITION_QUEUE, WIRE_FORMAT,
};
use iceoryx2::prelude::*;
use nav2d_runs::{
    actors, contiguous_rows, nav2d_config_with, number_after, progress, signal, start_training,
    start_training_with, wait_for_log_line, wait_for_path,
};
use run_tables::{num, wait_for_env_steps, wait_for_live_actors};
use waiting::wait_until;

/// A foreign publisher's handshake: its ports (for batches of up to `max_floats` values) once
/// the learner's first weights arrived.
fn foreign_ports(
    transport: &Transport,
    node: &Node<ipc::Service>,
    max_floats: usize,
) -> ActorPorts {
    let ports = transport.actor_ports(node, max_floats).unwrap();
    let start = Instant::now();
    while ports.weights.receive().unwrap().is_none() {
        assert!(start.elapsed() < Duration::from_secs(10), "no weights");
        std::thread::sleep(Duration::from_millis(5));
    }
    ports
}

/// A well-formed Navigation2D record: obs | action | reward (3) | done (3) | next_obs | truncated.
const NAV2D_RECORD: [f32; 13] = [
    0.1, 0.2, 0.3, -0.3, -1.0, -1.0, -1.0, 0.0, 0.0, 0.0, 0.1, 0.2, 0.0,
];

/// Sends `count` copies of `record` with `header` (count and record length filled in).
fn send_batch(ports: &ActorPorts, header: TransitionBatchHeader, record: &[f32], count: usize) {
    let mut sample = ports.transitions.loan_slice(count * record.len()).unwrap();
    for (x, v) in sample.payload_mut().iter_mut().zip(record.iter().cycle()) {
        *x = *v;
    }
    *sample.user_header_mut() = TransitionBatchHeader {
        count: count as u32,
        record_len: record.len() as u32,
        ..header
    };
    sample.send().unwrap();
}

/// Waits until the learner acknowledges `next_sequence` for `ports`' publisher (a dropped
/// publisher discards what the learner has not taken yet).
fn wait_for_ack(ports: &ActorPorts, next_sequence: u64) {
    let publisher = ports.transitions.id().value();
    let start = Instant::now();
    loop {
        let acked = ports.status.receive().unwrap().is_some_and(|s| {
            s.payload()
                .iter()
                .any(|a| a.is_for(publisher) && a.next_sequence >= next_sequence)
        });
        if acked {
            return;
        }
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "never acknowledged"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// The header of a batch of one Navigation2D record from actor `actor_id` (incarnation `pid`).
fn nav2d_header(actor_id: u32, pid: u32, sequence: u64) -> TransitionBatchHeader {
    TransitionBatchHeader {
        format: WIRE_FORMAT,
        actor_id,
        incarnation: pid,
        obs_dim: 2,
        action_dim: 2,
        n_tasks: 3,
        record_len: 13,
        count: 1,
        policy_version: 1,
        sequence,
        env_id: env_id_bytes("navigation2d"),
    }
}

/// As a foreign publisher that follows the handshake, then misbehaves: a batch of another wire
/// format, one with a NaN reward, one whose payload is a record short, and a good one; lingers
/// until the learner has taken all four.
fn send_malformed_batches(transport: &Transport) {
    let node = transport.node("hiu-actor-99-1").unwrap();
    let ports = foreign_ports(transport, &node, 4 * 13);
    let good = TransitionBatchHeader {
        count: 4,
        ..nav2d_header(99, 1, 0)
    };
    let send = |header: TransitionBatchHeader, floats: usize, nan_at: Option<usize>| {
        let mut sample = ports.transitions.loan_slice(floats).unwrap();
        for (i, x) in sample.payload_mut().iter_mut().enumerate() {
            *x = if Some(i) == nan_at {
                f32::NAN
            } else {
                NAV2D_RECORD[i % 13]
            };
        }
        *sample.user_header_mut() = header;
        sample.send().unwrap();
    };
    send(TransitionBatchHeader { format: 7, ..good }, 52, None);
    send(
        TransitionBatchHeader {
            sequence: 1,
            ..good
        },
        52,
        Some(13 + 4),
    );
    send(
        TransitionBatchHeader {
            sequence: 2,
            ..good
        },
        39,
        None,
    );
    send(
        TransitionBatchHeader {
            sequence: 3,
            ..good
        },
        52,
        None,
    );
    // Linger until the learner has taken all four (docs/multiprocess.md, section 7: a dropped
    // publisher discards).
    let start = Instant::now();
    loop {
        let acked = ports.status.receive().unwrap().is_some_and(|s| {
            s.payload()
                .iter()
                .any(|a| a.actor_id == 99 && a.next_sequence == 4)
        });
        if acked {
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "never acknowledged"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn malformed_batches_are_rejected_and_counted_while_training_goes_on() {
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let run = temp_dir("malformed");
    let transport = transport_of(&run);
    // Budgets here leave a fast machine seconds for the test's own steps before the run ends.
    let child = start_training(&run, &["--actors", "1", "--steps", "10000"]);
    wait_for_env_steps(&run, 200.0, Duration::from_secs(120));
    send_malformed_batches(&transport);
    finish(child, Duration::from_secs(300));
    let rows = progress(&run);
    let last = rows.last().unwrap();
    assert_eq!(num(last, "env_steps"), 10000.0, "training went on");
    assert_eq!(num(last, "batches_rejected"), 3.0);
    assert_eq!(num(last, "transitions_rejected"), 12.0);
    let a = actors(&run);
    let foreign = a.iter().find(|r| r["actor_id"] == "99").unwrap();
    assert_eq!(num(foreign, "batches_received"), 1.0);
    assert_eq!(num(foreign, "batches_rejected"), 3.0);
    assert_eq!(num(foreign, "batches_missing"), 0.0);
    let log = std::fs::read_to_string(run.join("train.log")).unwrap();
    for expected in [
        format!("rejected batch 0 of actor 99 (pid 1): wire format 7, expected {WIRE_FORMAT}"),
        "rejected batch 1 of actor 99 (pid 1): record 1: reward[0] is NaN or infinite".to_string(),
        "rejected batch 2 of actor 99 (pid 1): header says 4 records of 13 values, the payload has 39 values".to_string(),
    ] {
        assert!(log.contains(&expected), "missing {expected:?} in\n{log}");
    }
    assert_clean_and_remove(&transport, &run);
}

#[test]
fn extreme_values_and_spoofed_sequences_are_rejected_and_lock_no_actor_out() {
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let run = temp_dir("spoof");
    let transport = transport_of(&run);
    let child = start_training(&run, &["--actors", "1", "--steps", "10000"]);
    wait_for_env_steps(&run, 300.0, Duration::from_secs(120));
    let victim: u32 = wait_for_live_actors(&run, 1, Duration::from_secs(60))[0]["pid"]
        .parse()
        .unwrap();
    {
        // Another process claiming actor 0's id and pid.
        let node = transport.node("spoofer").unwrap();
        let ports = foreign_ports(&transport, &node, 16 * 13);
        let h = |sequence| nav2d_header(0, victim, sequence);
        let with = |i: usize, v: f32| {
            let mut r = NAV2D_RECORD;
            r[i] = v;
            r
        };
        send_batch(&ports, h(u64::MAX - 1), &NAV2D_RECORD, 4);
        // Inside the wire's old 1e6 bounds, far beyond Navigation2D's own (obs 10, reward 100).
        send_batch(&ports, h(0), &with(4, -9.9e5), 4);
        send_batch(&ports, h(1), &with(0, 9.9e5), 4);
        send_batch(&ports, h(2), &with(2, 5.0), 4);
        send_batch(&ports, h(3), &with(3, -1.5), 4);
        // In order after four rejections: nothing missing.
        send_batch(&ports, h(4), &NAV2D_RECORD, 4);
        // Ten skipped: missing, within what a queue could lose.
        send_batch(&ports, h(15), &NAV2D_RECORD, 4);
        wait_for_ack(&ports, 16);
        // A record one value longer than the run's: the message names the record length.
        let odd = foreign_ports(&transport, &node, 16 * 13);
        let mut long = NAV2D_RECORD.to_vec();
        long.push(0.0);
        send_batch(&odd, h(0), &long, 1);
        let start = Instant::now();
        while !std::fs::read_to_string(run.join("train.log"))
            .unwrap()
            .contains("record length 14")
        {
            assert!(
                start.elapsed() < Duration::from_secs(20),
                "no mismatch line"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }
    finish(child, Duration::from_secs(180));

    let last = progress(&run).pop().unwrap();
    assert_eq!(num(&last, "env_steps"), 10000.0, "the real actor went on");
    assert_eq!(num(&last, "batches_rejected"), 6.0);
    assert_eq!(num(&last, "batches_missing"), 10.0);
    let a = actors(&run);
    let claiming: Vec<_> = a
        .iter()
        .filter(|r| r["pid"] == victim.to_string())
        .collect();
    assert_eq!(claiming.len(), 3, "three publishers, three streams: {a:?}");
    let real = claiming
        .iter()
        .find(|r| num(r, "batches_rejected") == 0.0)
        .expect("the real actor's stream");
    assert_eq!(num(real, "batches_missing"), 0.0);
    assert!(num(real, "batches_received") >= 2500.0 / 32.0);
    let spoof = claiming
        .iter()
        .find(|r| num(r, "batches_rejected") == 5.0)
        .expect("the spoofer's stream");
    assert_eq!(num(spoof, "batches_received"), 2.0);
    assert_eq!(num(spoof, "batches_missing"), 10.0);
    let log = std::fs::read_to_string(run.join("train.log")).unwrap();
    let max = u64::MAX - 1;
    for expected in [
        format!(
            "rejected batch {max} of actor 0 (pid {victim}): sequence {max}, expected 0: a jump \
             past the {TRANSITION_QUEUE} batches a publisher queues"
        ),
        format!("rejected batch 0 of actor 0 (pid {victim}): record 0: reward[0] = -9.9e5, beyond the bound 1e2"),
        format!("rejected batch 1 of actor 0 (pid {victim}): record 0: obs[0] = 9.9e5, beyond the bound 1e1"),
        format!("rejected batch 2 of actor 0 (pid {victim}): record 0: action[0] = 5e0, beyond the bound 1.0001e0"),
        format!("rejected batch 3 of actor 0 (pid {victim}): record 0: action[1] = -1.5e0, beyond the bound 1.0001e0"),
        "differs from the run's navigation2d (obs 2, actions 2, tasks 3) in record length 14 (the run's 13)".to_string(),
    ] {
        assert!(log.contains(&expected), "missing {expected:?} in\n{log}");
    }
    assert_clean_and_remove(&transport, &run);
}

/// Sends one batch of 16 records whose rewards are 3e38 (finite, and admitted by a config that
/// allows them): the Q loss overflows. One: the rollback restores a replay without it, where a
/// second batch drained after the rollback would poison the run again. Waits until the learner
/// has taken it; returns the poisoner's node and ports, which stay live until dropped.
fn poison(transport: &Transport) -> (ActorPorts, Node<ipc::Service>) {
    let node = transport.node("poisoner").unwrap();
    let ports = foreign_ports(transport, &node, 16 * 13);
    let mut record = NAV2D_RECORD;
    record[4..7].fill(3e38);
    send_batch(&ports, nav2d_header(77, 1, 0), &record, 16);
    wait_for_ack(&ports, 1);
    (ports, node)
}

/// The ingress bounds of a config that admits any finite observation and reward.
const ADMIT_ANYTHING_FINITE: &str = "[ingress]\nmax_abs_obs = 3.4e38\nmax_abs_reward = 3.4e38";

/// After the first checkpoint (iteration 10): rolled back, and the run goes on. The budget is
/// one no machine finishes before the poison arrives (a fast one ran past a 2500-step budget
/// first); the test stops the run itself once it has gone on past the rollback.
fn assert_a_poisoned_run_rolls_back_and_goes_on() {
    let run = temp_dir("poison");
    let transport = transport_of(&run);
    let config = nav2d_config_with(&run, ADMIT_ANYTHING_FINITE);
    let child = start_training_with(&config, &run, &["--actors", "1", "--steps", "1000000"]);
    wait_for_path(
        &run.join("checkpoints/iter-000010"),
        Duration::from_secs(120),
    );
    let (ports, node) = poison(&transport);
    let line = wait_for_log_line(&run, "rollback 1 to checkpoint", Duration::from_secs(60));
    assert!(line.contains("network"), "{line}");
    // The poisoner's stream stands out in what came since the checkpoint: quarantined, its
    // next batch rejected and counted, the real actor's not.
    let quarantined = wait_for_log_line(&run, "quarantined actor", Duration::from_secs(5));
    assert!(
        quarantined.contains("quarantined actor 77 (pid 1, publisher")
            && quarantined.contains("its rewards since the checkpoint reached |3e38|"),
        "{quarantined}"
    );
    let mut record = NAV2D_RECORD;
    record[4..7].fill(3e38);
    send_batch(&ports, nav2d_header(77, 1, 1), &record, 16);
    let rejected =
        "rejected batch 1 of actor 77 (pid 1): its stream is quarantined since a rollback";
    wait_for_log_line(&run, rejected, Duration::from_secs(20));
    drop((ports, node));
    // The iteration it failed in, redone and passed: 3 rows beyond it.
    let failed_in = number_after(&line, "iteration ") as usize;
    wait_until(
        Duration::from_secs(60),
        || (progress(&run).len() >= failed_in + 3).then_some(()),
        || format!("the run did not go on after {line}"),
    );
    signal(&child.id().to_string(), "-TERM");
    finish(child, Duration::from_secs(60));
    for row in contiguous_rows(&run) {
        assert!(num(&row, "return_compound").is_finite(), "{row:?}");
    }
    let log = std::fs::read_to_string(run.join("train.log")).unwrap();
    assert!(
        log.contains("1 rollback(s) after non-finite values"),
        "{log}"
    );
    let summary = |actor: &str| {
        let start = format!("actor {actor} (pid ");
        log.lines()
            .find(|l| l.starts_with(&start))
            .unwrap_or_else(|| panic!("{log}"))
            .to_string()
    };
    let poisoner = summary("77");
    assert!(
        poisoner.contains(", quarantined): 1 batches received, 1 rejected"),
        "{poisoner}"
    );
    let actor = summary("0");
    assert!(
        actor.contains(" 0 rejected, 0 missing") && !actor.contains("quarantined"),
        "{actor}"
    );
    assert_clean_and_remove(&transport, &run);
}

/// Before any checkpoint (none until the run's end): the run stops with an error, and saves
/// nothing poisoned.
fn assert_a_poisoned_run_without_a_checkpoint_stops() {
    let run = temp_dir("poison-early");
    let transport = transport_of(&run);
    let config = nav2d_config_with(&run, ADMIT_ANYTHING_FINITE);
    let text = std::fs::read_to_string(&config).unwrap();
    let without = text.replace("every_iterations = 10 ", "every_iterations = 0 ");
    assert_ne!(
        without, text,
        "configs/nav2d.toml checkpoints every 10 iterations"
    );
    std::fs::write(&config, without).unwrap();
    let child = start_training_with(&config, &run, &["--actors", "1", "--steps", "1000000"]);
    wait_for_env_steps(&run, 300.0, Duration::from_secs(120));
    // The learner fails within moments of taking the batch: the poisoner is kept live until
    // the run has ended (so the learner always finds it there, on any machine's timing).
    let poisoner = poison(&transport);
    let stderr = finish_failing(child, Duration::from_secs(60));
    assert!(
        stderr.contains("network")
            && stderr.contains("no checkpoint to roll back to: stopping the run"),
        "{stderr}"
    );
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(
        !run.join("checkpoints").exists()
            || std::fs::read_dir(run.join("checkpoints")).unwrap().count() == 0
    );
    // What a live foreign node holds stays, said so; `hiu clean` removes it once it has gone.
    wait_for_log_line(&run, "left the run's shared memory", Duration::from_secs(1));
    drop(poisoner);
    let out = hiu(&["clean"]);
    assert!(out.status.success());
    assert_clean_and_remove(&transport, &run);
}

#[test]
fn non_finite_losses_roll_back_to_the_newest_checkpoint_or_stop_the_run() {
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    assert_a_poisoned_run_rolls_back_and_goes_on();
    assert_a_poisoned_run_without_a_checkpoint_stops();
}
