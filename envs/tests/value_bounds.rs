//! Every env's declared observation and reward bounds (`Env::value_bounds`, which the learner's
//! ingress enforces) hold over episodes of random, held-extreme and bang-bang actions, with
//! room to spare (at most three quarters of either bound reached).

use hiu_envs::pusher::ObsLayout;
use hiu_envs::{build_env, make_env, EnvOptions, Named, ValueBounds, ENV_NAMES};
use hiu_shared::Rng;

/// The largest |observation entry| and |reward| over 150 episodes of `name` built with
/// `options`: a third each of uniform random actions, one extreme action held, and extremes
/// drawn anew every step.
fn largest_values(name: &str, options: &EnvOptions) -> (f32, f32) {
    let mut env = build_env(name, options).unwrap();
    let spec = env.spec().clone();
    let (mut obs, mut next) = (vec![0.0f32; spec.obs_dim], vec![0.0f32; spec.obs_dim]);
    let (mut reward, mut done) = (vec![0.0f32; spec.n_tasks()], vec![false; spec.n_tasks()]);
    let (mut largest_obs, mut largest_reward) = (0.0f32, 0.0f32);
    let mut rng = Rng::new(1);
    let extreme = |rng: &mut Rng| -> Vec<f32> {
        (0..spec.action_dim())
            .map(|i| match rng.uniform_in(0.0, 1.0) < 0.5 {
                true => spec.action_low[i],
                false => spec.action_high[i],
            })
            .collect()
    };
    for episode in 0..150u64 {
        env.reset(episode, &mut obs);
        let held = extreme(&mut rng);
        for _ in 0..spec.horizon {
            let action: Vec<f32> = match episode % 3 {
                0 => (0..spec.action_dim())
                    .map(|i| {
                        let (lo, hi) = (spec.action_low[i] as f64, spec.action_high[i] as f64);
                        rng.uniform_in(lo, hi) as f32
                    })
                    .collect(),
                1 => held.clone(),
                _ => extreme(&mut rng),
            };
            let truncated = env.step(&action, &mut next, &mut reward, &mut done);
            largest_obs = next.iter().fold(largest_obs, |m, x| m.max(x.abs()));
            largest_reward = reward.iter().fold(largest_reward, |m, x| m.max(x.abs()));
            std::mem::swap(&mut obs, &mut next);
            if truncated || done[spec.n_tasks() - 1] {
                break;
            }
        }
    }
    (largest_obs, largest_reward)
}

#[test]
fn every_env_stays_well_within_the_bounds_it_declares() {
    for &name in ENV_NAMES {
        let bounds = make_env(name, None).unwrap().value_bounds();
        assert_ne!(bounds, ValueBounds::UNDECLARED, "{name} declares no bounds");
        // Every Pusher observation layout, the others' one.
        let layouts: Vec<Option<ObsLayout>> = match name == "pusher" {
            true => ObsLayout::VARIANTS.iter().map(|&(_, l)| Some(l)).collect(),
            false => vec![None],
        };
        let (mut obs, mut reward) = (0.0f32, 0.0f32);
        for obs_layout in layouts {
            let options = EnvOptions {
                obs_layout,
                ..EnvOptions::default()
            };
            let (o, r) = largest_values(name, &options);
            (obs, reward) = (obs.max(o), reward.max(r));
        }
        println!(
            "{name}: |obs| up to {obs} of {}, |reward| up to {reward} of {}",
            bounds.obs, bounds.reward
        );
        assert!(
            obs <= 0.75 * bounds.obs,
            "{name}: |obs| {obs} against {}",
            bounds.obs
        );
        assert!(
            reward <= 0.75 * bounds.reward,
            "{name}: |reward| {reward} against {}",
            bounds.reward
        );
    }
}
