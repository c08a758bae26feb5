//! Exploration noise correlated over steps (`CorrelatedNoise`): its draws are standard normal,
//! correlated by rho^k at lag k, a function of the episode's seed, and they move a damped arm
//! farther than independent draws do.

use hiu_envs::acting::CorrelatedNoise;
use hiu_envs::make_env;
use hiu_envs::planar_arm::TAU_MAX;
use hiu_shared::Rng;

#[test]
fn correlated_draws_are_standard_normal_and_correlated_by_rho_to_the_lag() {
    let steps = 20.0;
    let rho: f64 = (-1.0f64 / steps).exp();
    let mut noise = CorrelatedNoise::new(steps, 2);
    let (episodes, length) = (400, 500);
    let mut series = Vec::with_capacity(episodes);
    let mut draw = [0.0f32; 2];
    for episode in 0..episodes {
        noise.start_episode(episode as u64);
        let mut draws = Vec::with_capacity(length);
        for _ in 0..length {
            noise.draw(&mut draw);
            draws.push(draw.map(f64::from));
        }
        series.push(draws);
    }
    for dim in 0..2 {
        let values: Vec<f64> = series.iter().flatten().map(|d| d[dim]).collect();
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
        // 2e5 draws, about 5e3 independent ones at a correlation time of 20: std of the mean
        // 0.014, of the variance 0.02.
        assert!(mean.abs() < 0.05, "dim {dim}: mean {mean}");
        assert!((var - 1.0).abs() < 0.08, "dim {dim}: variance {var}");
        // The first draw of every episode is a standard normal too, independent of the last
        // episode's.
        let firsts: Vec<f64> = series.iter().map(|s| s[0][dim]).collect();
        let first_var = firsts.iter().map(|v| v * v).sum::<f64>() / episodes as f64;
        assert!((first_var - 1.0).abs() < 0.25, "dim {dim}: {first_var}");
        for lag in [1, 5, 20, 60] {
            let pairs = series
                .iter()
                .flat_map(|s| s.windows(lag + 1).map(|w| w[0][dim] * w[lag][dim]));
            let count = (episodes * (length - lag)) as f64;
            let correlation = pairs.sum::<f64>() / count;
            let expected = rho.powi(lag as i32);
            assert!(
                (correlation - expected).abs() < 0.05,
                "dim {dim}, lag {lag}: {correlation} against rho^lag = {expected}"
            );
        }
    }
    // The two dimensions are independent of each other.
    let cross = series.iter().flatten().map(|d| d[0] * d[1]).sum::<f64>();
    let cross = cross / (episodes * length) as f64;
    assert!(cross.abs() < 0.05, "{cross}");
}

#[test]
fn an_episode_s_draws_depend_on_its_seed_alone() {
    let stream = |noise: &mut CorrelatedNoise, seed: u64| {
        noise.start_episode(seed);
        let mut draw = [0.0f32; 3];
        (0..50)
            .flat_map(|_| {
                noise.draw(&mut draw);
                draw
            })
            .collect::<Vec<f32>>()
    };
    let mut noise = CorrelatedNoise::new(8.0, 3);
    let first = stream(&mut noise, 7);
    let other = stream(&mut noise, 8);
    assert_ne!(first, other);
    assert_eq!(
        stream(&mut noise, 7),
        first,
        "restarting the episode repeats it"
    );
    let mut fresh = CorrelatedNoise::new(8.0, 3);
    assert_eq!(
        stream(&mut fresh, 7),
        first,
        "another instance draws the same"
    );
}

/// The largest joint-space distance from the start pose that Reacher's arm reaches in a
/// 200-step episode (the Pusher runs' training episodes) under torques tau_max tanh(0.5 eps),
/// as a policy of mean 0 and std 0.5 acts, RMS over 40 episodes.
fn spread(mut eps: impl FnMut(u64, &mut [f32; 3])) -> f64 {
    let mut env = make_env("reacher", None).unwrap();
    let spec = env.spec().clone();
    let (mut obs, mut next) = (vec![0.0f32; spec.obs_dim], vec![0.0f32; spec.obs_dim]);
    let (mut reward, mut done) = (vec![0.0f32; spec.n_tasks()], vec![false; spec.n_tasks()]);
    let mut sum = 0.0;
    for episode in 0..40u64 {
        env.reset(episode, &mut obs);
        let start = [obs[0], obs[1], obs[2]];
        let mut farthest = 0.0f64;
        let mut draw = [0.0f32; 3];
        for step in 0..200 {
            eps(episode * 1000 + step, &mut draw);
            let action = draw.map(|e| TAU_MAX as f32 * (0.5 * e).tanh());
            env.step(&action, &mut next, &mut reward, &mut done);
            let moved = (0..3).map(|i| (next[i] - start[i]).powi(2) as f64);
            farthest = farthest.max(moved.sum::<f64>().sqrt());
            if done[0] {
                break;
            }
        }
        sum += farthest * farthest;
    }
    (sum / 40.0).sqrt()
}

#[test]
fn correlated_noise_moves_a_damped_arm_farther_than_independent_noise() {
    let mut rng = Rng::new(3);
    let white = spread(|_, draw| draw.iter_mut().for_each(|e| *e = rng.normal() as f32));
    // The spreads docs/algorithm.md quotes (`-- --nocapture` prints them).
    let correlated = |steps: f64| {
        let mut noise = CorrelatedNoise::new(steps, 3);
        spread(|t, draw| {
            if t % 1000 == 0 {
                noise.start_episode(t);
            }
            noise.draw(draw)
        })
    };
    eprintln!("joint-space spread in 200 steps: independent {white:.3} rad");
    for steps in [5.0, 10.0, 40.0, 80.0] {
        eprintln!(
            "correlated over {steps} steps: {:.3} rad",
            correlated(steps)
        );
    }
    let red = correlated(20.0);
    eprintln!("correlated over 20 steps: {red:.3} rad");
    assert!(
        red > 3.0 * white,
        "correlated {red} against independent {white}"
    );
}
