//! The evaluation protocol as the learner runs it: two threads share the episodes and score
//! exactly as one.

use std::path::Path;

use hiu_learner::algo::lanes::Lanes;
use hiu_learner::algo::tasks::build_policy;
use hiu_learner::config::{Algo, Config};
use hiu_learner::eval::{evaluate, evaluate_tasks, scored_policy, EvalResult, EvalSpec};
use hiu_shared::Rng;

fn config(name: &str, algo: Algo) -> Config {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../configs")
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
        evaluate(env.as_mut(), &policy, &params, 0, 0, &other);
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
            evaluate(fresh.as_mut(), &policy, &params, task, column, eval)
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
