//! `bench transport`: transitions per second and MB/s from 1, 2 and 4 actor processes to one
//! learner process over the run's iceoryx2 services, for batch sizes 1 to 1024, and one-way
//! latency at batch size 1; next to an in-process crossbeam channel and a plain memcpy of the
//! same bytes, measured in the same run.
//!
//! Publishers are child processes of this binary (`hiu-bench transport-publisher ...`). They
//! write each record in place in the loaned sample, as actors do; the receiver copies every
//! batch into a replay-sized ring, as the learner's insert does, and the memcpy row does
//! exactly that copy from a plain buffer.

use std::process::{Child, Command};
use std::time::{Duration, Instant};

use hiu_shared::wire::{
    actor_node_name, PolicyWeightsHeader, TransitionBatchHeader, Transport, LEARNER_NODE,
    WIRE_FORMAT,
};

/// Floats per transition: a Reacher record (obs 8, action 3, 3 tasks).
const RECORD: usize = 8 + 3 + 3 + 3 + 8 + 1;
const BATCHES: [usize; 4] = [1, 16, 256, 1024];
const ACTORS: [usize; 3] = [1, 2, 4];
const MEASURE: Duration = Duration::from_millis(1500);
/// The receiver's ring: larger than the caches, as a replay buffer is.
const RING_FLOATS: usize = 16 << 20;

fn now_ns() -> u64 {
    let mut t = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes the struct it is given; CLOCK_MONOTONIC is shared by all
    // processes of the machine, so timestamps compare across them.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut t) };
    t.tv_sec as u64 * 1_000_000_000 + t.tv_nsec as u64
}

struct Ring {
    data: Vec<f32>,
    at: usize,
}

impl Ring {
    fn new() -> Self {
        Ring {
            data: vec![0.0; RING_FLOATS],
            at: 0,
        }
    }

    fn push(&mut self, x: &[f32]) {
        if self.at + x.len() > self.data.len() {
            self.at = 0;
        }
        self.data[self.at..self.at + x.len()].copy_from_slice(x);
        // Keep the copy: nothing reads the ring.
        std::hint::black_box(&self.data[self.at..self.at + x.len()]);
        self.at += x.len();
    }
}

/// The child side: `transport-publisher PREFIX BATCH ID PACE_US` (PACE_US 0: as fast as possible).
pub fn publisher(args: &[String]) {
    let [prefix, batch, id, pace] = args else {
        eprintln!("usage: hiu-bench transport-publisher PREFIX BATCH ID PACE_US");
        std::process::exit(2);
    };
    let batch: usize = batch.parse().expect("batch");
    let id: u32 = id.parse().expect("id");
    let pace = Duration::from_micros(pace.parse().expect("pace"));
    let transport = Transport::with_prefix(prefix).expect("prefix");
    let node = transport
        .node(&actor_node_name(id, std::process::id()))
        .expect("node");
    let ports = transport.actor_ports(&node, batch * RECORD).expect("ports");
    // Handshake, as actors do: stream after the first weights.
    while ports.weights.receive().expect("weights").is_none() {
        std::thread::sleep(Duration::from_millis(1));
    }
    let mut sequence = 0u64;
    while ports
        .status
        .receive()
        .expect("status")
        .is_none_or(|s| s.user_header().stopping == 0)
    {
        let Ok(sample) = ports.transitions.loan_slice_uninit(batch * RECORD) else {
            continue;
        };
        // Each value written once, in place (an actor writes its records the same way).
        let mut sample = sample.write_from_fn(|i| i as f32);
        *sample.user_header_mut() = TransitionBatchHeader {
            format: WIRE_FORMAT,
            actor_id: id,
            count: batch as u32,
            record_len: RECORD as u32,
            sequence,
            // The send time, for the latency measurement.
            policy_version: now_ns(),
            ..TransitionBatchHeader::default()
        };
        if sample.send().is_err() {
            break;
        }
        sequence += 1;
        if !pace.is_zero() {
            let until = Instant::now() + pace;
            while Instant::now() < until {
                std::hint::spin_loop();
            }
        }
    }
}

/// One measurement: transitions per second and the one-way latencies seen (ns).
fn over_iceoryx2(actors: usize, batch: usize, pace_us: u64) -> (f64, Vec<u64>) {
    let prefix = format!("hiubench_{}_{actors}_{batch}_", std::process::id());
    let transport = Transport::with_prefix(&prefix).expect("prefix");
    let node = transport.node(LEARNER_NODE).expect("node");
    let ports = transport.learner_ports(&node, 1, None).expect("ports");
    let exe = std::env::current_exe().expect("exe");
    let mut children: Vec<Child> = (0..actors)
        .map(|id| {
            Command::new(&exe)
                .args(["transport-publisher", &prefix])
                .args([batch.to_string(), id.to_string(), pace_us.to_string()])
                .spawn()
                .expect("publisher starts")
        })
        .collect();
    let publish_weights = || {
        use iceoryx2::port::update_connections::UpdateConnections;
        let _ = ports.weights.update_connections();
        let mut w = ports.weights.loan_slice_uninit(1).expect("loan");
        *w.user_header_mut() = PolicyWeightsHeader {
            version: 1,
            grad_steps: 0,
            param_count: 1,
        };
        w.write_from_slice(&[0.0]).send().expect("send");
    };
    let mut ring = Ring::new();
    let mut latencies = Vec::new();
    // Warm up until every publisher streams, then measure.
    let mut seen = vec![false; actors];
    let warm = Instant::now();
    while seen.iter().any(|s| !s) && warm.elapsed() < Duration::from_secs(20) {
        publish_weights();
        while let Ok(Some(s)) = ports.transitions.receive() {
            seen[s.user_header().actor_id as usize] = true;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let start = Instant::now();
    let mut transitions = 0usize;
    while start.elapsed() < MEASURE {
        match ports.transitions.receive() {
            Ok(Some(sample)) => {
                let received = now_ns();
                ring.push(sample.payload());
                transitions += sample.user_header().count as usize;
                latencies.push(received.saturating_sub(sample.user_header().policy_version));
            }
            // Paced (latency): spin. Otherwise give the core to the publishers, as the learner
            // does when it has nothing to take: on few cores a spinning receiver starves them.
            _ if pace_us == 0 => std::thread::yield_now(),
            _ => {}
        }
    }
    let rate = transitions as f64 / start.elapsed().as_secs_f64();
    // Stop the publishers and drain until they are gone.
    if let Ok(mut s) = ports.status.loan_slice_uninit(0) {
        s.user_header_mut().stopping = 1;
        let _ = s.write_from_slice(&[]).send();
    }
    for child in &mut children {
        while child.try_wait().ok().flatten().is_none() {
            while let Ok(Some(_)) = ports.transitions.receive() {}
            std::thread::sleep(Duration::from_millis(1));
        }
    }
    drop(ports);
    drop(node);
    transport.remove_dead_nodes();
    transport.remove_files();
    (rate, latencies)
}

/// The same batches through an in-process crossbeam channel (one producer thread), buffers
/// recycled through a second channel so that nothing is allocated while measuring.
fn over_crossbeam(batch: usize) -> f64 {
    let (full_tx, full_rx) = crossbeam_channel::bounded::<Vec<f32>>(64);
    let (empty_tx, empty_rx) = crossbeam_channel::bounded::<Vec<f32>>(64);
    for _ in 0..64 {
        empty_tx.send(vec![0.0; batch * RECORD]).unwrap();
    }
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let producer = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                let Ok(mut buf) = empty_rx.recv_timeout(Duration::from_millis(10)) else {
                    continue;
                };
                for (i, x) in buf.iter_mut().enumerate() {
                    *x = i as f32;
                }
                if full_tx.send(buf).is_err() {
                    break;
                }
            }
        })
    };
    let mut ring = Ring::new();
    let start = Instant::now();
    let mut transitions = 0usize;
    while start.elapsed() < MEASURE {
        if let Ok(buf) = full_rx.recv_timeout(Duration::from_millis(10)) {
            ring.push(&buf);
            transitions += batch;
            let _ = empty_tx.send(buf);
        }
    }
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    drop(full_rx);
    producer.join().unwrap();
    transitions as f64 / start.elapsed().as_secs_f64()
}

/// The receiver's copy alone: batches from a plain buffer into the ring.
fn memcpy_rate(batch: usize) -> f64 {
    let source = vec![1.0f32; batch * RECORD];
    let mut ring = Ring::new();
    let start = Instant::now();
    let mut transitions = 0usize;
    while start.elapsed() < MEASURE {
        for _ in 0..64 {
            ring.push(std::hint::black_box(&source));
        }
        transitions += 64 * batch;
    }
    transitions as f64 / start.elapsed().as_secs_f64()
}

fn mb_per_s(transitions_per_s: f64) -> f64 {
    transitions_per_s * (RECORD * 4) as f64 / 1e6
}

/// All batch sizes, or only those in `only`.
pub fn run(only: &[usize]) {
    println!(
        "transport: {RECORD} floats ({} bytes) per transition, {} s per cell, receiver copies into a {} MB ring",
        RECORD * 4,
        MEASURE.as_secs_f64(),
        (RING_FLOATS * 4) >> 20
    );
    println!(
        "{:>6} {:>7} {:>14} {:>10} {:>14} {:>14} {:>9} {:>9}",
        "batch",
        "actors",
        "transitions/s",
        "MB/s",
        "crossbeam MB/s",
        "memcpy MB/s",
        "/memcpy",
        "/xbeam"
    );
    for batch in BATCHES
        .into_iter()
        .filter(|b| only.is_empty() || only.contains(b))
    {
        let memcpy = memcpy_rate(batch);
        let crossbeam = over_crossbeam(batch);
        for actors in ACTORS {
            let (rate, _) = over_iceoryx2(actors, batch, 0);
            println!(
                "{batch:>6} {actors:>7} {rate:>14.0} {:>10.1} {:>14.1} {:>14.1} {:>9.3} {:>9.3}",
                mb_per_s(rate),
                mb_per_s(crossbeam),
                mb_per_s(memcpy),
                rate / memcpy,
                rate / crossbeam
            );
        }
    }
    // Latency: one actor, batch 1, one sample every 100 us while the receiver spins.
    let (_, mut lat) = over_iceoryx2(1, 1, 100);
    lat.sort_unstable();
    if lat.is_empty() {
        println!("latency: no samples");
    } else {
        let q = |p: f64| lat[((lat.len() - 1) as f64 * p) as usize] as f64 / 1e3;
        println!(
            "one-way latency, batch 1, 1 actor ({} samples): median {:.1} us, p90 {:.1} us, p99 {:.1} us",
            lat.len(),
            q(0.5),
            q(0.9),
            q(0.99)
        );
    }
}
