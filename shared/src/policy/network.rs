//! The hierarchical policy (docs/algorithm.md, section 2) and its hand-derived backward pass.
//!
//! Layout: a shared trunk `Linear(O -> H) + ReLU`; K composable heads, each
//! `Linear(H->H)+ReLU, Linear(H->H)+ReLU, Linear(H -> 2A)` giving [mean | log_std]; and an
//! activation head of the same shape ending in `Linear(H -> K A)`. The SAC baseline is the same
//! network with one Gaussian head and no activation head.

use super::{log_prob_grads, tanh_gaussian_log_prob, Composition, PolicyBuffers, MAX_COMPOSABLE};
use crate::nn::{init_trunk_and_heads, InputGrad, Linear, MlpHead, ParamLayout, Rows, RowsMut};
use crate::{Real, Rng};

/// log_std is clamped to [ln 0.001, 2], with zero gradient outside (docs/algorithm.md, section 2).
pub const LOG_STD_MIN: f64 = -6.907_755_278_982_137;
pub const LOG_STD_MAX: f64 = 2.0;
/// The compound sigma is clamped to [0.001, e^2] (docs/algorithm.md, section 3).
const COMPOUND_STD_MIN: f64 = 0.001;
const COMPOUND_STD_MAX: f64 = 7.389_056_098_930_65;

#[derive(Clone, Debug)]
pub struct PolicyNet {
    pub obs_dim: usize,
    pub action_dim: usize,
    pub hidden: usize,
    /// `None` for the SAC baseline: one Gaussian head, which is then also the behaviour policy.
    pub composition: Option<Composition>,
    trunk: Linear,
    /// The Gaussian heads, then the activation head when there is a composition.
    heads: Vec<MlpHead>,
    n_gaussian: usize,
    n_params: usize,
}

impl PolicyNet {
    /// A hierarchical policy with `n_composable` heads composed by `composition`, or, with
    /// `(0, None)`, the single-Gaussian SAC policy.
    pub fn new(
        obs_dim: usize,
        action_dim: usize,
        hidden: usize,
        n_composable: usize,
        composition: Option<Composition>,
    ) -> Result<Self, String> {
        if obs_dim == 0 || action_dim == 0 || hidden == 0 {
            return Err(format!("policy dims must be positive (obs {obs_dim}, action {action_dim}, hidden {hidden})"));
        }
        let n_gaussian = match (composition, n_composable) {
            (None, 0) => 1,
            (None, k) => return Err(format!("{k} composable policies need a composition")),
            (Some(_), 0) => return Err("a composition needs at least one composable policy".into()),
            (Some(_), k) if k > MAX_COMPOSABLE => {
                return Err(format!(
                    "{k} composable policies exceed the supported {MAX_COMPOSABLE}"
                ))
            }
            (Some(_), k) => k,
        };
        let mut layout = ParamLayout::new();
        let trunk = layout.linear(obs_dim, hidden);
        let mut heads: Vec<MlpHead> = (0..n_gaussian)
            .map(|_| MlpHead::new(&mut layout, hidden, hidden, 2 * action_dim))
            .collect();
        if composition.is_some() {
            heads.push(MlpHead::new(
                &mut layout,
                hidden,
                hidden,
                n_composable * action_dim,
            ));
        }
        Ok(PolicyNet {
            obs_dim,
            action_dim,
            hidden,
            composition,
            trunk,
            heads,
            n_gaussian,
            n_params: layout.len(),
        })
    }

    pub fn n_params(&self) -> usize {
        self.n_params
    }

    /// K (0 for SAC).
    pub fn n_composable(&self) -> usize {
        if self.composition.is_some() {
            self.n_gaussian
        } else {
            0
        }
    }

    /// Policies this network holds: K composable plus the compound, or 1 for SAC.
    pub fn n_tasks(&self) -> usize {
        self.n_gaussian + self.composition.is_some() as usize
    }

    /// The task whose policy acts: the compound policy (or SAC's only policy), always the last.
    pub fn behaviour_task(&self) -> usize {
        self.n_tasks() - 1
    }

    /// The Gaussian heads, then the activation head when there is a composition.
    pub fn heads(&self) -> &[MlpHead] {
        &self.heads
    }

    /// Every layer: the trunk, then each head's.
    pub fn layers(&self) -> impl Iterator<Item = Linear> + Clone + '_ {
        std::iter::once(self.trunk).chain(self.heads.iter().flat_map(MlpHead::layers))
    }

    /// Fresh parameters: Xavier-uniform (gain sqrt 2 hidden, 1 output), zero biases.
    pub fn init<R: Real>(&self, rng: &mut Rng) -> Vec<R> {
        init_trunk_and_heads(&self.trunk, &self.heads, self.n_params, rng)
    }

    /// Computes every task's mean, std, sampled action `tanh(mean + std eps)` and its
    /// log-probability for `obs` (rows x O), using the noise already in `buf.eps`.
    pub fn forward<R: Real>(&self, params: &[R], obs: Rows<'_, R>, buf: &mut PolicyBuffers<R>) {
        self.forward_heads(params, obs, buf);
        self.compose(buf);
        self.sample(buf);
    }

    /// Forward stage 1: trunk and heads; composable means and clamped stds.
    pub fn forward_heads<R: Real>(
        &self,
        params: &[R],
        obs: Rows<'_, R>,
        buf: &mut PolicyBuffers<R>,
    ) {
        let rows = obs.rows();
        assert!(
            rows <= buf.capacity,
            "batch of {rows} exceeds buffer capacity {}",
            buf.capacity
        );
        buf.rows = rows;
        let (a_dim, h) = (self.action_dim, self.hidden);
        self.trunk.forward(
            params,
            obs,
            RowsMut::dense(&mut buf.trunk[..rows * h], rows, h),
            true,
        );
        for (i, head) in self.heads.iter().enumerate() {
            let out_dim = head.out.outputs;
            head.forward(
                params,
                Rows::dense(&buf.trunk[..rows * h], rows, h),
                RowsMut::dense(&mut buf.hidden1[i][..rows * h], rows, h),
                RowsMut::dense(&mut buf.hidden2[i][..rows * h], rows, h),
                RowsMut::dense(&mut buf.head_out[i][..rows * out_dim], rows, out_dim),
            );
        }
        let (ls_min, ls_max) = (R::lit(LOG_STD_MIN), R::lit(LOG_STD_MAX));
        for k in 0..self.n_gaussian {
            let out = &buf.head_out[k];
            for r in 0..rows {
                for i in 0..a_dim {
                    buf.mean[k][r * a_dim + i] = out[r * 2 * a_dim + i];
                    let log_std = out[r * 2 * a_dim + a_dim + i].max(ls_min).min(ls_max);
                    buf.std[k][r * a_dim + i] = log_std.exp();
                }
            }
        }
    }

    /// Forward stage 2: the compound Gaussian from the activations and the composable means
    /// and stds in `buf` (constants for the gradient, docs/algorithm.md, section 3). Nothing to do
    /// for SAC.
    // k indexes the composable policies across activations, means and stds, as in eq. 1-2.
    #[allow(clippy::needless_range_loop)]
    pub fn compose<R: Real>(&self, buf: &mut PolicyBuffers<R>) {
        let Some(composition) = self.composition else {
            return;
        };
        let (rows, a_dim, k_count) = (buf.rows, self.action_dim, self.n_gaussian);
        let compound = k_count;
        let (mut logits, mut w) = ([R::zero(); MAX_COMPOSABLE], [R::zero(); MAX_COMPOSABLE]);
        let (mut means, mut stds) = ([R::zero(); MAX_COMPOSABLE], [R::zero(); MAX_COMPOSABLE]);
        for r in 0..rows {
            for i in 0..a_dim {
                for k in 0..k_count {
                    logits[k] = buf.head_out[compound][r * k_count * a_dim + k * a_dim + i];
                    means[k] = buf.mean[k][r * a_dim + i];
                    stds[k] = buf.std[k][r * a_dim + i];
                }
                composition.activate(&logits[..k_count], &mut w[..k_count]);
                let (m, c) =
                    composition.compose(&w[..k_count], &means[..k_count], &stds[..k_count]);
                for k in 0..k_count {
                    buf.activation[r * k_count * a_dim + k * a_dim + i] = w[k];
                }
                buf.mean[compound][r * a_dim + i] = m;
                buf.variance[r * a_dim + i] = c;
                buf.std[compound][r * a_dim + i] = c
                    .sqrt()
                    .max(R::lit(COMPOUND_STD_MIN))
                    .min(R::lit(COMPOUND_STD_MAX));
            }
        }
    }

    /// Forward stage 3: reparameterised samples with the one shared noise draw, and their
    /// log-probabilities, for every task.
    pub fn sample<R: Real>(&self, buf: &mut PolicyBuffers<R>) {
        let (rows, a_dim) = (buf.rows, self.action_dim);
        for j in 0..self.n_tasks() {
            for r in 0..rows {
                let mut log_prob = R::zero();
                for i in 0..a_dim {
                    let x = r * a_dim + i;
                    let (eps, sigma) = (buf.eps[x], buf.std[j][x]);
                    let u = buf.mean[j][x] + sigma * eps;
                    buf.action[j][x] = u.tanh();
                    log_prob = log_prob + tanh_gaussian_log_prob(eps, sigma, u);
                }
                buf.log_prob[j][r] = log_prob;
            }
        }
    }

    /// Backpropagates `buf.d_action` and `buf.d_log_prob` (set by the caller) through the last
    /// `forward` on `obs`, writing the parameter gradient into `grads` (overwritten).
    ///
    /// Because the composition treats composable means and stds as constants, the compound
    /// task's gradient reaches only the activation head and the trunk, and composable task k's
    /// only head k and the trunk (docs/algorithm.md, section 5, step 3).
    pub fn backward<R: Real>(
        &self,
        params: &[R],
        obs: Rows<'_, R>,
        buf: &mut PolicyBuffers<R>,
        grads: &mut [R],
    ) {
        let rows = buf.rows;
        assert_eq!(
            obs.rows(),
            rows,
            "backward must see the observations of the forward pass"
        );
        self.composable_head_grads(buf);
        if let Some(composition) = self.composition {
            self.compound_head_grads(composition, buf);
        }
        let h = self.hidden;

        // Heads, then the trunk they share.
        for (i, head) in self.heads.iter().enumerate() {
            let out_dim = head.out.outputs;
            head.backward(
                params,
                Rows::dense(&buf.trunk[..rows * h], rows, h),
                Rows::dense(&buf.hidden1[i][..rows * h], rows, h),
                Rows::dense(&buf.hidden2[i][..rows * h], rows, h),
                Rows::dense(&buf.d_head_out[i][..rows * out_dim], rows, out_dim),
                RowsMut::dense(&mut buf.d_hidden1[..rows * h], rows, h),
                RowsMut::dense(&mut buf.d_hidden2[..rows * h], rows, h),
                Some(grads),
                Some(InputGrad {
                    dx: RowsMut::dense(&mut buf.d_trunk[..rows * h], rows, h),
                    accumulate: i > 0,
                    through_input_relu: true,
                }),
            );
        }
        self.trunk
            .backward_params(obs, Rows::dense(&buf.d_trunk[..rows * h], rows, h), grads);
    }

    /// Composable heads' output gradients: d mean, and d log_std = d sigma * sigma inside the
    /// clamp.
    fn composable_head_grads<R: Real>(&self, buf: &mut PolicyBuffers<R>) {
        let (rows, a_dim) = (buf.rows, self.action_dim);
        let (ls_min, ls_max) = (R::lit(LOG_STD_MIN), R::lit(LOG_STD_MAX));

        for k in 0..self.n_gaussian {
            for r in 0..rows {
                let d_log_prob = buf.d_log_prob[k][r];
                for i in 0..a_dim {
                    let x = r * a_dim + i;
                    let (d_mean, d_std) = gaussian_grads(buf, k, x, d_log_prob);
                    let raw_log_std = buf.head_out[k][r * 2 * a_dim + a_dim + i];
                    let inside = raw_log_std >= ls_min && raw_log_std <= ls_max;
                    buf.d_head_out[k][r * 2 * a_dim + i] = d_mean;
                    buf.d_head_out[k][r * 2 * a_dim + a_dim + i] = if inside {
                        d_std * buf.std[k][x]
                    } else {
                        R::zero()
                    };
                }
            }
        }
    }

    /// The compound head's output gradients: d mean and d variance -> d activations ->
    /// d logits.
    // k indexes the composable policies across several arrays at once.
    #[allow(clippy::needless_range_loop)]
    fn compound_head_grads<R: Real>(&self, composition: Composition, buf: &mut PolicyBuffers<R>) {
        let (rows, a_dim) = (buf.rows, self.action_dim);
        let k_count = self.n_gaussian;
        let compound = k_count;
        let (mut w, mut d_w, mut d_logits) = (
            [R::zero(); MAX_COMPOSABLE],
            [R::zero(); MAX_COMPOSABLE],
            [R::zero(); MAX_COMPOSABLE],
        );
        let (mut means, mut stds) = ([R::zero(); MAX_COMPOSABLE], [R::zero(); MAX_COMPOSABLE]);
        for r in 0..rows {
            let d_log_prob = buf.d_log_prob[compound][r];
            for i in 0..a_dim {
                let x = r * a_dim + i;
                let (d_mean, d_std) = gaussian_grads(buf, compound, x, d_log_prob);
                let c = buf.variance[x];
                let root = c.sqrt();
                let inside = root >= R::lit(COMPOUND_STD_MIN) && root <= R::lit(COMPOUND_STD_MAX);
                let d_c = if inside {
                    d_std / (R::lit(2.0) * root)
                } else {
                    R::zero()
                };
                for k in 0..k_count {
                    w[k] = buf.activation[r * k_count * a_dim + k * a_dim + i];
                    means[k] = buf.mean[k][x];
                    stds[k] = buf.std[k][x];
                }
                composition.compose_backward(
                    &w[..k_count],
                    &means[..k_count],
                    &stds[..k_count],
                    buf.mean[compound][x],
                    c,
                    d_mean,
                    d_c,
                    &mut d_w[..k_count],
                );
                composition.activate_backward(
                    &w[..k_count],
                    &d_w[..k_count],
                    &mut d_logits[..k_count],
                );
                for k in 0..k_count {
                    buf.d_head_out[compound][r * k_count * a_dim + k * a_dim + i] = d_logits[k];
                }
            }
        }
    }
}

/// Task `task`'s gradient of its action (`d_action`) and log-probability (`d_log_prob`) at
/// action entry `x`, with respect to its Gaussian's mean and std.
fn gaussian_grads<R: Real>(buf: &PolicyBuffers<R>, task: usize, x: usize, d_log_prob: R) -> (R, R) {
    let (eps, sigma) = (buf.eps[x], buf.std[task][x]);
    let u = buf.mean[task][x] + sigma * eps;
    log_prob_grads(eps, sigma, u, buf.d_action[task][x], d_log_prob)
}

/// Buffers sized for `net` (here, beside the shapes they mirror).
impl<R: Real> PolicyBuffers<R> {
    /// Scratch and outputs for up to `capacity` rows of `net`.
    pub fn new(net: &PolicyNet, capacity: usize) -> Self {
        let a = net.action_dim;
        let h = net.hidden;
        let tasks = net.n_tasks();
        let per_task = |len: usize| vec![vec![R::zero(); capacity * len]; tasks];
        let head_out: Vec<Vec<R>> = net
            .heads()
            .iter()
            .map(|head| vec![R::zero(); capacity * head.out.outputs])
            .collect();
        let per_head = || vec![vec![R::zero(); capacity * h]; net.heads().len()];
        PolicyBuffers {
            capacity,
            rows: 0,
            action_dim: a,
            eps: vec![R::zero(); capacity * a],
            mean: per_task(a),
            std: per_task(a),
            action: per_task(a),
            log_prob: per_task(1),
            d_action: per_task(a),
            d_log_prob: per_task(1),
            activation: vec![
                R::zero();
                if net.composition.is_some() {
                    capacity * net.n_composable() * a
                } else {
                    0
                }
            ],
            variance: vec![R::zero(); capacity * a],
            trunk: vec![R::zero(); capacity * h],
            hidden1: per_head(),
            hidden2: per_head(),
            d_head_out: head_out.clone(),
            head_out,
            d_trunk: vec![R::zero(); capacity * h],
            d_hidden1: vec![R::zero(); capacity * h],
            d_hidden2: vec![R::zero(); capacity * h],
        }
    }
}
