//! A gradient step's result depends on its inputs only: not on how many lanes run it, in f32
//! and with its products in bf16.

use hiu_algo::{Batch, HiuSac};
use hiu_config::Hyper;
use hiu_shared::nn::bf16::Bf16Kernel;
use hiu_shared::policy::{Composition, PolicyNet};
use hiu_shared::Rng;

fn trained(
    lanes: usize,
    composition: Option<Composition>,
    products: Option<Bf16Kernel>,
) -> HiuSac<f32> {
    let k = if composition.is_some() { 2 } else { 0 };
    let mut rng = Rng::new(4);
    let policy = PolicyNet::new(3, 2, 16, k, composition).unwrap();
    let mut agent = HiuSac::<f32>::new(policy, 33, Hyper::default(), &mut rng);
    agent.set_lanes(lanes);
    agent.set_products(products);
    let mut batch = Batch::<f32>::new(33, 3, 2, agent.n_tasks());
    for _ in 0..25 {
        batch.fill_random(&mut rng, 0.1);
        agent.update(&batch);
    }
    agent
}

#[test]
fn one_and_two_lanes_give_bit_identical_parameters() {
    let mut precisions = vec![None];
    for kernel in Bf16Kernel::ALL {
        match kernel.usable() {
            Ok(()) => precisions.push(Some(kernel)),
            Err(why) => eprintln!("SKIPPED the {} kernel: {why}", kernel.name()),
        }
    }
    for (composition, products) in [
        Some(Composition::WeightedSum),
        Some(Composition::Product),
        None,
    ]
    .into_iter()
    .flat_map(|c| precisions.iter().map(move |&p| (c, p)))
    {
        let (one, two) = (
            trained(1, composition, products),
            trained(2, composition, products),
        );
        assert_eq!(one.policy_params, two.policy_params, "{composition:?}");
        assert_eq!(one.q_params, two.q_params, "{composition:?}");
        assert_eq!(one.q_target, two.q_target, "{composition:?}");
        assert_eq!(one.log_alpha, two.log_alpha, "{composition:?}");
        assert_eq!(one.stats, two.stats, "{composition:?}");
        // And training moved them: the comparison is not between two untouched copies.
        let fresh = HiuSac::<f32>::new(one.policy.clone(), 33, Hyper::default(), &mut Rng::new(4));
        assert_ne!(one.policy_params, fresh.policy_params);
        if products.is_some() {
            // And the products did run in bf16 (16 hidden units are enough for its kernels).
            let f32_run = trained(1, composition, None);
            assert_ne!(one.q_params, f32_run.q_params, "{products:?}");
        }
    }
}
