//! The evaluation protocol as the learner runs it: two threads share the episodes and score
//! exactly as one; each episode's record adds up to its task's result.

use std::path::Path;

use hiu_algo::lanes::Lanes;
use hiu_algo::tasks::build_policy;
use hiu_config::{Algo, Config};
use hiu_envs::acting::{rollout, CorrelatedNoise, Driver, Exploration, Stepper};
use hiu_envs::pusher::CaptureStarts;
use hiu_envs::{build_env, EnvOptions};
use hiu_run::eval::{
    evaluate_episodes, evaluate_tasks, outcome_table, scored_policy, task_episodes, EpisodeRecord,
    EvalResult, EvalSpec, Outcome, AGAINST_ARM_DISTANCE,
};
use hiu_shared::policy::PolicyBuffers;
use hiu_shared::Rng;

fn config(name: &str, algo: Algo) -> Config {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../configs")
        .join(name);
    let mut config = Config::load(&path).unwrap();
    config.run.algo = algo;
    config
}

/// A deterministic evaluation of `episodes` rollouts of `horizon` steps from seed 11.
fn protocol(episodes: usize, horizon: usize, ignore_done: bool) -> EvalSpec {
    EvalSpec {
        episodes,
        horizon,
        ignore_done,
        seed: 11,
        sampled: false,
        noise_correlation_steps: 0.0,
    }
}

/// Every task's evaluation of an untrained policy (seed 5) with `lanes` threads; the second
/// env has first run an unrelated episode, so a result that depended on an env's history
/// would differ.
fn evaluate_with(config: &Config, eval: &EvalSpec, lanes: usize) -> Vec<EvalResult> {
    let mut envs: Vec<_> = (0..lanes)
        .map(|_| config.env.make(Some(eval.horizon)).unwrap())
        .collect();
    let spec = envs[0].spec().clone();
    let (policy, tasks) = build_policy(config, &spec).unwrap();
    let params = policy.init::<f32>(&mut Rng::new(5));
    if let Some(env) = envs.get_mut(1) {
        let other = EvalSpec {
            seed: 99,
            episodes: 1,
            ..*eval
        };
        evaluate_episodes(env.as_mut(), &policy, &params, 0, 0, &other);
    }
    let results = evaluate_tasks(
        &mut envs,
        &Lanes::new(lanes),
        (&policy, &params),
        &tasks,
        eval,
    );
    // One lane is the protocol: each task's policy on its own env, episode after episode.
    let mut fresh = config.env.make(Some(eval.horizon)).unwrap();
    let one_by_one: Vec<_> = (0..spec.n_tasks())
        .map(|column| {
            let task = scored_policy(&tasks, &policy, column);
            let episodes = evaluate_episodes(fresh.as_mut(), &policy, &params, task, column, eval);
            EpisodeRecord::summary(&episodes)
        })
        .collect();
    assert_eq!(results, one_by_one, "{lanes} lanes");
    results
}

#[test]
fn two_threads_share_the_evaluation_episodes_and_score_exactly_as_one() {
    // 3 tasks x 5 episodes: the 15 episodes split 7 | 8, inside task x's.
    let pusher = config("pusher.toml", Algo::HiuSac2);
    let eval = protocol(5, 150, false);
    let two = evaluate_with(&pusher, &eval, 2);
    assert_eq!(two, evaluate_with(&pusher, &eval, 1));
    assert_eq!(two.len(), 3);
    for r in &two {
        assert_eq!(r.episodes, 5);
        assert!(r.mean.is_finite() && r.std > 0.0, "{r:?}");
        assert!(r.success.is_some() && r.capture.is_some(), "{r:?}");
    }
    // The composable tasks score different rewards, so their rows differ.
    assert_ne!(two[0].mean, two[1].mean);

    // SAC's one policy plays every column; Navigation2D's protocol ignores done.
    let nav = config("nav2d.toml", Algo::Sac);
    let eval = protocol(3, 30, true);
    let two = evaluate_with(&nav, &eval, 2);
    assert_eq!(two, evaluate_with(&nav, &eval, 1));
    assert!(
        two.iter().all(|r| r.episodes == 3 && r.mean < 0.0),
        "{two:?}"
    );
}

#[test]
fn a_sampled_evaluation_with_two_threads_is_the_one_noise_stream_per_task_of_one() {
    let pusher = config("pusher.toml", Algo::HiuSac2);
    let eval = EvalSpec {
        sampled: true,
        ..protocol(3, 100, false)
    };
    let sampled = evaluate_with(&pusher, &eval, 2);
    let deterministic = evaluate_with(
        &pusher,
        &EvalSpec {
            sampled: false,
            ..eval
        },
        2,
    );
    assert_ne!(sampled, deterministic);
}

#[test]
fn a_sampled_evaluation_draws_correlated_noise_as_its_runs_actors_do() {
    // It drew independent noise whatever `train.noise_correlation_steps` said.
    let reacher = config("reacher.toml", Algo::HiuSac2);
    let eval = EvalSpec {
        sampled: true,
        noise_correlation_steps: 20.0,
        ..protocol(3, 60, false)
    };
    let mut env = reacher.env.make(Some(eval.horizon)).unwrap();
    let spec = env.spec().clone();
    let (policy, _) = build_policy(&reacher, &spec).unwrap();
    let params = policy.init::<f32>(&mut Rng::new(5));
    let compound = spec.compound_index();
    let task = policy.behaviour_task();
    let records = evaluate_episodes(env.as_mut(), &policy, &params, task, compound, &eval);
    // Each episode as an actor steps it: the noise's stream starts from the episode's seed.
    let mut s = Stepper::new(&spec);
    let mut buffers = PolicyBuffers::new(&policy, 1);
    let mut noise = CorrelatedNoise::new(20.0, spec.action_dim());
    for (episode, record) in records.iter().enumerate() {
        let seed = eval.seed + episode as u64;
        env.reset(seed, &mut s.obs);
        noise.start_episode(seed);
        let mut total = 0.0f64;
        for _ in 0..record.steps {
            let explore = Exploration::Correlated(&mut noise);
            s.choose(&spec, (&policy, &params), task, &mut buffers, explore);
            s.step(env.as_mut());
            total += s.reward[compound] as f64;
            s.advance();
        }
        assert_eq!(record.total, total, "episode {episode}");
    }
    let independent = EvalSpec {
        noise_correlation_steps: 0.0,
        ..eval
    };
    let other = evaluate_episodes(env.as_mut(), &policy, &params, task, compound, &independent);
    assert_ne!(records, other);
}

#[test]
fn episode_records_add_up_to_each_task_result_and_end_where_a_rollout_from_their_seed_ends() {
    let pusher = config("pusher.toml", Algo::HiuSac2);
    let eval = protocol(4, 120, false);
    // Starts in the pocket, so that the gate is open from the first step where the pose allows.
    let options = EnvOptions {
        max_episode_steps: Some(eval.horizon),
        capture_starts: CaptureStarts {
            fraction: 1.0,
            ..CaptureStarts::default()
        },
        ..EnvOptions::default()
    };
    let env = || build_env("pusher", &options).unwrap();
    let spec = env().spec().clone();
    let (policy, tasks) = build_policy(&pusher, &spec).unwrap();
    let params = policy.init::<f32>(&mut Rng::new(5));
    let net = (&policy, params.as_slice());
    let lanes = Lanes::new(1);
    let records = task_episodes(&mut [env()], &lanes, net, &tasks, &eval);
    let results = evaluate_tasks(&mut [env()], &lanes, net, &tasks, &eval);
    assert_eq!(records.len(), spec.n_tasks() * eval.episodes);
    for (task, result) in records.chunks(eval.episodes).zip(&results) {
        assert_eq!(EpisodeRecord::summary(task), *result);
    }

    let compound = spec.compound_index();
    let task = scored_policy(&tasks, &policy, compound);
    let mut opened_at_start = 0;
    for (episode, r) in records[compound * eval.episodes..].iter().enumerate() {
        let driver = Driver::Policy {
            policy: &policy,
            params: &params,
            task,
        };
        let seed = eval.seed + episode as u64;
        let mut replayed = env();
        let (steps, last) = rollout(
            replayed.as_mut(),
            driver,
            seed,
            eval.horizon,
            Some(compound),
        );
        assert_eq!(r.steps, steps.len(), "episode {episode}");
        let total: f64 = steps.iter().map(|s| s.reward[compound] as f64).sum();
        assert_eq!(r.total, total, "episode {episode}");
        let distance = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]);
        let (start, end) = (steps[0].before.object.unwrap(), last.object.unwrap());
        assert_eq!(
            r.object_moved,
            Some(distance(end, start)),
            "episode {episode}"
        );
        let effector = *last.arm.last().unwrap();
        assert_eq!(r.object_to_effector, Some(distance(end, effector)));
        assert_eq!(r.object_to_arm, replayed.object_clearance());
        assert_eq!(r.object_to_goal, Some(distance(end, last.goal.unwrap())));
        let open = r.gate_open_steps.unwrap();
        assert!(open <= r.steps);
        assert_eq!(r.first_gate_open.is_some(), open > 0, "{r:?}");
        opened_at_start += (r.first_gate_open == Some(0)) as usize;
        let outcome = Outcome::of(r, eval.horizon);
        if open == 0 {
            // Here the arm never reaches a cylinder outside the pocket: it has not moved at all,
            // and the reset left it clear of the arm.
            assert_eq!(r.object_moved, Some(0.0), "{r:?}");
            let untouched = if r.steps < eval.horizon {
                Outcome::EndedEarly
            } else {
                Outcome::NeverTouched
            };
            assert_eq!(outcome, Some(untouched), "{r:?}");
            assert!(r.object_to_arm.unwrap() > AGAINST_ARM_DISTANCE, "{r:?}");
        } else {
            assert_eq!(outcome, Some(Outcome::Captured), "{r:?}");
        }
    }
    // The outcome table's compound row: the two captured episodes, one whose arm crossed the
    // done line at step 88 and one that ran the horizon without touching the cylinder.
    let table = outcome_table(&spec, &eval, &records);
    let row = table
        .lines()
        .find(|l| l.starts_with("| compound |"))
        .unwrap_or_else(|| panic!("{table}"));
    assert_eq!(row, "| compound | 2 | 1 | 1 | 0 | 0 | 0 |", "{table}");
    // Seeds 12 and 14 start in the pocket; the poses of 11 and 13 leave no room for it.
    assert_eq!(opened_at_start, 2, "{records:?}");
}
