//! Foreign processes on a run's shared memory: an observer reads the tap and neither a stuck nor
//! a killed one stalls the run, a racer that knows only the run folder never finds the
//! learner's services, a squatted service refuses the start, `hiu clean` removes what a killed
//! process left, and an actor heeds weights and a stop only from the learner's node.

// Not every helper of the shared test modules serves these tests.
#[allow(dead_code)]
mod common;

use common::{actor_runs, nav2d_runs, run_tables, squatted};

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use actor_runs::{assert_clean_and_remove, finish, finish_failing, transport_of, MACHINE};
use common::{hiu, temp_dir, workspace_root};
use hiu_shared::wire::{TransitionBatchHeader, Transport};
use iceoryx2::prelude::*;
use nav2d_runs::{nav2d_config_with, progress, start_training, start_training_with};
use run_tables::{num, wait_for_env_steps};

/// Not a test: the body of a foreign process that other tests start from this test binary
/// (with `HIU_FOREIGN_RUN` set), so that they can `kill -9` it. It creates a node and, with
/// `HIU_FOREIGN_SUBSCRIBE`, subscribes to the run's tap and weights; then it says "ready" and
/// never reads.
#[test]
fn foreign_observer_process() {
    let Ok(run) = std::env::var("HIU_FOREIGN_RUN") else {
        return;
    };
    let transport = Transport::create_for_run(Path::new(&run)).unwrap();
    let node = transport.node("hiu-observer").unwrap();
    let ports = std::env::var("HIU_FOREIGN_SUBSCRIBE").is_ok().then(|| {
        (
            transport.tap_subscriber(&node).unwrap(),
            transport.actor_ports(&node, 1).unwrap(),
        )
    });
    println!("ready");
    std::thread::sleep(Duration::from_secs(600));
    drop(ports);
}

/// Starts `foreign_observer_process` on `run` and waits until it is ready.
fn start_observer(run: &Path, subscribe: bool) -> Child {
    let mut command = Command::new(std::env::current_exe().unwrap());
    command
        .args(["foreign_observer_process", "--exact", "--nocapture"])
        .env("HIU_FOREIGN_RUN", run)
        .stdout(Stdio::piped());
    if subscribe {
        command.env("HIU_FOREIGN_SUBSCRIBE", "1");
    }
    let mut observer = command.spawn().unwrap();
    let mut out = std::io::BufReader::new(observer.stdout.take().unwrap());
    let mut line = String::new();
    while !line.contains("ready") {
        line.clear();
        let read = std::io::BufRead::read_line(&mut out, &mut line).unwrap();
        assert!(read > 0, "the observer process ended");
    }
    observer
}

#[test]
fn an_observer_reads_the_tap_and_neither_a_stuck_nor_a_killed_one_stalls_the_run() {
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let run = temp_dir("observer");
    let transport = transport_of(&run);
    let config = nav2d_config_with(&run, "[ingress]\ntap = true");
    let child = start_training_with(&config, &run, &["--actors", "2", "--steps", "10000"]);
    wait_for_env_steps(&run, 300.0, Duration::from_secs(120));
    let node = transport.node("hiu-watcher").unwrap();
    // The learner is the only subscriber of the transitions: an observer is refused.
    let transitions = node
        .service_builder(&ServiceName::new("hiu/transitions").unwrap())
        .publish_subscribe::<[f32]>()
        .user_header::<TransitionBatchHeader>()
        .open()
        .unwrap();
    let refused = transitions.subscriber_builder().create().unwrap_err();
    assert!(
        format!("{refused:?}").contains("ExceedsMaxSupportedSubscribers"),
        "{refused:?}"
    );
    // The tap shows admitted batches; this observer reads one, then never again.
    let tap = transport.tap_subscriber(&node).unwrap();
    let start = Instant::now();
    let sample = loop {
        if let Some(sample) = tap.receive().unwrap() {
            break sample;
        }
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "nothing on the tap"
        );
        std::thread::sleep(Duration::from_millis(1));
    };
    let header = *sample.user_header();
    assert_eq!(header.record_len, 13);
    assert_eq!(sample.payload().len(), 13 * header.count as usize);
    drop(sample);
    // A second observer, in its own process, holds the tap and the weights and is killed.
    let mut observer = start_observer(&run, true);
    observer.kill().unwrap();
    observer.wait().unwrap();
    wait_for_env_steps(&run, 2000.0, Duration::from_secs(120));
    drop(tap);
    drop(transitions);
    drop(node);
    finish(child, Duration::from_secs(180));

    let last = progress(&run).pop().unwrap();
    assert_eq!(num(&last, "env_steps"), 10000.0);
    assert_eq!(num(&last, "batches_rejected"), 0.0);
    let log = std::fs::read_to_string(run.join("train.log")).unwrap();
    assert!(
        log.lines()
            .any(|l| l.contains("removed stale iceoryx2 resources") && l.contains("hiu-observer")),
        "{log}"
    );
    assert_clean_and_remove(&transport, &run);
}

/// A process that knows only the run folder polls for the transitions service to take the
/// learner's one subscriber slot before the learner subscribes: the services are named with the
/// run's secret key (written mode 0600), so it never finds them and the run finishes.
#[test]
fn a_racer_that_knows_only_the_run_folder_never_finds_the_learners_services() {
    use std::os::unix::fs::PermissionsExt;
    use std::sync::atomic::{AtomicBool, Ordering};
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let run = temp_dir("race");
    std::fs::create_dir_all(&run).unwrap();
    // The prefix that the folder alone named before the key: FNV-1a of its canonical path.
    let canonical = std::fs::canonicalize(&run).unwrap();
    let hash = canonical
        .to_string_lossy()
        .bytes()
        .fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
            (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
        });
    let guess = Transport::with_prefix(&format!("hiu_{hash:016x}_")).unwrap();
    let stop = std::sync::Arc::new(AtomicBool::new(false));
    let racer = {
        let (guess, stop) = (guess.clone(), stop.clone());
        std::thread::spawn(move || {
            let node = guess.node("racer").unwrap();
            let name = ServiceName::new("hiu/transitions").unwrap();
            let mut tries = 0u64;
            while !stop.load(Ordering::Relaxed) {
                tries += 1;
                let service = node
                    .service_builder(&name)
                    .publish_subscribe::<[f32]>()
                    .user_header::<TransitionBatchHeader>()
                    .open();
                if let Ok(service) = service {
                    if service.subscriber_builder().create().is_ok() {
                        return Err(tries);
                    }
                }
                std::thread::sleep(Duration::from_micros(200));
            }
            Ok(tries)
        })
    };
    let child = start_training(&run, &["--actors", "1", "--steps", "2000"]);
    finish(child, Duration::from_secs(120));
    stop.store(true, Ordering::Relaxed);
    let tries = racer
        .join()
        .unwrap()
        .expect("the racer took the learner's slot");
    assert!(tries > 100, "the racer polled only {tries} times");
    let key = run.join(hiu_shared::wire::RUN_KEY_FILE);
    let mode = std::fs::metadata(&key).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o600, "{}", key.display());
    let transport = transport_of(&run);
    assert_ne!(transport.prefix(), guess.prefix());
    guess.remove_files();
    assert_clean_and_remove(&transport, &run);
}

#[test]
fn a_squatted_service_refuses_the_start_and_hiu_clean_removes_a_killed_runs_files() {
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let run = temp_dir("squat");
    let transport = transport_of(&run);
    {
        // A live process that created the run's weights service with room for a second
        // publisher.
        let node = transport.node("squatter").unwrap();
        let _weights = node
            .service_builder(&ServiceName::new("hiu/weights").unwrap())
            .publish_subscribe::<[f32]>()
            .user_header::<hiu_shared::wire::PolicyWeightsHeader>()
            .max_publishers(2)
            .create()
            .unwrap();
        let child = start_training(&run, &["--actors", "1", "--steps", "2000"]);
        let stderr = finish_failing(child, Duration::from_secs(60));
        let line = format!(
            "service hiu/weights of this run (iceoryx2 prefix {}) already exists and live \
             node(s) squatter (pid {}) hold it",
            transport.prefix(),
            std::process::id()
        );
        assert!(stderr.contains(&line), "{stderr}");
        assert_eq!(stderr.lines().count(), 1, "{stderr}");
    }
    // What a killed process leaves: removed by `hiu clean`, which says so.
    let mut observer = start_observer(&run, false);
    observer.kill().unwrap();
    observer.wait().unwrap();
    assert!(transport.has_files());
    let out = hiu(&["clean"]);
    assert!(out.status.success());
    let stdout = String::from_utf8_lossy(&out.stdout);
    let line = stdout
        .lines()
        .find(|l| l.contains(transport.prefix()))
        .unwrap_or_else(|| panic!("{stdout}"));
    assert!(
        line.starts_with("removed ") && line.contains("hiu-observer"),
        "{line}"
    );
    assert_clean_and_remove(&transport, &run);
}

#[test]
fn an_actor_takes_weights_and_a_stop_only_from_the_learners_node() {
    let _turn = MACHINE.lock().unwrap_or_else(|e| e.into_inner());
    let run = temp_dir("fake-learner");
    let transport = transport_of(&run);
    std::fs::copy(
        workspace_root().join("configs/nav2d.toml"),
        run.join("config.toml"),
    )
    .unwrap();
    let mut actor = Command::new(env!("CARGO_BIN_EXE_hiu"));
    actor
        .args(["actor", "--run"])
        .arg(&run)
        .args(["--id", "5", "--seed", "1"]);
    squatted::an_actor_heeds_only_the_learners_node(&run, actor);
    assert_clean_and_remove(&transport, &run);
}
