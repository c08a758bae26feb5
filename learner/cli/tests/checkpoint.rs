//! Checkpoints and resuming: a run stopped at any checkpoint and resumed is the run done in
//! one go, number for number, on Navigation2D (also mid-iteration) and mid-episode on rapier
//! (Reacher, Pusher); a finished run resumed with more steps is the longer run; checkpoints are
//! written when the config says, the last ones kept. Damaged checkpoints are in
//! `checkpoint_damage.rs`, the files of older builds in `checkpoint_formats.rs`, an actor's
//! state in `checkpoint_actor_state.rs`.

// Not every helper of the shared test modules serves these tests.
#[allow(dead_code)]
mod common;

use common::checkpoints;

use std::fs;

use hiu_config::Config;
use hiu_run::checkpoint::META_FILE;
use hiu_run::session::Session;
use hiu_run::state::{REPLAY_FILE, STATE_FILE};
use hiu_run::train::{in_process_actor, no_pictures, resume, run_in_process, train, Display};

use checkpoints::{
    checkpoint_dir, checkpoint_names, config, final_state, nav_config, progress, stopped_copy,
};
use common::temp_dir;

#[test]
fn resuming_at_any_checkpoint_reproduces_the_uninterrupted_run() {
    let config = nav_config();
    let whole = temp_dir("whole");
    let outcome = train(&config, &whole, Display::Quiet, no_pictures).unwrap();
    let rows = progress(&whole);
    assert_eq!(rows.len(), 1 + 7, "header, row 0, six iterations");
    let end = final_state(&whole, 6);
    // Learning took place: the comparisons below are between runs that moved.
    assert_eq!(outcome.grad_steps, 600 - 64);

    // Stopped right after an iteration's checkpoint, later rows already written.
    for k in [1, 3, 5] {
        let run = temp_dir(&format!("stopped-{k}"));
        stopped_copy(&whole, &run, &format!("iter-{k:06}"));
        let resumed = resume(&run, None, Display::Quiet, no_pictures).unwrap();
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
    let complete =
        run_in_process(&mut session, &mut actor, |s| s.trainer.env_steps == 250).unwrap();
    assert!(!complete);
    let path = session.checkpoint(&[actor.state()]).unwrap();
    assert_eq!(path, checkpoint_dir(&run, "iter-000002-step-000000050"));
    drop(session);
    resume(&run, None, Display::Quiet, no_pictures).unwrap();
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
    pusher.env.set("capture_starts", 1.0).unwrap();
    pusher.env.set("capture_start_anchor", "cylinder").unwrap();
    pusher
        .env
        .set("capture_start_curriculum", "frontier")
        .unwrap();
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
        train(config, &whole, Display::Quiet, no_pictures).unwrap();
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
        resume(&run, None, Display::Quiet, no_pictures).unwrap();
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
    train(&config, &whole, Display::Quiet, no_pictures).unwrap();
    config.train.iterations = 3;
    let run = temp_dir("longer");
    train(&config, &run, Display::Quiet, no_pictures).unwrap();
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
        let error = resume(&run, Some(steps), Display::Quiet, no_pictures).unwrap_err();
        assert_eq!(error.to_string(), why);
        assert_eq!(
            fs::read_to_string(run.join("config.toml")).unwrap(),
            recorded
        );
    }
    resume(&run, Some(600), Display::Quiet, no_pictures).unwrap();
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

#[test]
fn checkpoints_are_written_when_the_config_says_and_the_last_ones_kept() {
    // Gradient steps by iteration end: 36, 136, 236, 336 (learning starts after 64 env steps).
    let mut config = nav_config();
    config.train.iterations = 4;
    config.checkpoint.every_iterations = 0;
    config.checkpoint.every_grad_steps = 150;
    let run = temp_dir("schedule");
    train(&config, &run, Display::Quiet, no_pictures).unwrap();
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
    resume(&stopped, None, Display::Quiet, no_pictures).unwrap();
    assert_eq!(progress(&stopped), progress(&run));
    for dir in [&run, &stopped] {
        fs::remove_dir_all(dir).unwrap();
    }

    config.checkpoint.every_iterations = 1;
    config.checkpoint.every_grad_steps = 0;
    config.checkpoint.keep_last = 2;
    train(&config, &run, Display::Quiet, no_pictures).unwrap();
    assert_eq!(checkpoint_names(&run), ["iter-000004", "iter-000003"]);
    let log = fs::read_to_string(run.join("train.log")).unwrap();
    assert_eq!(log.matches("checkpoint ").count(), 4, "{log}");
    fs::remove_dir_all(&run).unwrap();

    // Without the replay buffer a resume goes on, from an empty one, and says so.
    config.checkpoint.include_replay = false;
    train(&config, &run, Display::Quiet, no_pictures).unwrap();
    assert!(!checkpoint_dir(&run, "iter-000004")
        .join(REPLAY_FILE)
        .exists());
    let stopped = temp_dir("schedule-stopped");
    stopped_copy(&run, &stopped, "iter-000003");
    let outcome = resume(&stopped, None, Display::Quiet, no_pictures).unwrap();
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
