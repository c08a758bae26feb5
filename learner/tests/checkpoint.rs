//! Checkpoints and resuming: a run stopped at any checkpoint and resumed is the run done in
//! one go, number for number; damaged checkpoints are refused by file; a kill while a
//! checkpoint is written costs at most that checkpoint.

mod common;

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use hiu_envs::acting::{Actor, ActorState};
use hiu_envs::pusher::{CaptureAnchor, CaptureCurriculum, CaptureStarts};
use hiu_envs::{build_env, EnvOptions, ENV_NAMES};
use hiu_learner::algo::tasks::build_policy;
use hiu_learner::config::{Config, Precision};
use hiu_learner::run::checkpoint::{CHECKPOINTS_DIR, META_FILE};
use hiu_learner::run::policy_file::POLICY_FILE;
use hiu_learner::run::progress::{BatchCounters, DataCounters};
use hiu_learner::run::session::Session;
use hiu_learner::run::state::{REPLAY_FILE, STATE_FILE};
use hiu_learner::train::{in_process_actor, resume, run_in_process, train, Display};
use hiu_shared::Rng;

use common::{hiu, temp_dir, without_wall_time, workspace_root};

fn config(file: &str) -> Config {
    let mut config = Config::load(&workspace_root().join("configs").join(file)).unwrap();
    // The tests of this file run side by side on the machine's cores.
    config.train.learner_threads = 1;
    // Exact resume is the in-process loop's promise.
    config.actors.count = 0;
    config.checkpoint.every_iterations = 1;
    config.checkpoint.keep_last = 100;
    config
}

/// Six Navigation2D iterations of 100 env steps, a checkpoint after each.
fn nav_config() -> Config {
    let mut config = config("nav2d.toml");
    config.run.seed = 7;
    config.train.iterations = 6;
    config
}

fn checkpoint_dir(run: &Path, name: &str) -> PathBuf {
    run.join(CHECKPOINTS_DIR).join(name)
}

fn progress(run: &Path) -> Vec<String> {
    without_wall_time(&fs::read_to_string(run.join("progress.csv")).unwrap())
}

/// The run's final checkpoint, byte for byte: every parameter, optimiser moment, random state,
/// evaluation, the actor and the replay buffer (checkpoint.toml differs by its wall time); and
/// the policy file.
fn final_state(run: &Path, iterations: usize) -> [Vec<u8>; 3] {
    let dir = checkpoint_dir(run, &format!("iter-{iterations:06}"));
    [
        dir.join(STATE_FILE),
        dir.join(REPLAY_FILE),
        run.join(POLICY_FILE),
    ]
    .map(|f| fs::read(f).unwrap())
}

/// A copy of run `from` as a run stopped right after checkpoint `name` leaves it: the
/// checkpoints after it gone, progress.csv with rows after it still there, no final files.
fn stopped_copy(from: &Path, to: &Path, name: &str) {
    let _ = fs::remove_dir_all(to);
    fs::create_dir_all(to.join(CHECKPOINTS_DIR)).unwrap();
    for file in ["config.toml", "progress.csv", "train.log"] {
        fs::copy(from.join(file), to.join(file)).unwrap();
    }
    let target = checkpoint_dir(to, name);
    fs::create_dir(&target).unwrap();
    for entry in fs::read_dir(checkpoint_dir(from, name)).unwrap() {
        let entry = entry.unwrap();
        fs::copy(entry.path(), target.join(entry.file_name())).unwrap();
    }
}

#[test]
fn a_run_from_before_the_precision_setting_resumes_in_f32() {
    let mut config = nav_config();
    config.train.iterations = 4;
    config.train.precision = Precision::F32;
    let whole = temp_dir("whole-f32");
    train(&config, &whole, Display::Quiet).unwrap();
    let rows = progress(&whole);
    // Its config.toml as an older `hiu` wrote it: neither train.precision nor run.kernel.
    let run = temp_dir("older-version");
    stopped_copy(&whole, &run, "iter-000002");
    let text = fs::read_to_string(run.join("config.toml")).unwrap();
    let old: String = text
        .lines()
        .filter(|l| !l.starts_with("precision =") && !l.starts_with("kernel ="))
        .map(|l| format!("{l}\n"))
        .collect();
    assert!(old.len() < text.len(), "both keys were written: {text}");
    fs::write(run.join("config.toml"), old).unwrap();
    resume(&run, None, Display::Quiet).unwrap();
    assert_eq!(progress(&run), rows);
    let log = fs::read_to_string(run.join("train.log")).unwrap();
    assert!(log.contains("matrix products: f32"), "{log}");
    for dir in [whole, run] {
        fs::remove_dir_all(dir).unwrap();
    }
}

/// `csv` without the columns whose names start with `prefix`.
fn without_columns(csv: &str, prefix: &str) -> String {
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let keep: Vec<bool> = header.iter().map(|c| !c.starts_with(prefix)).collect();
    csv.lines()
        .map(|line| {
            let cells: Vec<&str> = (line.split(',').zip(&keep))
                .filter(|(_, &k)| k)
                .map(|(c, _)| c)
                .collect();
            cells.join(",") + "\n"
        })
        .collect()
}

#[test]
fn a_progress_csv_of_an_older_build_gains_its_new_columns_and_task_names_on_resume() {
    let mut config = nav_config();
    config.train.iterations = 4;
    let whole = temp_dir("whole-columns");
    train(&config, &whole, Display::Quiet).unwrap();
    let run = temp_dir("older-columns");
    stopped_copy(&whole, &run, "iter-000002");
    let csv = fs::read_to_string(run.join("progress.csv")).unwrap();
    // An older build: no captured columns, and tasks labelled by index.
    let older = without_columns(&csv, "captured_");
    assert!(older.len() < csv.len(), "no captured columns: {csv}");
    let (header, rows) = older.split_once('\n').unwrap();
    let legacy = header.replace("_x,", "_task_0,").replace("_y,", "_task_1,");
    assert!(
        legacy.contains("return_task_0,") && legacy.contains("alpha_task_1,"),
        "{legacy}"
    );
    let older = format!("{legacy}\n{rows}");
    fs::write(run.join("progress.csv"), &older).unwrap();
    resume(&run, None, Display::Quiet).unwrap();
    // Navigation2D has no gate, so its captured cells are empty in every row anyway.
    assert_eq!(progress(&run), progress(&whole));
    let log = fs::read_to_string(run.join("train.log")).unwrap();
    assert!(
        log.contains(
            "progress.csv: new columns captured_compound, captured_x, captured_y \
             (empty in the rows before this resume)"
        ),
        "{log}"
    );
    // A header that lost or renamed a column is another run's file.
    stopped_copy(&whole, &run, "iter-000002");
    fs::write(
        run.join("progress.csv"),
        csv.replacen("loss_q", "loss_critic", 1),
    )
    .unwrap();
    let error = resume(&run, None, Display::Quiet).unwrap_err().to_string();
    assert!(
        error.ends_with("progress.csv: the header is not the one this run's config writes"),
        "{error}"
    );
    for dir in [whole, run] {
        fs::remove_dir_all(dir).unwrap();
    }
}

#[test]
fn actor_state_replays_every_env_to_a_bit_identical_continuation() {
    // Short episodes, so that the state is taken mid-episode after several resets.
    let short = EnvOptions {
        max_episode_steps: Some(37),
        ..EnvOptions::default()
    };
    // A Pusher whose starts still change at the third episode, which the replay must start.
    let ramped = EnvOptions {
        capture_starts: CaptureStarts {
            fraction: 1.0,
            reach: 0.3,
            across: 0.2,
            ramp: 4,
            ..CaptureStarts::default()
        },
        ..short
    };
    // And one whose starts move the arm.
    let anchored = EnvOptions {
        capture_starts: CaptureStarts {
            fraction: 1.0,
            anchor: CaptureAnchor::Cylinder,
            ramp: 4,
            ..CaptureStarts::default()
        },
        ..short
    };
    // And one whose starts follow what its ended episodes captured, a state of its own.
    let frontier = EnvOptions {
        capture_starts: CaptureStarts {
            fraction: 1.0,
            anchor: CaptureAnchor::Cylinder,
            curriculum: CaptureCurriculum::Frontier,
            ..CaptureStarts::default()
        },
        ..short
    };
    let envs = ENV_NAMES.iter().map(|&name| (name, short));
    let pushers = [ramped, anchored, frontier].map(|options| ("pusher", options));
    // Each env with independent draws, and with draws correlated over 8 steps, whose stream the
    // restored actor must regenerate from the episode's seed.
    let cases = envs
        .chain(pushers)
        .flat_map(|case| [(case, 0.0), (case, 8.0)]);
    for ((name, options), correlation) in cases {
        let env = || build_env(name, &options).unwrap();
        let spec = env().spec().clone();
        let mut run_config = config("nav2d.toml");
        run_config.network.hidden = 16;
        let (policy, _) = build_policy(&run_config, &spec).unwrap();
        let params: Vec<f32> = policy.init(&mut Rng::new(3));
        let done = spec.compound_index();
        let new_actor =
            |seed| Actor::new(env(), policy.clone(), done, seed).with_correlated_noise(correlation);
        let mut actor = new_actor(11);
        let mut record = vec![0.0f32; actor.layout().record_len()];
        for _ in 0..100 {
            actor.step(&params, &mut record);
        }
        let state = actor.state();
        assert!(state.episodes_finished >= 2, "{name}: {state:?}");
        let curriculum = options == frontier;
        assert_eq!(!state.training_starts.is_empty(), curriculum, "{name}");
        assert!(!state.episode_actions.is_empty(), "{name}: {state:?}");

        // Another actor (another seed, fresh env) put into that state continues identically.
        let mut copy = new_actor(99);
        copy.restore(&state).unwrap();
        assert_eq!(copy.state(), state);
        let mut copy_record = record.clone();
        for step in 0..60 {
            actor.step(&params, &mut record);
            copy.step(&params, &mut copy_record);
            let bits = |r: &[f32]| r.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&record), bits(&copy_record), "{name}, step {step}");
        }

        // A successor process of the slot goes on from what this actor kept (its episodes, the
        // ramp's count, and its learned starts): its first episode starts as an env holding
        // them starts the successor's episode seed; once stepped it takes no more.
        let mut successor = new_actor(99);
        successor
            .continue_training_starts(state.episodes_finished, &state.training_starts)
            .unwrap();
        let kept = successor.state();
        assert_eq!(kept.episodes_finished, state.episodes_finished, "{name}");
        assert_eq!(kept.training_starts, state.training_starts, "{name}");
        let mut holding = env();
        holding
            .restore_training_starts(&state.training_starts)
            .unwrap();
        holding.set_training_episode(state.episodes_finished);
        let mut first = vec![0.0f32; spec.obs_dim];
        holding.reset(kept.episode_seed, &mut first);
        assert_eq!(kept.obs, first, "{name}");
        let mut successor_record = record.clone();
        successor.step(&params, &mut successor_record);
        assert!(successor.continue_training_starts(0, &[]).is_err());

        // A state whose observation the replay does not reach is refused.
        let mut wrong = state.clone();
        wrong.obs[0] += 1e-3;
        let err = new_actor(5).restore(&wrong).unwrap_err();
        assert!(
            err.contains("does not reach the recorded observation"),
            "{err}"
        );
        if options == ramped {
            // So is one whose episode the env would start otherwise.
            let earlier = ActorState {
                episodes_finished: 0,
                ..state.clone()
            };
            let err = new_actor(5).restore(&earlier).unwrap_err();
            assert!(err.contains("does not reach"), "{err}");
        }
    }
}

#[test]
fn resuming_at_any_checkpoint_reproduces_the_uninterrupted_run() {
    let config = nav_config();
    let whole = temp_dir("whole");
    let outcome = train(&config, &whole, Display::Quiet).unwrap();
    let rows = progress(&whole);
    assert_eq!(rows.len(), 1 + 7, "header, row 0, six iterations");
    let end = final_state(&whole, 6);
    // Learning took place: the comparisons below are between runs that moved.
    assert_eq!(outcome.grad_steps, 600 - 64);

    // Stopped right after an iteration's checkpoint, later rows already written.
    for k in [1, 3, 5] {
        let run = temp_dir(&format!("stopped-{k}"));
        stopped_copy(&whole, &run, &format!("iter-{k:06}"));
        let resumed = resume(&run, None, Display::Quiet).unwrap();
        assert_eq!(progress(&run), rows, "resumed after iteration {k}");
        assert_eq!(final_state(&run, 6), end, "resumed after iteration {k}");
        assert_eq!(resumed.evaluations, outcome.evaluations);
        assert_eq!(resumed.grad_steps, outcome.grad_steps);
        let log = fs::read_to_string(run.join("train.log")).unwrap();
        assert!(
            log.contains(&format!(
                "resumed from {}",
                checkpoint_dir(&run, &format!("iter-{k:06}")).display()
            )),
            "{log}"
        );
        fs::remove_dir_all(&run).unwrap();
    }

    // Stopped in the middle of an iteration (as at Ctrl-C), 250 env steps in, and checkpointed
    // there: the checkpoint holds the iteration's loss sums and the actor mid-episode.
    let run = temp_dir("mid-iteration");
    let mut session = Session::create(&config, &run, Display::Quiet).unwrap();
    let mut actor = in_process_actor(&session).unwrap();
    let complete = run_in_process(&mut session, &mut actor, |s| s.env_steps == 250).unwrap();
    assert!(!complete);
    let path = session.checkpoint(&[actor.state()]).unwrap();
    assert_eq!(path, checkpoint_dir(&run, "iter-000002-step-000000050"));
    drop(session);
    resume(&run, None, Display::Quiet).unwrap();
    assert_eq!(progress(&run), rows);
    assert_eq!(final_state(&run, 6), end);

    for dir in [whole, run] {
        fs::remove_dir_all(dir).unwrap();
    }
}

#[test]
fn resuming_a_rapier_run_mid_episode_reproduces_it() {
    // Small runs with 150-step training episodes, so that every checkpoint (each 200 env
    // steps) finds the actor inside an episode that the restore replays on rapier: Reacher,
    // and a Pusher whose frontier curriculum the checkpoint must carry.
    let mut reacher = config("reacher.toml");
    let mut pusher = config("pusher.toml");
    pusher.env.capture_starts = 1.0;
    pusher.env.capture_start_anchor = Some("cylinder".into());
    pusher.env.capture_start_curriculum = Some("frontier".into());
    for config in [&mut reacher, &mut pusher] {
        config.network.hidden = 16;
        config.train.batch_size = 32;
        config.train.iterations = 3;
        config.train.steps_per_iteration = 200;
        config.env.train_episode_length = 150;
        config.eval.episodes = 1;
        config.eval.horizon = 50;
        let name = &config.env.name;
        let whole = temp_dir(&format!("{name}-whole"));
        train(config, &whole, Display::Quiet).unwrap();
        let run = temp_dir(&format!("{name}-stopped"));
        stopped_copy(&whole, &run, "iter-000001");
        let state = fs::read(checkpoint_dir(&run, "iter-000001").join(STATE_FILE)).unwrap();
        let holds_curriculum = state
            .windows(b"actor0_training_starts".len())
            .any(|w| w == b"actor0_training_starts");
        assert_eq!(holds_curriculum, name == "pusher", "{name}");
        let log = fs::read_to_string(whole.join("train.log")).unwrap();
        let summaries = log
            .matches("training starts: frontier curriculum, capture rate")
            .count();
        assert_eq!(summaries, if name == "pusher" { 3 } else { 0 }, "{log}");
        resume(&run, None, Display::Quiet).unwrap();
        assert_eq!(progress(&run), progress(&whole), "{name}");
        assert_eq!(final_state(&run, 3), final_state(&whole, 3), "{name}");
        for dir in [whole, run] {
            fs::remove_dir_all(dir).unwrap();
        }
    }
}

#[test]
fn a_finished_run_resumed_with_more_steps_is_the_longer_run_done_in_one_go() {
    let mut config = nav_config();
    let whole = temp_dir("longer-whole");
    train(&config, &whole, Display::Quiet).unwrap();
    config.train.iterations = 3;
    let run = temp_dir("longer");
    train(&config, &run, Display::Quiet).unwrap();
    let recorded = fs::read_to_string(run.join("config.toml")).unwrap();
    for (steps, why) in [
        (
            250,
            "--steps 250: must be a positive multiple of train.steps_per_iteration (100)",
        ),
        (
            200,
            "--steps 200: the run's newest checkpoint is already 300 env steps in",
        ),
    ] {
        let error = resume(&run, Some(steps), Display::Quiet).unwrap_err();
        assert_eq!(error.to_string(), why);
        assert_eq!(
            fs::read_to_string(run.join("config.toml")).unwrap(),
            recorded
        );
    }
    resume(&run, Some(600), Display::Quiet).unwrap();
    assert_eq!(progress(&run), progress(&whole));
    assert_eq!(final_state(&run, 6), final_state(&whole, 6));
    let lengthened = Config::load(&run.join("config.toml")).unwrap();
    assert_eq!(lengthened.train.iterations, 6);
    let log = fs::read_to_string(run.join("train.log")).unwrap();
    assert!(
        log.contains("the run's length changes from 3 to 6 iterations (300 to 600 env steps)"),
        "{log}"
    );
    for dir in [whole, run] {
        fs::remove_dir_all(dir).unwrap();
    }
}

fn checkpoint_names(run: &Path) -> Vec<String> {
    hiu_learner::run::checkpoint::list(&run.join(CHECKPOINTS_DIR))
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect()
}

#[test]
fn checkpoints_are_written_when_the_config_says_and_the_last_ones_kept() {
    // Gradient steps by iteration end: 36, 136, 236, 336 (learning starts after 64 env steps).
    let mut config = nav_config();
    config.train.iterations = 4;
    config.checkpoint.every_iterations = 0;
    config.checkpoint.every_grad_steps = 150;
    let run = temp_dir("schedule");
    train(&config, &run, Display::Quiet).unwrap();
    // At exactly 150 gradient steps (env step 214, 14 steps into iteration 3), 300 (env step
    // 364), and at the end.
    assert_eq!(
        checkpoint_names(&run),
        [
            "iter-000004",
            "iter-000003-step-000000064",
            "iter-000002-step-000000014"
        ]
    );
    let meta =
        fs::read_to_string(checkpoint_dir(&run, "iter-000003-step-000000064").join(META_FILE))
            .unwrap();
    assert!(meta.contains("grad_steps = 300"), "{meta}");
    // A resume from one of them is the run done in one go.
    let stopped = temp_dir("schedule-mid");
    stopped_copy(&run, &stopped, "iter-000002-step-000000014");
    resume(&stopped, None, Display::Quiet).unwrap();
    assert_eq!(progress(&stopped), progress(&run));
    for dir in [&run, &stopped] {
        fs::remove_dir_all(dir).unwrap();
    }

    config.checkpoint.every_iterations = 1;
    config.checkpoint.every_grad_steps = 0;
    config.checkpoint.keep_last = 2;
    train(&config, &run, Display::Quiet).unwrap();
    assert_eq!(checkpoint_names(&run), ["iter-000004", "iter-000003"]);
    let log = fs::read_to_string(run.join("train.log")).unwrap();
    assert_eq!(log.matches("checkpoint ").count(), 4, "{log}");
    fs::remove_dir_all(&run).unwrap();

    // Without the replay buffer a resume goes on, from an empty one, and says so.
    config.checkpoint.include_replay = false;
    train(&config, &run, Display::Quiet).unwrap();
    assert!(!checkpoint_dir(&run, "iter-000004")
        .join(REPLAY_FILE)
        .exists());
    let stopped = temp_dir("schedule-stopped");
    stopped_copy(&run, &stopped, "iter-000003");
    let outcome = resume(&stopped, None, Display::Quiet).unwrap();
    assert_eq!(progress(&stopped).len(), 1 + 5);
    // The last iteration refilled the replay from nothing: 100 - 64 gradient steps.
    assert_eq!(outcome.grad_steps, 236 + 36);
    let log = fs::read_to_string(stopped.join("train.log")).unwrap();
    assert!(
        log.contains("warning: the checkpoint holds no replay buffer"),
        "{log}"
    );
    for dir in [run, stopped] {
        fs::remove_dir_all(dir).unwrap();
    }
}

/// `hiu train --resume run`, quietly; returns (success, stderr).
fn resume_cli(run: &Path) -> (bool, String) {
    let out = hiu(&["train", "--resume", run.to_str().unwrap(), "--quiet"]);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!stderr.contains("panicked"), "{stderr}");
    (out.status.success(), stderr)
}

#[test]
fn damaged_checkpoints_are_refused_by_file_and_resume_uses_the_newest_intact_one() {
    let mut config = nav_config();
    config.train.iterations = 5;
    let whole = temp_dir("damaged-whole");
    train(&config, &whole, Display::Quiet).unwrap();
    let run = temp_dir("damaged");
    stopped_copy(&whole, &run, "iter-000005");
    for k in 1..5 {
        let name = format!("iter-{k:06}");
        let dir = checkpoint_dir(&run, &name);
        fs::create_dir(&dir).unwrap();
        for file in [STATE_FILE, REPLAY_FILE, META_FILE] {
            fs::copy(checkpoint_dir(&whole, &name).join(file), dir.join(file)).unwrap();
        }
    }
    // Newest: the state file cut short. Next: one byte flipped in the replay buffer. Next: one
    // byte flipped in checkpoint.toml, in a number.
    let state5 = checkpoint_dir(&run, "iter-000005").join(STATE_FILE);
    let bytes = fs::read(&state5).unwrap();
    fs::write(&state5, &bytes[..bytes.len() - 1000]).unwrap();
    let replay4 = checkpoint_dir(&run, "iter-000004").join(REPLAY_FILE);
    let mut bytes = fs::read(&replay4).unwrap();
    let at = bytes.len() - 77;
    bytes[at] ^= 0x10;
    fs::write(&replay4, bytes).unwrap();
    let meta3 = checkpoint_dir(&run, "iter-000003").join(META_FILE);
    let text = fs::read_to_string(&meta3).unwrap();
    fs::write(&meta3, text.replace("env_steps = 300", "env_steps = 301")).unwrap();

    // Evaluating a damaged checkpoint is refused by file, too.
    let out = hiu(&[
        "eval",
        run.to_str().unwrap(),
        "--checkpoint",
        checkpoint_dir(&run, "iter-000005").to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.starts_with(&format!("error: {} is ", state5.display())),
        "{stderr}"
    );

    let (ok, stderr) = resume_cli(&run);
    assert!(ok, "{stderr}");
    let expected = [
        format!(
            "{} is {} bytes, checkpoint.toml says {} (truncated?)",
            state5.display(),
            bytes_len(&whole, "iter-000005") - 1000,
            bytes_len(&whole, "iter-000005")
        ),
        format!(
            "{}: checksum mismatch (the file is damaged)",
            replay4.display()
        ),
        format!(
            "{}: checksum mismatch (the file is damaged)",
            meta3.display()
        ),
        format!(
            "resuming from the newest intact checkpoint, {}",
            checkpoint_dir(&run, "iter-000002").display()
        ),
    ];
    for line in &expected {
        assert!(
            stderr.contains(line.as_str()),
            "expected '{line}' in:\n{stderr}"
        );
    }
    assert_eq!(stderr.lines().count(), 4, "{stderr}");
    // The refused ones are kept aside, the redone ones written anew; the run is the same.
    for k in 3..=5 {
        assert!(run
            .join(CHECKPOINTS_DIR)
            .join(format!("iter-{k:06}.refused"))
            .is_dir());
    }
    assert_eq!(progress(&run), progress(&whole));
    assert_eq!(final_state(&run, 5), final_state(&whole, 5));

    // With nothing intact left, resume stops with one line.
    for k in 1..=5 {
        let meta = checkpoint_dir(&run, &format!("iter-{k:06}")).join(META_FILE);
        if meta.exists() {
            fs::write(&meta, "checksum = \"crc32:00000000\"\n").unwrap();
        }
    }
    let (ok, stderr) = resume_cli(&run);
    assert!(!ok);
    assert!(
        stderr
            .lines()
            .last()
            .unwrap()
            .starts_with("error: no intact checkpoint left in"),
        "{stderr}"
    );
    for dir in [whole, run] {
        fs::remove_dir_all(dir).unwrap();
    }
}

fn bytes_len(run: &Path, name: &str) -> u64 {
    fs::metadata(checkpoint_dir(run, name).join(STATE_FILE))
        .unwrap()
        .len()
}

#[test]
fn a_kill_during_a_checkpoint_write_leaves_the_previous_checkpoint_loadable() {
    // No gradient steps and big iterations: the replay (4.8 MB per iteration) makes a
    // checkpoint write long enough to be killed inside.
    let mut config = config("nav2d.toml");
    config.train.iterations = 3;
    config.train.steps_per_iteration = 100_000;
    config.train.gradient_steps_per_env_step = 0;
    config.checkpoint.keep_last = 2;
    let dir = temp_dir("kill");
    fs::create_dir_all(&dir).unwrap();
    let config_path = dir.join("kill.toml");
    fs::write(&config_path, config.to_toml()).unwrap();

    // Kill while checkpoint 2 is being written: as soon as its temporary folder appears, and
    // once each of its files has appeared in it.
    let tmp = |run: &Path| run.join(CHECKPOINTS_DIR).join(".tmp-iter-000002");
    type Watched = fn(&Path) -> PathBuf;
    let points: [(&str, Watched); 4] = [
        ("folder created", |t| t.to_path_buf()),
        ("state file begun", |t| t.join(STATE_FILE)),
        ("replay file begun", |t| t.join(REPLAY_FILE)),
        ("checkpoint.toml begun", |t| t.join(META_FILE)),
    ];
    let mut inside = 0;
    for (i, (point, watched)) in points.iter().enumerate() {
        let run = dir.join(format!("run-{i}"));
        let mut child = Command::new(env!("CARGO_BIN_EXE_hiu"))
            .args(["train", "--quiet", "--actors", "0", "--config"])
            .arg(&config_path)
            .arg("--run-dir")
            .arg(&run)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let target = watched(&tmp(&run));
        let committed = checkpoint_dir(&run, "iter-000002");
        let deadline = Instant::now() + Duration::from_secs(120);
        // A point only microseconds wide (checkpoint.toml just before the rename) can be missed
        // on a loaded machine: then the kill lands just after the commit.
        while !target.exists() && !committed.exists() {
            assert!(Instant::now() < deadline, "{point}: never seen");
            assert!(
                child.try_wait().unwrap().is_none(),
                "{point}: hiu ended first"
            );
            std::thread::sleep(Duration::from_micros(200));
        }
        child.kill().unwrap(); // SIGKILL
        child.wait().unwrap();
        if tmp(&run).exists() {
            inside += 1;
        }

        // Checkpoint 1 is intact and loads; an interrupted checkpoint 2 is never listed.
        let first = checkpoint_dir(&run, "iter-000001");
        let out = hiu(&[
            "eval",
            run.to_str().unwrap(),
            "--checkpoint",
            first.to_str().unwrap(),
        ]);
        assert!(
            out.status.success(),
            "{point}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let (ok, stderr) = resume_cli(&run);
        assert!(ok, "{point}: {stderr}");
        assert_eq!(stderr, "", "{point}: nothing was refused");
        // The resumed run continued the rows and the counters, and cleaned up.
        let rows = progress(&run);
        assert_eq!(rows.len(), 1 + 4, "{point}");
        let grad_steps = rows[0].split(',').position(|c| c == "grad_steps").unwrap();
        for (r, row) in rows[1..].iter().enumerate() {
            let cells: Vec<&str> = row.split(',').collect();
            assert_eq!(
                (cells[0], cells[1], cells[grad_steps]),
                (
                    r.to_string().as_str(),
                    (r * 100_000).to_string().as_str(),
                    "0"
                ),
                "{point}: {row}"
            );
        }
        assert!(!tmp(&run).exists(), "{point}");
        assert_eq!(
            checkpoint_names(&run),
            ["iter-000003", "iter-000002"],
            "{point}"
        );
        let log = fs::read_to_string(run.join("train.log")).unwrap();
        assert!(log.contains("resumed from"), "{log}");
    }
    // Most kills land inside the write (one may land just after its commit, which is fine too).
    assert!(
        inside >= 2,
        "only {inside} of 4 kills hit a checkpoint write"
    );
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn data_counters_survive_their_words_and_an_earlier_builds_words_have_no_episode_count() {
    let mut counters = DataCounters::new();
    for ended in [false, true, false, true, true] {
        counters.add_transition(ended);
    }
    counters.transitions_rejected = 2;
    counters.batches_mut().received = 7;
    assert_eq!(counters.episodes, Some(3));
    assert_eq!(DataCounters::from_words(&counters.to_words()), counters);
    let before = &counters.to_words()[..DataCounters::WORDS_BEFORE_EPISODES];
    let restored = DataCounters::from_words(before);
    assert_eq!(restored.episodes, None);
    assert_eq!(restored.transitions_rejected, 2);
    assert_eq!(restored.batches.as_ref().map(|b| b.received), Some(7));
    // Without a count none is started, and none is made up in the words.
    let mut uncounted = DataCounters {
        batches: Some(BatchCounters::default()),
        ..DataCounters::default()
    };
    uncounted.add_transition(true);
    assert_eq!(DataCounters::from_words(&uncounted.to_words()), uncounted);
}
