//! `hiu critic`: the returns that followed stored transitions (episodes followed across
//! interleaved actors and the ring's wrap, cut at time limits), and the table of a real run's
//! checkpoint, with the gate's groups on the Pusher.

// Not every helper of the shared test modules serves these tests.
#[allow(dead_code)]
mod common;

use common::pusher_config;

use std::fs;
use std::path::Path;

use hiu_algo::replay::ReplayBuffer;
use hiu_run::eval::{known_after, StoredEpisodes};
use hiu_shared::transition::TransitionLayout;

use common::{hiu, temp_dir};
use pusher_config::train_small_pusher;

fn returns_to_go(replay: &ReplayBuffer, column: usize, gamma: f64) -> Vec<Option<f64>> {
    StoredEpisodes::of(replay).returns(replay, column, gamma)
}

/// One observation, one action, two tasks.
const LAYOUT: TransitionLayout = TransitionLayout {
    obs_dim: 1,
    action_dim: 1,
    n_tasks: 2,
};

/// (obs, next obs, rewards, done per task, truncated).
type Step = (f32, f32, [f32; 2], [bool; 2], bool);

fn replay(capacity: usize, steps: &[Step]) -> ReplayBuffer {
    let mut replay = ReplayBuffer::new(LAYOUT, capacity);
    let mut record = vec![0.0; LAYOUT.record_len()];
    for &(obs, next, reward, done, truncated) in steps {
        LAYOUT.write(
            &mut record,
            &[obs],
            &[0.0],
            &reward,
            &done,
            &[next],
            truncated,
        );
        replay.insert(replay.validate(&record).unwrap());
    }
    replay
}

/// Episode A (1 -> 2 -> 3 -> 4, task 0 terminates on its last step) and episode B (10 -> 11
/// -> 12, cut by the time limit), interleaved as two actors' batches arrive.
const INTERLEAVED: [Step; 5] = [
    (1.0, 2.0, [1.0, 5.0], [false, false], false),
    (10.0, 11.0, [8.0, 8.0], [false, false], false),
    (2.0, 3.0, [2.0, 5.0], [false, false], false),
    (11.0, 12.0, [8.0, 8.0], [false, false], true),
    (3.0, 4.0, [4.0, 5.0], [true, false], false),
];

#[test]
fn returns_follow_interleaved_episodes_to_their_termination_and_not_past_a_time_limit() {
    let gamma = 0.5;
    assert_eq!(known_after(gamma), 7);
    assert_eq!(known_after(0.99), 459);
    let r = replay(8, &INTERLEAVED);
    // Task 0: A terminates, so its returns are known: 4, 2 + 4/2, 1 + 4/2. B was cut.
    assert_eq!(
        returns_to_go(&r, 0, gamma),
        [Some(3.0), None, Some(4.0), None, Some(4.0)]
    );
    // Task 1 never terminates, and A's last step has no successor in the replay.
    assert_eq!(returns_to_go(&r, 1, gamma), [None; 5]);

    // A ring of 4: A's first step is overwritten by its last (slot 0), which is still the
    // newest, so A's second step (slot 2) still finds it.
    let r = replay(4, &INTERLEAVED);
    assert_eq!(
        returns_to_go(&r, 0, gamma),
        [Some(4.0), None, Some(4.0), None]
    );
}

#[test]
fn a_return_without_termination_is_known_after_enough_steps() {
    // Eight steps of reward 1 and no end: the first two have at least known_after(0.5) = 7
    // steps after them in the replay.
    let steps: Vec<Step> = (0..8)
        .map(|i| {
            let obs = 20.0 + i as f32;
            (obs, obs + 1.0, [1.0, 1.0], [false, false], false)
        })
        .collect();
    let returns = returns_to_go(&replay(16, &steps), 0, 0.5);
    let geometric = |n: i32| (0..n).map(|k| 0.5f64.powi(k)).sum::<f64>();
    assert_eq!(returns[0], Some(geometric(8)));
    assert_eq!(returns[1], Some(geometric(7)));
    assert!(returns[2..].iter().all(Option::is_none), "{returns:?}");
}

/// The table's rows of `task`: (group, count, with a known return).
fn rows<'a>(table: &'a str, task: &str) -> Vec<(&'a str, usize, usize)> {
    table
        .lines()
        .filter(|l| l.starts_with(&format!("| {task} |")))
        .map(|l| {
            let cells: Vec<&str> = l.split('|').map(str::trim).collect();
            (
                cells[2],
                cells[3].parse().unwrap(),
                cells[7].parse().unwrap(),
            )
        })
        .collect()
}

fn critic(run: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec!["critic", run.to_str().unwrap()];
    args.extend_from_slice(extra);
    hiu(&args)
}

#[test]
fn the_critic_table_of_a_pusher_run_splits_its_replay_by_the_gate() {
    let dir = temp_dir("critic-pusher");
    let run = train_small_pusher(&dir);

    let out = critic(&run, &[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let table = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(table.contains("(600 transitions), gamma 0.99"), "{table}");
    let mut known = Vec::new();
    for task in ["compound", "x", "y"] {
        let rows = rows(&table, task);
        let names: Vec<&str> = rows.iter().map(|r| r.0).collect();
        assert_eq!(names, ["all", "gate open", "gate closed"], "{table}");
        assert_eq!(rows[0].1, 600);
        assert_eq!(rows[1].1 + rows[2].1, 600, "{table}");
        assert_eq!(rows[1].2 + rows[2].2, rows[0].2, "{table}");
        known.push(rows[0].2);
    }
    // Training episodes of 150 steps are too short for 459 steps to follow, so the known
    // returns are those of episodes that terminated, and the Pusher's tasks terminate together.
    assert!(known[0] < 600, "{table}");
    assert_eq!(known, [known[0]; 3], "{table}");

    // A checkpoint that lost its replay file, and a folder that is no checkpoint: one line.
    let replay_file = run.join("checkpoints/iter-000002/replay.safetensors");
    fs::remove_file(&replay_file).unwrap();
    let out = critic(&run, &[]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        stderr.trim(),
        format!(
            "error: cannot read {}: No such file or directory (os error 2)",
            replay_file.display()
        )
    );
    let out = critic(&run, &["--checkpoint", dir.to_str().unwrap()]);
    assert!(!out.status.success());
    assert_eq!(String::from_utf8_lossy(&out.stderr).lines().count(), 1);
    fs::remove_dir_all(&dir).unwrap();
}
