//! Control steps per second of every environment on one core, under random actions and
//! including resets, with the physics substeps each control step costs. Rates are given per
//! wall-clock second and per second of this thread's CPU time: on a shared machine the
//! second is the steadier measure of what one core does.

use std::time::Instant;

use hiu_envs::{make_env, ENV_NAMES};
use hiu_shared::Rng;

/// Best of `trials` interleaved runs of `seconds` each, per env: the machine is shared.
pub fn run() {
    const TRIALS: usize = 3;
    println!("\n## Environments: control steps per second on one core (random actions, resets included)\n");
    println!("| env | obs | actions | tasks | physics substeps / control step | control steps/s | per CPU-second | physics steps/s | episodes |");
    println!("|---|---|---|---|---|---|---|---|---|");
    let mut best = vec![(0.0f64, 0.0f64, 0u64); ENV_NAMES.len()];
    for _ in 0..TRIALS {
        for (i, name) in ENV_NAMES.iter().enumerate() {
            let (rate, cpu_rate, episodes) = steps_per_second(name, 1.0);
            if rate > best[i].0 {
                best[i].0 = rate;
                best[i].2 = episodes;
            }
            best[i].1 = best[i].1.max(cpu_rate);
        }
    }
    for (name, (rate, cpu_rate, episodes)) in ENV_NAMES.iter().zip(best) {
        let env = make_env(name, None).expect("a registered env");
        let (spec, sub) = (env.spec().clone(), env.physics_substeps());
        println!(
            "| {name} | {} | {} | {} | {sub} | {rate:.0} | {cpu_rate:.0} | {:.0} | {episodes} |",
            spec.obs_dim,
            spec.action_dim(),
            spec.n_tasks(),
            rate * sub as f64
        );
    }
}

/// This thread's CPU time in seconds.
fn thread_cpu_seconds() -> f64 {
    let mut t = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes the struct it is given.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut t) };
    t.tv_sec as f64 + t.tv_nsec as f64 * 1e-9
}

/// Control steps per wall-clock second and per CPU-second, and the episodes run.
fn steps_per_second(name: &str, seconds: f64) -> (f64, f64, u64) {
    let mut env = make_env(name, None).expect("a registered env");
    let spec = env.spec().clone();
    let mut rng = Rng::new(7);
    let (mut obs, mut next) = (vec![0.0; spec.obs_dim], vec![0.0; spec.obs_dim]);
    let (mut reward, mut done) = (vec![0.0; spec.n_tasks()], vec![false; spec.n_tasks()]);
    let mut action = vec![0.0f32; spec.action_dim()];
    env.reset(rng.next_u64(), &mut obs);
    let (mut steps, mut episodes) = (0u64, 0u64);
    let start = Instant::now();
    let cpu_start = thread_cpu_seconds();
    while start.elapsed().as_secs_f64() < seconds {
        for _ in 0..100 {
            for (i, a) in action.iter_mut().enumerate() {
                *a = rng.uniform_in(spec.action_low[i] as f64, spec.action_high[i] as f64) as f32;
            }
            let truncated = env.step(&action, &mut next, &mut reward, &mut done);
            steps += 1;
            if truncated || done[spec.compound_index()] {
                env.reset(rng.next_u64(), &mut obs);
                episodes += 1;
            }
        }
    }
    let cpu = thread_cpu_seconds() - cpu_start;
    (
        steps as f64 / start.elapsed().as_secs_f64(),
        steps as f64 / cpu.max(1e-9),
        episodes,
    )
}
