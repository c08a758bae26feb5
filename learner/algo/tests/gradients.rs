//! Every hand-derived gradient against central finite differences, in f64 (docs/algorithm.md,
//! sections 3-5).

use hiu_algo::{Batch, HiuSac};
use hiu_config::Hyper;
use hiu_shared::nn::Rows;
use hiu_shared::policy::{Composition, PolicyNet};
use hiu_shared::Rng;

const OBS: usize = 3;
const ACT: usize = 2;
const HIDDEN: usize = 6;
const ROWS: usize = 5;
/// Central-difference step: small enough that the O(h^2) truncation is ~1e-9 relative, large
/// enough that rounding in losses of size ~100 stays ~1e-10 absolute.
const STEP: f64 = 1e-4;
/// Below this absolute difference the finite difference itself is not resolved.
const ABS_FLOOR: f64 = 1e-9;

fn random_batch(n_tasks: usize, rng: &mut Rng) -> Batch<f64> {
    let mut batch = Batch::new(ROWS, OBS, ACT, n_tasks);
    batch.obs.iter_mut().for_each(|x| *x = rng.normal());
    batch.next_obs.iter_mut().for_each(|x| *x = rng.normal());
    batch
        .action
        .iter_mut()
        .for_each(|x| *x = rng.uniform_in(-0.95, 0.95));
    batch.reward.iter_mut().for_each(|x| *x = rng.normal());
    batch
        .done
        .iter_mut()
        .for_each(|x| *x = if rng.uniform() < 0.3 { 1.0 } else { 0.0 });
    batch
}

/// An agent with non-trivial temperatures, larger-than-init weights (so tanh saturates in
/// places), biases off zero, and some log-stds pushed past both ends of the clamp.
fn agent(composition: Option<Composition>, seed: u64) -> (HiuSac<f64>, Batch<f64>) {
    agent_of(composition, if composition.is_some() { 2 } else { 0 }, seed)
}

/// As `agent`, with `k` composable policies (0 without a composition).
fn agent_of(composition: Option<Composition>, k: usize, seed: u64) -> (HiuSac<f64>, Batch<f64>) {
    let mut rng = Rng::new(seed);
    let policy = PolicyNet::new(OBS, ACT, HIDDEN, k, composition).unwrap();
    let mut agent = HiuSac::<f64>::new(policy, ROWS, Hyper::default(), &mut rng);
    // Biases start at zero: a row whose trunk units are all off would put every head's first
    // pre-activations exactly on the ReLU's kink, where a central difference halves the slope.
    agent
        .policy_params
        .iter_mut()
        .for_each(|p| *p = 2.5 * *p + 0.05 * rng.normal());
    for q in agent.q_params.iter_mut() {
        q.iter_mut().for_each(|p| *p += 0.05 * rng.normal());
    }
    for (j, l) in agent.log_alpha.iter_mut().enumerate() {
        *l = -0.4 + 0.3 * j as f64;
    }
    let heads = agent.policy.heads().to_vec();
    // Head 0: log_std of action 0 far above 2 (clamped high); head 1 (if any): action 1 far
    // below ln 0.001 (clamped low).
    heads[0].out.bias_mut(&mut agent.policy_params)[ACT] = 1e4;
    // Head 0, action 1: log_std 0.5 in every row, inside the clamp.
    let out = heads[0].out;
    for i in 0..out.inputs {
        out.weights_mut(&mut agent.policy_params)[i * out.outputs + ACT + 1] = 0.0;
    }
    out.bias_mut(&mut agent.policy_params)[ACT + 1] = 0.5;
    if k >= 2 {
        heads[1].out.bias_mut(&mut agent.policy_params)[ACT + 1] = -1e4;
    }
    let batch = random_batch(agent.n_tasks(), &mut rng);
    agent.sample_actions(&batch);
    (agent, batch)
}

/// Asserts |analytic - numeric| <= 1e-4 max(|analytic|, |numeric|) + ABS_FLOOR elementwise,
/// and that most of the gradient is not zero (so the check cannot pass vacuously).
fn assert_gradients_match(what: &str, analytic: &[f64], numeric: &[f64]) {
    assert_eq!(analytic.len(), numeric.len());
    let mut worst = (0.0, 0);
    for (i, (&a, &n)) in analytic.iter().zip(numeric).enumerate() {
        let scale = a.abs().max(n.abs());
        let err = if scale < 1e-6 {
            0.0
        } else {
            (a - n).abs() / scale
        };
        assert!(
            (a - n).abs() <= 1e-4 * scale + ABS_FLOOR,
            "{what}: parameter {i}: analytic {a:e} vs finite difference {n:e} (relative error {err:e})"
        );
        if err > worst.0 {
            worst = (err, i);
        }
    }
    let nonzero = analytic.iter().filter(|g| g.abs() > 1e-8).count();
    assert!(
        nonzero > analytic.len() / 2,
        "{what}: only {nonzero} of {} gradients are non-zero",
        analytic.len()
    );
    eprintln!(
        "{what}: {} parameters, worst relative error {:.2e} at {}",
        analytic.len(),
        worst.0,
        worst.1
    );
}

fn central_difference(params: &mut [f64], i: usize, mut loss: impl FnMut(&[f64]) -> f64) -> f64 {
    let saved = params[i];
    params[i] = saved + STEP;
    let up = loss(params);
    params[i] = saved - STEP;
    let down = loss(params);
    params[i] = saved;
    (up - down) / (2.0 * STEP)
}

/// The policy forward on s in which the composition reads the composable means and stds of
/// the unperturbed parameters (`frozen`): the finite-difference image of the composition's detach
/// (docs/algorithm.md, section 3). The composable tasks themselves still see their live values.
fn forward_with_detached_composition(
    agent: &mut HiuSac<f64>,
    batch: &Batch<f64>,
    frozen: &[Frozen; 2],
) {
    let policy = agent.policy.clone();
    for (h, rows) in agent.halves(ROWS).into_iter().enumerate() {
        let obs = Rows::dense(
            &batch.obs[rows.start * OBS..rows.end * OBS],
            rows.len(),
            OBS,
        );
        let buf = &mut agent.pi_now[h];
        policy.forward_heads(&agent.policy_params, obs, buf);
        let live = (buf.mean.clone(), buf.std.clone());
        for k in 0..policy.n_composable() {
            buf.mean[k].copy_from_slice(&frozen[h].0[k]);
            buf.std[k].copy_from_slice(&frozen[h].1[k]);
        }
        policy.compose(buf);
        for k in 0..policy.n_composable() {
            buf.mean[k].copy_from_slice(&live.0[k]);
            buf.std[k].copy_from_slice(&live.1[k]);
        }
        policy.sample(buf);
    }
}

/// The composable means and stds of one half-batch, per task.
type Frozen = (Vec<Vec<f64>>, Vec<Vec<f64>>);

fn check_policy_gradient(composition: Option<Composition>, seed: u64) {
    check_policy_gradient_of(composition, if composition.is_some() { 2 } else { 0 }, seed)
}

fn check_policy_gradient_of(composition: Option<Composition>, k: usize, seed: u64) {
    let (mut agent, batch) = agent_of(composition, k, seed);
    agent.actor_loss(&batch, true);
    let analytic = agent.policy_grads.clone();
    let mut params = agent.policy_params.clone();
    // The composable means and stds as the compound policy saw them at the unperturbed point.
    let frozen = agent.pi_now.clone().map(|pi| (pi.mean, pi.std));
    let numeric: Vec<f64> = (0..params.len())
        .map(|i| {
            central_difference(&mut params, i, |p| {
                agent.policy_params.copy_from_slice(p);
                forward_with_detached_composition(&mut agent, &batch, &frozen);
                agent.actor_loss(&batch, false)
            })
        })
        .collect();
    assert_gradients_match(&format!("policy {composition:?}"), &analytic, &numeric);

    // The clamped log-std entries have exactly zero gradient, in every row.
    let heads = agent.policy.heads().to_vec();
    let clamped_bias = |head: usize, output: usize| {
        let out = heads[head].out;
        out.offset + out.inputs * out.outputs + output
    };
    assert_eq!(
        analytic[clamped_bias(0, ACT)],
        0.0,
        "log_std clamped at the top passes gradient"
    );
    if composition.is_some() {
        assert_eq!(
            analytic[clamped_bias(1, ACT + 1)],
            0.0,
            "log_std clamped at the bottom passes gradient"
        );
    }
    // ... while one held inside the clamp does not.
    assert_ne!(analytic[clamped_bias(0, ACT + 1)], 0.0);
}

#[test]
fn policy_gradient_hiusac1_matches_finite_differences() {
    check_policy_gradient(Some(Composition::WeightedSum), 11);
}

#[test]
fn policy_gradient_hiusac2_matches_finite_differences() {
    check_policy_gradient(Some(Composition::Product), 12);
}

/// K = 4 (navigation2d-4's composable tasks): four composable heads and five critics' heads.
#[test]
fn policy_and_q_gradients_match_finite_differences_at_k_4() {
    check_policy_gradient_of(Some(Composition::WeightedSum), 4, 11);
    check_policy_gradient_of(Some(Composition::Product), 4, 11);
    let (mut agent, batch) = agent_of(Some(Composition::Product), 4, 11);
    assert_eq!(agent.n_tasks(), 5);
    agent.compute_soft_targets(&batch);
    agent.critic_loss(0, &batch, true);
    let analytic = agent.q_grads[0].clone();
    let mut params = agent.q_params[0].clone();
    let numeric: Vec<f64> = (0..params.len())
        .map(|i| {
            central_difference(&mut params, i, |p| {
                agent.q_params[0].copy_from_slice(p);
                agent.critic_loss(0, &batch, false)
            })
        })
        .collect();
    assert_gradients_match("Q1 at K = 4", &analytic, &numeric);
}

#[test]
fn policy_gradient_sac_matches_finite_differences() {
    check_policy_gradient(None, 13);
}

#[test]
fn both_q_net_gradients_match_finite_differences() {
    for composition in [
        Some(Composition::WeightedSum),
        Some(Composition::Product),
        None,
    ] {
        let (mut agent, batch) = agent(composition, 21);
        agent.compute_soft_targets(&batch);
        for net in 0..2 {
            agent.critic_loss(net, &batch, true);
            let analytic = agent.q_grads[net].clone();
            let mut params = agent.q_params[net].clone();
            let numeric: Vec<f64> = (0..params.len())
                .map(|i| {
                    central_difference(&mut params, i, |p| {
                        agent.q_params[net].copy_from_slice(p);
                        agent.critic_loss(net, &batch, false)
                    })
                })
                .collect();
            assert_gradients_match(
                &format!("Q{} {composition:?}", net + 1),
                &analytic,
                &numeric,
            );
        }
    }
}

#[test]
fn temperature_gradient_matches_finite_differences() {
    let (mut agent, _) = agent(Some(Composition::Product), 31);
    agent.temperature_loss();
    let analytic = agent.alpha_grads.clone();
    let mut log_alpha = agent.log_alpha.clone();
    let numeric: Vec<f64> = (0..log_alpha.len())
        .map(|i| {
            central_difference(&mut log_alpha, i, |l| {
                agent.log_alpha.copy_from_slice(l);
                agent.temperature_loss()
            })
        })
        .collect();
    assert_gradients_match("temperature", &analytic, &numeric);
}

#[test]
fn compound_term_trains_only_the_activation_head_and_trunk() {
    for composition in [Composition::WeightedSum, Composition::Product] {
        let (mut agent, batch) = agent(Some(composition), 41);
        agent.actor_loss(&batch, true);
        // Recompute with only the compound task's loss by zeroing the composable temperatures'
        // effect: run the policy backward with composable gradients set to zero.
        let policy = agent.policy.clone();
        let mut buffers = hiu_shared::policy::PolicyBuffers::new(&policy, ROWS);
        buffers.sample_noise(&mut Rng::new(5), ROWS);
        let obs = hiu_shared::nn::Rows::dense(&batch.obs, ROWS, OBS);
        policy.forward(&agent.policy_params, obs, &mut buffers);
        let compound = policy.behaviour_task();
        for j in 0..policy.n_tasks() {
            let on = if j == compound { 1.0 } else { 0.0 };
            buffers.d_action[j].iter_mut().for_each(|d| *d = on * 0.3);
            buffers.d_log_prob[j].iter_mut().for_each(|d| *d = on * 0.2);
        }
        let mut grads = vec![0.0; policy.n_params()];
        policy.backward(&agent.policy_params, obs, &mut buffers, &mut grads);
        let heads = policy.heads();
        let head_range =
            |i: usize| heads[i].hidden1.offset..heads[i].out.offset + heads[i].out.len();
        for k in 0..2 {
            assert!(
                grads[head_range(k)].iter().all(|&g| g == 0.0),
                "compound loss reached composable head {k}"
            );
        }
        assert!(
            grads[head_range(2)].iter().any(|&g| g != 0.0),
            "compound loss missed the activation head"
        );
        assert!(
            grads[..heads[0].hidden1.offset].iter().any(|&g| g != 0.0),
            "compound loss missed the trunk"
        );
    }
}
