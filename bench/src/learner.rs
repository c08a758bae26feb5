//! Gradient steps per second at the paper's network sizes, against the FLOP bound of SPEC §8.

use hiu_learner::{Batch, HiuSac, Hyper};
use hiu_shared::policy::{Composition, PolicyNet};
use hiu_shared::Rng;

use crate::gemm_rate::{machine_gflops, rate};

struct Size {
    name: &'static str,
    obs: usize,
    action: usize,
    hidden: usize,
    batch: usize,
}

const K: usize = 2;
const SIZES: [Size; 3] = [
    Size {
        name: "Navigation2D",
        obs: 2,
        action: 2,
        hidden: 64,
        batch: 64,
    },
    Size {
        name: "Reacher",
        obs: 8,
        action: 3,
        hidden: 128,
        batch: 256,
    },
    Size {
        name: "Tray",
        obs: 38,
        action: 7,
        hidden: 256,
        batch: 256,
    },
];

/// FLOPs of one gradient step (SPEC §8): 2 (4P + 10Q) B.
fn flops_per_step(s: &Size) -> f64 {
    let (o, a, h, k) = (s.obs as f64, s.action as f64, s.hidden as f64, K as f64);
    let p = o * h + k * (2.0 * h * h + 2.0 * h * a) + (2.0 * h * h + h * k * a);
    let q = (o + a) * h + (k + 1.0) * (2.0 * h * h + h);
    2.0 * (4.0 * p + 10.0 * q) * s.batch as f64
}

fn steps_per_second(s: &Size, threads: usize, seconds: f64) -> f64 {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool");
    pool.install(|| {
        let mut rng = Rng::new(1);
        let policy = PolicyNet::new(s.obs, s.action, s.hidden, K, Some(Composition::Product))
            .expect("policy");
        let mut agent = HiuSac::<f32>::new(policy, s.batch, Hyper::default(), &mut rng);
        let mut batch = Batch::<f32>::new(s.batch, s.obs, s.action, K + 1);
        batch
            .obs
            .iter_mut()
            .chain(batch.next_obs.iter_mut())
            .for_each(|x| *x = rng.normal() as f32);
        batch
            .action
            .iter_mut()
            .for_each(|x| *x = rng.uniform_in(-1.0, 1.0) as f32);
        batch
            .reward
            .iter_mut()
            .for_each(|x| *x = rng.normal() as f32);
        rate(seconds, || agent.update(&batch))
    })
}

/// Benchmarks every size, or only those whose name starts with one of `only` (case-insensitive).
pub fn run(only: &[&str]) {
    let machine = machine_gflops(1024, 1.5);
    println!("\n## Learner: HIU-SAC (hiusac-2, K = {K}) gradient steps per second\n");
    println!("machine dense f32 GEMM rate (1024^3 per core, all cores): {machine:.1} GFLOP/s\n");
    println!("| size | O | A | H | B | MFLOP/step | steps/s 1 thread, matrixmultiply | steps/s 1 thread | steps/s 2 threads | 2/1 | GFLOP/s achieved | bound steps/s | achieved/bound |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let wanted = |s: &Size| {
        only.is_empty()
            || only
                .iter()
                .any(|o| s.name.to_lowercase().starts_with(&o.to_lowercase()))
    };
    for s in SIZES.iter().filter(|s| wanted(s)) {
        let flops = flops_per_step(s);
        hiu_shared::nn::avx512::set_enabled(false);
        let fallback = steps_per_second(s, 1, 2.0);
        hiu_shared::nn::avx512::set_enabled(true);
        let one = steps_per_second(s, 1, 2.0);
        let two = steps_per_second(s, 2, 2.0);
        let best = one.max(two);
        let bound = machine * 1e9 / flops;
        println!(
            "| {} | {} | {} | {} | {} | {:.1} | {fallback:.0} | {one:.0} | {two:.0} | {:.2} | {:.1} | {bound:.0} | {:.2} |",
            s.name,
            s.obs,
            s.action,
            s.hidden,
            s.batch,
            flops / 1e6,
            two / one,
            best * flops / 1e9,
            best / bound
        );
    }
}
