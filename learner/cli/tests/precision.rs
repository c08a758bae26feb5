//! Mixed precision: a gradient step with its products in bf16 (f32 accumulation) computes
//! the gradients of the f32 step to within bf16 rounding, and a run records what ran.

use std::path::Path;

use hiu_algo::{Batch, HiuSac};
use hiu_config::Hyper;
use hiu_config::{Config, Precision};
use hiu_run::train::{no_pictures, train, Display};
use hiu_shared::nn::bf16::{Bf16Kernel, Bf16Products};
use hiu_shared::nn::FlushSubnormals;
use hiu_shared::policy::{Composition, PolicyNet};
use hiu_shared::Rng;

/// The gradients of the policy, Q1 and Q2 in one step's losses on `batch`, with the products
/// on `kernel` (None: f32). The agent is rebuilt from the same seed each time, so the noise
/// and the parameters are the same.
fn gradients(
    size: (usize, usize, usize, usize),
    batch: &Batch<f32>,
    kernel: Option<Bf16Kernel>,
) -> [Vec<f32>; 3] {
    let (obs, action, hidden, batch_size) = size;
    let policy = PolicyNet::new(obs, action, hidden, 2, Some(Composition::Product)).unwrap();
    let mut agent = HiuSac::<f32>::new(policy, batch_size, Hyper::default(), &mut Rng::new(3));
    let _products = Bf16Products::on_this_thread(kernel);
    agent.sample_actions(batch);
    agent.compute_soft_targets(batch);
    agent.critic_loss(0, batch, true);
    agent.critic_loss(1, batch, true);
    agent.actor_loss(batch, true);
    [
        agent.policy_grads.clone(),
        agent.q_grads[0].clone(),
        agent.q_grads[1].clone(),
    ]
}

fn cosine(a: &[f32], b: &[f32]) -> f64 {
    let dot: f64 = a.iter().zip(b).map(|(&x, &y)| x as f64 * y as f64).sum();
    let norm = |v: &[f32]| v.iter().map(|&x| (x as f64).powi(2)).sum::<f64>().sqrt();
    dot / (norm(a) * norm(b))
}

#[test]
fn bf16_gradients_point_where_the_f32_gradients_point() {
    // Navigation2D's and Reacher's sizes (O, A, H, B): products of both run in bf16.
    for size in [(2, 2, 64, 64), (8, 3, 128, 256)] {
        let (obs, action, _, rows) = size;
        let mut batch = Batch::<f32>::new(rows, obs, action, 3);
        batch.fill_random(&mut Rng::new(5), 0.1);
        let reference = gradients(size, &batch, None);
        for kernel in Bf16Kernel::ALL {
            if let Err(why) = kernel.usable() {
                eprintln!("SKIPPED the {} kernel: {why}", kernel.name());
                continue;
            }
            let got = gradients(size, &batch, Some(kernel));
            for (net, (r, g)) in ["policy", "q1", "q2"]
                .iter()
                .zip(reference.iter().zip(&got))
            {
                let c = cosine(r, g);
                eprintln!(
                    "{} at {size:?}: {net} gradient cosine {c:.6}",
                    kernel.name()
                );
                assert!(c > 0.99, "{} at {size:?}: {net} cosine {c}", kernel.name());
                assert_ne!(r, g, "{}: the products did not run in bf16", kernel.name());
            }
        }
    }
}

/// `update` with bf16 products packs the weights a phase shares once, in that phase (the
/// policy's for its passes on s and s', the policy's and Q1's for the actor loss), and reads
/// the packed copies; the same steps called one by one, every product packing its own
/// operands, give the same bits. A copy packed before the weights it stands for changed (Q1
/// before the critic's Adam step, the policy before its own) would not.
#[test]
fn packing_shared_weights_once_per_phase_changes_no_bit_of_a_bf16_step() {
    // How many values differ in their bits (printing the vectors would bury the message).
    let differ = |a: &[f32], b: &[f32]| {
        a.iter()
            .zip(b)
            .filter(|(x, y)| x.to_bits() != y.to_bits())
            .count()
    };
    for kernel in Bf16Kernel::ALL {
        if let Err(why) = kernel.usable() {
            eprintln!("SKIPPED the {} kernel: {why}", kernel.name());
            continue;
        }
        // 32 hidden units and half-batches of 20 rows: the heads' products run in bf16.
        let policy = PolicyNet::new(3, 2, 32, 2, Some(Composition::Product)).unwrap();
        let agent = || HiuSac::<f32>::new(policy.clone(), 40, Hyper::default(), &mut Rng::new(6));
        let (mut packing, mut per_product, mut in_f32) = (agent(), agent(), agent());
        packing.set_products(Some(kernel));
        packing.set_lanes(2);
        let mut batch = Batch::<f32>::new(40, 3, 2, 3);
        let mut rng = Rng::new(8);
        for _ in 0..10 {
            batch.fill_random(&mut rng, 0.1);
            packing.update(&batch);
            in_f32.update(&batch);
            let _flush = FlushSubnormals::on_this_thread();
            let _products = Bf16Products::on_this_thread(Some(kernel));
            per_product.sample_actions(&batch);
            per_product.compute_soft_targets(&batch);
            per_product.critic_step(&batch);
            per_product.actor_step(&batch);
            per_product.temperature_step();
        }
        let name = kernel.name();
        let pairs = [
            ("policy", &packing.policy_params, &per_product.policy_params),
            ("Q1", &packing.q_params[0], &per_product.q_params[0]),
            ("Q2", &packing.q_params[1], &per_product.q_params[1]),
            ("target Q1", &packing.q_target[0], &per_product.q_target[0]),
            ("target Q2", &packing.q_target[1], &per_product.q_target[1]),
            ("log alpha", &packing.log_alpha, &per_product.log_alpha),
        ];
        for (what, a, b) in pairs {
            assert_eq!(
                differ(a, b),
                0,
                "{name}: {what} values that differ, of {}",
                a.len()
            );
        }
        // And the products did run in bf16.
        assert_ne!(packing.q_params, in_f32.q_params, "{name}");
    }
}

#[test]
fn a_run_records_its_precision_and_kernel_and_refuses_unknown_ones() {
    let root = &Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut config = Config::load(&root.join("configs/nav2d.toml")).unwrap();
    config.train.iterations = 1;
    config.train.steps_per_iteration = 100;
    config.actors.count = 0;
    config.train.learner_threads = 1;
    config.train.precision = Precision::Auto;
    let dir = std::env::temp_dir().join(format!("hiu-precision-{}", std::process::id()));
    train(&config, &dir, Display::Quiet, no_pictures).unwrap();
    let resolved = Config::load(&dir.join("config.toml")).unwrap();
    let log = std::fs::read_to_string(dir.join("train.log")).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    let best = Bf16Kernel::best();
    let expected = best.map_or("f32", Bf16Kernel::name);
    assert_eq!(resolved.run.kernel.as_deref(), Some(expected));
    // "auto" is written as what it resolved to, so the file reproduces the run.
    let precision = if best.is_some() {
        Precision::Bf16
    } else {
        Precision::F32
    };
    assert_eq!(resolved.train.precision, precision);
    assert!(
        log.contains(&format!("matrix products: {expected}")),
        "train.log names the kernel: {log}"
    );

    let text = config
        .to_toml()
        .replace("precision = \"auto\"", "precision = \"f16\"");
    let path = std::env::temp_dir().join(format!("hiu-precision-{}.toml", std::process::id()));
    std::fs::write(&path, text).unwrap();
    let err = Config::load(&path).unwrap_err().to_string();
    std::fs::remove_file(&path).unwrap();
    assert!(
        err.contains("train.precision = \"f16\": must be one of f32, bf16, auto"),
        "{err}"
    );
}
