//! Gradient steps per second at the paper's network sizes, against the FLOP bound of
//! docs/algorithm.md, section 9.

use hiu_algo::{Batch, HiuSac};
use hiu_config::Hyper;
use hiu_shared::nn::bf16::Bf16Kernel;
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

/// FLOPs of one gradient step (docs/algorithm.md, section 9): 2 (4P + 10Q) B, with `k`
/// composable tasks; `k = 0` is single-task SAC (one Gaussian head, one Q head).
fn flops_per_step(s: &Size, k: usize) -> f64 {
    let (o, a, h, kf) = (s.obs as f64, s.action as f64, s.hidden as f64, k as f64);
    let heads = match k {
        0 => 2.0 * h * h + 2.0 * h * a,
        _ => kf * (2.0 * h * h + 2.0 * h * a) + (2.0 * h * h + h * kf * a),
    };
    let p = o * h + heads;
    let q = (o + a) * h + (kf + 1.0) * (2.0 * h * h + h);
    2.0 * (4.0 * p + 10.0 * q) * s.batch as f64
}

/// An agent at size `s` with a random batch, stepping on `lanes` threads with its products on
/// `products` (None: f32).
struct Setup {
    agent: HiuSac<f32>,
    batch: Batch<f32>,
}

impl Setup {
    /// HIU-SAC (hiusac-2, K composable tasks).
    fn new(s: &Size, lanes: usize, products: Option<Bf16Kernel>) -> Self {
        Setup::with_tasks(s, K, lanes, products)
    }

    /// With `k` composable tasks; 0 is single-task SAC, as `run.algo = "sac"` builds it.
    fn with_tasks(s: &Size, k: usize, lanes: usize, products: Option<Bf16Kernel>) -> Self {
        let mut rng = Rng::new(1);
        let composition = (k > 0).then_some(Composition::Product);
        let policy = PolicyNet::new(s.obs, s.action, s.hidden, k, composition).expect("policy");
        let mut agent = HiuSac::<f32>::new(policy, s.batch, Hyper::default(), &mut rng);
        agent.set_lanes(lanes);
        agent.set_products(products);
        let mut batch = Batch::<f32>::new(s.batch, s.obs, s.action, k + 1);
        batch.fill_random(&mut rng, 0.0);
        Setup { agent, batch }
    }

    fn steps_per_second(&mut self, seconds: f64) -> f64 {
        let Setup { agent, batch } = self;
        rate(seconds, || agent.update(batch))
    }
}

/// Whether size `s` is among `only` (name prefixes, case-insensitive; none: every size).
fn wanted(only: &[&str], s: &Size) -> bool {
    only.is_empty()
        || only
            .iter()
            .any(|o| s.name.to_lowercase().starts_with(&o.to_lowercase()))
}

/// The names among `only` that match no size (see `wanted`).
pub fn unknown_sizes<'a>(only: &[&'a str]) -> Vec<&'a str> {
    only.iter()
        .copied()
        .filter(|o| !SIZES.iter().any(|s| wanted(&[o], s)))
        .collect()
}

/// Best of `TRIALS` short runs per configuration, the configurations interleaved: this machine
/// is shared, and the best of interleaved trials compares them at the same (least) load.
const TRIALS: usize = 5;

/// Benchmarks every size, or only those whose name starts with one of `only` (case-insensitive).
pub fn run(only: &[&str]) {
    let bf16 = Bf16Kernel::best();
    let machine = machine_gflops(None, 1024, 1.0);
    let machine_bf16 = bf16.map_or(f64::NAN, |k| machine_gflops(Some(k), 1024, 1.0));
    println!("\n## Learner: HIU-SAC (hiusac-2, K = {K}) gradient steps per second\n");
    println!("Best of {TRIALS} interleaved trials each; the machine may be shared, so compare within a row.");
    println!(
        "Bounds: the machine's dense GEMM rate (one 1024^3 product per core, all cores at once,"
    );
    println!("best of the same trials) in f32 (matrixmultiply) and in bf16 (the kernel below).");
    match bf16 {
        Some(k) => println!("bf16 products ran on {} (f32 accumulation).\n", k.name()),
        None => {
            let why: Vec<String> = Bf16Kernel::ALL
                .iter()
                .map(|k| format!("{}: {}", k.name(), k.usable().unwrap_err()))
                .collect();
            println!(
                "No bf16 kernel here ({}): bf16 columns are empty.\n",
                why.join("; ")
            );
        }
    }
    println!("| size | MFLOP/step | f32 1 thread, matrixmultiply | f32 1 thread | f32 2 threads | bf16 1 thread | bf16 2 threads | bf16 / f32 | f32 GFLOP/s machine | bf16 GFLOP/s machine | f32 bound steps/s | best / f32 bound | best bf16 / bf16 bound |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for s in SIZES.iter().filter(|s| wanted(only, s)) {
        let flops = flops_per_step(s, K);
        // f32 with matrixmultiply only, f32, f32 on two lanes, bf16, bf16 on two lanes.
        let configs = [(1, None), (1, None), (2, None), (1, bf16), (2, bf16)];
        let mut setups: Vec<Setup> = configs.iter().map(|&(l, p)| Setup::new(s, l, p)).collect();
        let mut best = [0.0f64; 5];
        let (mut machine_best, mut machine_bf16_best) = (machine, machine_bf16);
        for _ in 0..TRIALS {
            for (i, setup) in setups.iter_mut().enumerate() {
                if i >= 3 && bf16.is_none() {
                    best[i] = f64::NAN;
                    continue;
                }
                hiu_shared::nn::avx512::set_enabled(i != 0);
                best[i] = best[i].max(setup.steps_per_second(0.3));
            }
            hiu_shared::nn::avx512::set_enabled(true);
            machine_best = machine_best.max(machine_gflops(None, 1024, 0.2));
            if let Some(k) = bf16 {
                machine_bf16_best = machine_bf16_best.max(machine_gflops(Some(k), 1024, 0.2));
            }
        }
        let [fallback, one, two, one_bf16, two_bf16] = best;
        let best_f32 = one.max(two);
        let best_bf16 = one_bf16.max(two_bf16);
        let bound = machine_best * 1e9 / flops;
        let bound_bf16 = machine_bf16_best * 1e9 / flops;
        println!(
            "| {} (O {}, A {}, H {}, B {}) | {:.1} | {fallback:.0} | {one:.0} | {two:.0} | {one_bf16:.0} | {two_bf16:.0} | {:.2} | {machine_best:.0} | {machine_bf16_best:.0} | {bound:.0} | {:.2} | {:.2} |",
            s.name,
            s.obs,
            s.action,
            s.hidden,
            s.batch,
            flops / 1e6,
            best_bf16 / best_f32,
            best_f32.max(best_bf16) / bound,
            best_bf16 / bound_bf16,
        );
    }
}

/// HIU-SAC's step against single-task SAC's at every size (or those of `only`), in f32 and,
/// where the machine has one, the bf16 kernel: the time ratio beside the FLOP ratio of
/// docs/algorithm.md, section 9. Each side runs on its faster lane count.
pub fn against_sac(only: &[&str]) {
    let bf16 = Bf16Kernel::best();
    println!(
        "\n## Learner: HIU-SAC (hiusac-2, K = {K}) against single-task SAC, steps per second\n"
    );
    println!("Best of {TRIALS} interleaved trials, the faster of 1 and 2 lanes for each.\n");
    println!("| size | products | HIU-SAC | SAC | time ratio | FLOP ratio | time / FLOP ratio |");
    println!("|---|---|---|---|---|---|---|");
    let kernels = std::iter::once(None).chain(bf16.map(Some));
    let kernels: Vec<Option<Bf16Kernel>> = kernels.collect();
    for s in SIZES.iter().filter(|s| wanted(only, s)) {
        let flop_ratio = flops_per_step(s, K) / flops_per_step(s, 0);
        for &products in &kernels {
            // HIU-SAC on 1 and 2 lanes, then SAC on 1 and 2.
            let mut setups: Vec<Setup> = [(K, 1), (K, 2), (0, 1), (0, 2)]
                .iter()
                .map(|&(k, lanes)| Setup::with_tasks(s, k, lanes, products))
                .collect();
            let mut best = [0.0f64; 4];
            for _ in 0..TRIALS {
                for (b, setup) in best.iter_mut().zip(&mut setups) {
                    *b = b.max(setup.steps_per_second(0.3));
                }
            }
            let (hiu, sac) = (best[0].max(best[1]), best[2].max(best[3]));
            let time_ratio = sac / hiu;
            println!(
                "| {} | {} | {hiu:.0} | {sac:.0} | {time_ratio:.2} | {flop_ratio:.2} | {:.2} |",
                s.name,
                products.map_or("f32", |k| k.name()),
                time_ratio / flop_ratio
            );
        }
    }
}

/// `hiu-bench step SIZE [LANES] [STEPS] [f32|bf16] [hiusac|sac]`: one configuration's gradient
/// steps in a sustained loop (20 steps of warm-up first), for profilers and for timings that
/// the tables' short trials may flatter; prints steps/s and a hash of the policy's and Q1's
/// parameters, equal across builds whose steps are bit-identical.
pub fn sustained(args: &[&str]) -> Result<String, String> {
    let usage = "usage: hiu-bench step (nav|reacher|tray) [LANES] [STEPS] [f32|bf16] [hiusac|sac]";
    let name = args.first().ok_or(usage)?;
    let s = SIZES
        .iter()
        .find(|s| wanted(&[name], s))
        .ok_or_else(|| format!("no size named {name} ({usage})"))?;
    let number = |i: usize, default: usize| {
        args.get(i).map_or(Ok(default), |a| {
            a.parse().map_err(|_| format!("{a}: not a count ({usage})"))
        })
    };
    let (lanes, steps) = (number(1, 1)?, number(2, 200)?);
    let products = match args.get(3).copied().unwrap_or("bf16") {
        "f32" => None,
        "bf16" => Some(Bf16Kernel::best().ok_or("no bf16 kernel runs here")?),
        other => return Err(format!("{other}: f32 or bf16 ({usage})")),
    };
    let k = match args.get(4).copied().unwrap_or("hiusac") {
        "hiusac" => K,
        "sac" => 0,
        other => return Err(format!("{other}: hiusac or sac ({usage})")),
    };
    let Setup { mut agent, batch } = Setup::with_tasks(s, k, lanes, products);
    (0..20).for_each(|_| agent.update(&batch));
    let start = std::time::Instant::now();
    (0..steps).for_each(|_| agent.update(&batch));
    let rate = steps as f64 / start.elapsed().as_secs_f64();
    let hash = agent
        .policy_params
        .iter()
        .chain(&agent.q_params[0])
        .fold(0u64, |h, x| h.rotate_left(5) ^ x.to_bits() as u64);
    Ok(format!("{rate:.1} steps/s, parameters {hash:016x}"))
}
