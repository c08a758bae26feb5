//! Gradient steps per second at the paper's network sizes, against the FLOP bound of
//! docs/algorithm.md, section 9.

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

/// FLOPs of one gradient step (docs/algorithm.md, section 9): 2 (4P + 10Q) B.
fn flops_per_step(s: &Size) -> f64 {
    let (o, a, h, k) = (s.obs as f64, s.action as f64, s.hidden as f64, K as f64);
    let p = o * h + k * (2.0 * h * h + 2.0 * h * a) + (2.0 * h * h + h * k * a);
    let q = (o + a) * h + (k + 1.0) * (2.0 * h * h + h);
    2.0 * (4.0 * p + 10.0 * q) * s.batch as f64
}

/// An agent at size `s` with a random batch, stepping on `lanes` threads.
struct Setup {
    agent: HiuSac<f32>,
    batch: Batch<f32>,
}

impl Setup {
    fn new(s: &Size, lanes: usize) -> Self {
        let mut rng = Rng::new(1);
        let policy = PolicyNet::new(s.obs, s.action, s.hidden, K, Some(Composition::Product))
            .expect("policy");
        let mut agent = HiuSac::<f32>::new(policy, s.batch, Hyper::default(), &mut rng);
        agent.set_lanes(lanes);
        let mut batch = Batch::<f32>::new(s.batch, s.obs, s.action, K + 1);
        batch.fill_random(&mut rng, 0.0);
        Setup { agent, batch }
    }

    fn steps_per_second(&mut self, seconds: f64) -> f64 {
        let Setup { agent, batch } = self;
        rate(seconds, || agent.update(batch))
    }
}

/// Best of `TRIALS` short runs per configuration, the configurations interleaved: this machine
/// is shared, and the best of interleaved trials compares them at the same (least) load.
const TRIALS: usize = 5;

/// Benchmarks every size, or only those whose name starts with one of `only` (case-insensitive).
pub fn run(only: &[&str]) {
    let machine = machine_gflops(1024, 1.0);
    println!("\n## Learner: HIU-SAC (hiusac-2, K = {K}) gradient steps per second\n");
    println!("Best of {TRIALS} interleaved trials each. Bound: the machine's dense f32 GEMM rate (one 1024^3");
    println!("matrixmultiply product per core, all cores at once), best of the same trials.\n");
    println!("| size | O | A | H | B | MFLOP/step | steps/s 1 thread, matrixmultiply | steps/s 1 thread | steps/s 2 threads | 2/1 | GFLOP/s achieved | machine GFLOP/s | bound steps/s | achieved/bound |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let wanted = |s: &Size| {
        only.is_empty()
            || only
                .iter()
                .any(|o| s.name.to_lowercase().starts_with(&o.to_lowercase()))
    };
    for s in SIZES.iter().filter(|s| wanted(s)) {
        let flops = flops_per_step(s);
        let mut setups = [Setup::new(s, 1), Setup::new(s, 1), Setup::new(s, 2)];
        let mut best = [0.0f64; 3];
        let mut machine_best = 0.0f64;
        for _ in 0..TRIALS {
            for (i, setup) in setups.iter_mut().enumerate() {
                hiu_shared::nn::avx512::set_enabled(i != 0);
                best[i] = best[i].max(setup.steps_per_second(0.4));
            }
            machine_best = machine_best.max(machine_gflops(1024, 0.3));
        }
        let machine = machine_best.max(machine);
        let [fallback, one, two] = best;
        let best = one.max(two);
        let bound = machine * 1e9 / flops;
        println!(
            "| {} | {} | {} | {} | {} | {:.1} | {fallback:.0} | {one:.0} | {two:.0} | {:.2} | {:.1} | {machine:.1} | {bound:.0} | {:.2} |",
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
