//! The compound Gaussian (docs/algorithm.md, section 3) on hand-computed cases, and HIUSAC-1
//! against Monte Carlo.

use hiu_shared::nn::Rows;
use hiu_shared::policy::{Composition, PolicyBuffers, PolicyNet};
use hiu_shared::Rng;

#[test]
fn weighted_sum_matches_hand_computed_mean_and_variance() {
    // w = (0.25, 0.75), m = (1, -2), sigma = (2, 0.5):
    // m = 0.25 - 1.5 = -1.25; c = (0.5)^2 + (0.375)^2 = 0.25 + 0.140625.
    let (m, c) = Composition::WeightedSum.compose(&[0.25, 0.75], &[1.0, -2.0], &[2.0, 0.5]);
    assert!((m - -1.25f64).abs() < 1e-15);
    assert!((c - 0.390_625f64).abs() < 1e-15);
}

#[test]
fn product_matches_hand_computed_mean_and_variance() {
    // w = (1, 0.5), m = (1, -2), sigma = (2, 0.5): precisions w / sigma^2 = (0.25, 2),
    // c = 1 / 2.25, m = c (0.25 * 1 + 2 * -2) = -3.75 / 2.25.
    let (m, c) = Composition::Product.compose(&[1.0, 0.5], &[1.0, -2.0], &[2.0, 0.5]);
    assert!((c - 1.0f64 / 2.25).abs() < 1e-15);
    assert!((m - -3.75f64 / 2.25).abs() < 1e-15);
    // Equal weights and stds: the mean is the plain average, the variance sigma^2 / (sum w).
    let (m, c) = Composition::Product.compose(&[1.0, 1.0], &[3.0, -1.0], &[1.0, 1.0]);
    assert_eq!((m, c), (1.0, 0.5));
}

#[test]
fn activations_are_a_softmax_across_policies_or_a_sigmoid() {
    let mut w = [0.0f64; 3];
    Composition::WeightedSum.activate(&[0.0, 2f64.ln(), 0.0], &mut w);
    assert!(
        (w[0] - 0.25).abs() < 1e-15 && (w[1] - 0.5).abs() < 1e-15 && (w[2] - 0.25).abs() < 1e-15
    );
    Composition::Product.activate(&[0.0, 3f64.ln(), -3f64.ln()], &mut w);
    assert!(
        (w[0] - 0.5).abs() < 1e-15 && (w[1] - 0.75).abs() < 1e-15 && (w[2] - 0.25).abs() < 1e-15
    );
}

/// The network composes per action dimension with the softmax taken across policies: check
/// one forward pass entry by entry against the formulas, then sample the weighted sum.
#[test]
fn network_compound_matches_formulas_and_weighted_sum_monte_carlo() {
    let (obs_dim, action_dim, hidden, k) = (3, 2, 8, 2);
    let net = PolicyNet::new(
        obs_dim,
        action_dim,
        hidden,
        k,
        Some(Composition::WeightedSum),
    )
    .unwrap();
    let mut rng = Rng::new(3);
    let params: Vec<f64> = net.init(&mut rng).iter().map(|p: &f64| p * 3.0).collect();
    let obs = [0.3, -1.2, 0.8];
    let mut buf = PolicyBuffers::new(&net, 1);
    buf.zero_noise(1);
    net.forward(&params, Rows::dense(&obs, 1, obs_dim), &mut buf);
    let compound = net.behaviour_task();
    for i in 0..action_dim {
        let w: Vec<f64> = (0..k)
            .map(|kk| buf.activation[kk * action_dim + i])
            .collect();
        assert!(
            (w.iter().sum::<f64>() - 1.0).abs() < 1e-12,
            "softmax across policies"
        );
        let m: f64 = (0..k).map(|kk| w[kk] * buf.mean[kk][i]).sum();
        let c: f64 = (0..k).map(|kk| (w[kk] * buf.std[kk][i]).powi(2)).sum();
        assert!((buf.mean[compound][i] - m).abs() < 1e-12);
        assert!((buf.std[compound][i] - c.sqrt()).abs() < 1e-12);
        // Deterministic action with zero noise is tanh(mean) for every task.
        for j in 0..net.n_tasks() {
            assert!((buf.action[j][i] - buf.mean[j][i].tanh()).abs() < 1e-15);
        }

        // Monte Carlo: sum_k w_k x_k with independent x_k ~ N(m_k, sigma_k^2).
        let n = 400_000;
        let (mut sum, mut sum_sq) = (0.0, 0.0);
        for _ in 0..n {
            let x: f64 = (0..k)
                .map(|kk| w[kk] * (buf.mean[kk][i] + buf.std[kk][i] * rng.normal()))
                .sum();
            sum += x;
            sum_sq += x * x;
        }
        let mc_mean = sum / n as f64;
        let mc_var = sum_sq / n as f64 - mc_mean * mc_mean;
        let se_mean = (c / n as f64).sqrt();
        assert!(
            (mc_mean - m).abs() < 5.0 * se_mean,
            "dim {i}: MC mean {mc_mean} vs {m}"
        );
        assert!(
            (mc_var / c - 1.0).abs() < 0.01,
            "dim {i}: MC variance {mc_var} vs {c}"
        );
    }
}

#[test]
fn compound_log_prob_is_the_squashed_gaussian_density() {
    // With one draw eps, log pi = sum_i [log N(u_i; m_i, sigma_i) - ln(1 - tanh(u_i)^2 + 1e-6)].
    let net = PolicyNet::new(2, 2, 4, 2, Some(Composition::Product)).unwrap();
    let params: Vec<f64> = net.init(&mut Rng::new(9));
    let mut buf = PolicyBuffers::new(&net, 1);
    buf.eps.copy_from_slice(&[0.7, -1.3]);
    net.forward(&params, Rows::dense(&[1.0, -0.5], 1, 2), &mut buf);
    for j in 0..net.n_tasks() {
        let mut expected = 0.0;
        for i in 0..2 {
            let (m, s) = (buf.mean[j][i], buf.std[j][i]);
            let u = m + s * buf.eps[i];
            let gauss =
                -0.5 * ((u - m) / s).powi(2) - s.ln() - 0.5 * (2.0 * std::f64::consts::PI).ln();
            expected += gauss - (1.0 - u.tanh().powi(2) + 1e-6).ln();
        }
        // 1e-9: the textbook 1 - tanh(u)^2 above keeps fewer digits than the library's form.
        assert!(
            (buf.log_prob[j][0] - expected).abs() < 1e-9,
            "task {j}: {} vs {expected}",
            buf.log_prob[j][0]
        );
    }
}

#[test]
fn sac_policy_has_one_task_and_inconsistent_shapes_are_refused() {
    let net = PolicyNet::new(2, 2, 4, 0, None).unwrap();
    assert_eq!(
        (net.n_tasks(), net.behaviour_task(), net.n_composable()),
        (1, 0, 0)
    );
    assert!(PolicyNet::new(2, 2, 4, 2, None).is_err());
    assert!(PolicyNet::new(2, 2, 4, 0, Some(Composition::Product)).is_err());
    assert!(PolicyNet::new(0, 2, 4, 0, None).is_err());
}
