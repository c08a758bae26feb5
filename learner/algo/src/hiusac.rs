//! One HIU-SAC gradient step (docs/algorithm.md, section 5), in the order of the paper's
//! Algorithm 1.
//!
//! Tasks j = 0..T-1 are the K composable tasks then the compound task (T = K + 1); the SAC
//! baseline is the same code with T = 1. `alpha_j = exp(log_alpha_j)`, B rows per batch.
//!
//! ```text
//! 1. a_j ~ pi_j(.|s), a'_j ~ pi_j(.|s')      one noise draw for all j, per batch
//! 2. y_j = r_j + (1 - d_j) gamma (min_i Qbar_i,j(s', a'_j) - alpha_j log pi_j(a'_j|s'))
//!    L_Q = sum_i sum_j 1/2 mean_b (Q_i,j(s, a) - y_j)^2          Adam step on Q1, Q2
//! 3. L_pi = sum_j mean_b (alpha_j log pi_j(a_j|s) - Q1_j(s, a_j))  one joint Adam step
//! 4. L_alpha = -sum_j log alpha_j mean_b (log pi_j(a_j|s) + Hbar_j) Adam step, then clamp
//! 5. Qbar_i <- tau Q_i + (1 - tau) Qbar_i                      (inside step 2, see critic_step)
//! ```
//!
//! Every buffer is allocated in `new`; a step allocates nothing. The two Q nets are
//! independent work, so their forward and backward passes run side by side on two cores.

use hiu_shared::nn::bf16::{Bf16Kernel, Bf16Products, PackedWeights};
use hiu_shared::nn::{FlushSubnormals, Rows, Transpose};
use hiu_shared::policy::{PolicyBuffers, PolicyNet};
use hiu_shared::{Real, Rng};

use crate::adam::Adam;
use crate::batch::Batch;
use crate::lanes::Lanes;
use crate::losses::{actor_half_loss, critic_loss, polyak};
use crate::packing::{pack_shared, registered};
use crate::prefix::ComposablePrefix;
use crate::qnet::{HeadInput, QBuffers, QNet};
use hiu_config::Hyper;

/// What the last step measured, for the progress log.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct UpdateStats {
    pub q_loss: f64,
    pub policy_loss: f64,
    pub alpha_loss: f64,
    /// Per task, -mean_b log pi_j(a_j|s): the entropy estimate the temperature chases.
    pub entropy: Vec<f64>,
}

pub struct HiuSac<R: Real> {
    pub hyper: Hyper,
    pub batch_size: usize,
    pub policy: PolicyNet,
    pub policy_params: Vec<R>,
    pub policy_grads: Vec<R>,
    /// Each half-batch's share of `policy_grads`.
    policy_grads_half: [Vec<R>; 2],
    pub policy_adam: Adam<R>,
    pub q: QNet,
    pub q_params: [Vec<R>; 2],
    pub q_target: [Vec<R>; 2],
    pub q_grads: [Vec<R>; 2],
    pub q_adam: [Adam<R>; 2],
    pub log_alpha: Vec<R>,
    pub alpha_grads: Vec<R>,
    pub alpha_adam: Adam<R>,
    /// Noise for the reparameterised samples.
    pub rng: Rng,
    pub stats: UpdateStats,
    /// Policy on the two row halves of s (with gradient; public so gradient checks can stage
    /// its forward pass) and of s' (for the targets). See `halves`.
    pub pi_now: [PolicyBuffers<R>; 2],
    pi_next: [PolicyBuffers<R>; 2],
    /// Q1 and Q2 at the replayed (s, a).
    critic: [QBuffers<R>; 2],
    /// Q at (s', a'_j) for the targets, then Q1 at (s, a_j) for the actor.
    per_task: [QBuffers<R>; 2],
    /// y, B x T.
    soft_target: Vec<R>,
    /// Where the two halves of each parallel phase run.
    lanes: Lanes,
    /// The bf16 kernel of the networks' products in `update` (None: f32).
    products: Option<Bf16Kernel>,
    /// With `products`: the weights the policy's passes, then the actor loss, share, packed
    /// in the phase that reads them (two halves, one per lane).
    packed: [PackedWeights; 2],
    /// The leading parameters that no step changes (reused, frozen composable tasks; none
    /// by default).
    pub(crate) frozen: ComposablePrefix,
}

impl<R: Real> HiuSac<R> {
    /// The bytes of the gradient step's buffers per batch row, the batch itself included:
    /// every one of them grows linearly with the batch, so `new` for `batch_size` rows
    /// allocates this times `batch_size` beside the parameters and their optimiser state.
    /// Measured on the buffers `new` makes, built for one row.
    pub fn bytes_per_batch_row(policy: &PolicyNet) -> usize {
        let q = QNet::for_policy(policy).buffers::<R>(1).floats();
        let pi = PolicyBuffers::<R>::new(policy, 1).floats();
        let t = policy.n_tasks();
        let batch = Batch::<R>::new(1, policy.obs_dim, policy.action_dim, t).floats();
        // `critic` and `per_task` hold two Q passes each; `pi_now` and `pi_next` two policy
        // passes of half the batch each; `soft_target` one value per task.
        (4 * q + 2 * pi + t + batch) * std::mem::size_of::<R>()
    }

    /// Builds the nets of docs/algorithm.md, section 2, for `policy` (its tasks fix the Q heads)
    /// with fresh parameters drawn from `rng`; target nets start as copies.
    pub fn new(policy: PolicyNet, batch_size: usize, hyper: Hyper, rng: &mut Rng) -> Self {
        let t = policy.n_tasks();
        let q = QNet::for_policy(&policy);
        let policy_params = policy.init(rng);
        let q_params = [q.init(rng), q.init(rng)];
        let buffers = |net: &QNet| [net.buffers(batch_size), net.buffers(batch_size)];
        let half_buffers = || PolicyBuffers::new(&policy, batch_size.div_ceil(2));
        HiuSac {
            batch_size,
            policy_grads: vec![R::zero(); policy.n_params()],
            policy_grads_half: [
                vec![R::zero(); policy.n_params()],
                vec![R::zero(); policy.n_params()],
            ],
            policy_adam: Adam::new(policy.n_params(), hyper.lr_policy, hyper.weight_decay),
            q_target: q_params.clone(),
            q_grads: [vec![R::zero(); q.n_params()], vec![R::zero(); q.n_params()]],
            q_adam: [
                Adam::new(q.n_params(), hyper.lr_q, hyper.weight_decay),
                Adam::new(q.n_params(), hyper.lr_q, hyper.weight_decay),
            ],
            log_alpha: vec![R::lit(hyper.log_alpha_init); t],
            alpha_grads: vec![R::zero(); t],
            alpha_adam: Adam::new(t, hyper.lr_alpha, 0.0),
            rng: rng.fork(),
            stats: UpdateStats {
                entropy: vec![0.0; t],
                ..UpdateStats::default()
            },
            pi_now: [half_buffers(), half_buffers()],
            pi_next: [half_buffers(), half_buffers()],
            critic: buffers(&q),
            per_task: buffers(&q),
            soft_target: vec![R::zero(); batch_size * t],
            lanes: Lanes::new(1),
            products: None,
            packed: [PackedWeights::new(), PackedWeights::new()],
            frozen: ComposablePrefix::default(),
            policy_params,
            q_params,
            hyper,
            policy,
            q,
        }
    }

    /// Runs each step's independent halves on `lanes` threads (1 or 2); results do not change.
    pub fn set_lanes(&mut self, lanes: usize) {
        self.lanes = Lanes::new(lanes);
    }

    /// The threads of `update`, idle between steps: the evaluation shares them.
    pub fn lanes(&self) -> &Lanes {
        &self.lanes
    }

    /// Runs the networks' products in `update` on a bf16 kernel (None: f32); everything else
    /// stays f32. The caller checks that the kernel is usable here.
    pub fn set_products(&mut self, kernel: Option<Bf16Kernel>) {
        self.products = kernel;
    }

    pub fn products(&self) -> Option<Bf16Kernel> {
        self.products
    }

    pub fn n_tasks(&self) -> usize {
        self.policy.n_tasks()
    }

    pub fn alpha(&self, task: usize) -> R {
        self.log_alpha[task].exp()
    }

    /// One gradient step on `batch` (B = `batch_size` rows), with subnormal numbers flushed to
    /// zero: they carry nothing the learning can use and make a trained agent's steps several
    /// times slower (see `FlushSubnormals`); products in bf16 when `set_products` chose a kernel.
    pub fn update(&mut self, batch: &Batch<R>) {
        let _flush = FlushSubnormals::on_this_thread();
        let _products = Bf16Products::on_this_thread(self.products);
        assert_eq!(
            batch.rows, self.batch_size,
            "batch size differs from the one the learner was built for"
        );
        self.sample_actions(batch);
        self.compute_soft_targets(batch);
        self.stats.q_loss = self.critic_step(batch).to_f64().unwrap_or(f64::NAN);
        self.stats.policy_loss = self.actor_step(batch).to_f64().unwrap_or(f64::NAN);
        self.stats.alpha_loss = self.temperature_step().to_f64().unwrap_or(f64::NAN);
    }

    /// The two row ranges the batch is split into wherever rows are independent (the policy's
    /// passes and the actor's Q1 passes), so that the two lanes can share them. The split is
    /// fixed: results do not depend on how many lanes run.
    pub fn halves(&self, rows: usize) -> [std::ops::Range<usize>; 2] {
        [0..rows / 2, rows / 2..rows]
    }

    /// Step 1: draws the noise for s and s', then samples every task's policy on both.
    pub fn sample_actions(&mut self, batch: &Batch<R>) {
        let halves = self.halves(batch.rows);
        for (h, pi) in self.pi_now.iter_mut().enumerate() {
            pi.sample_noise(&mut self.rng, halves[h].len());
        }
        for (h, pi) in self.pi_next.iter_mut().enumerate() {
            pi.sample_noise(&mut self.rng, halves[h].len());
        }
        let (policy, params, o) = (&self.policy, &self.policy_params, self.policy.obs_dim);
        // The policy's weights packed once for its four passes (s and s', two half-batches).
        if let Some(kernel) = self.products {
            let layers = policy.layers().map(|l| (l, &params[..], Transpose::No));
            pack_shared(
                &self.lanes,
                kernel,
                &mut self.packed,
                halves[0].len(),
                layers,
            );
        }
        let _weights = registered(&self.packed, self.products.is_some());
        let [now0, now1] = &mut self.pi_now;
        let [next0, next1] = &mut self.pi_next;
        let forward = |h: usize, now: &mut PolicyBuffers<R>, next: &mut PolicyBuffers<R>| {
            let rows = halves[h].clone();
            policy.forward(
                params,
                Rows::dense(&batch.obs[rows.start * o..rows.end * o], rows.len(), o),
                now,
            );
            policy.forward(
                params,
                Rows::dense(&batch.next_obs[rows.start * o..rows.end * o], rows.len(), o),
                next,
            );
        };
        self.lanes
            .join(|| forward(0, now0, next0), || forward(1, now1, next1));
    }

    /// Re-runs the policy on s with the noise of the last `sample_actions` (for gradient checks).
    pub fn forward_policy(&mut self, batch: &Batch<R>) {
        let o = self.policy.obs_dim;
        for (h, rows) in self.halves(batch.rows).into_iter().enumerate() {
            let obs = Rows::dense(&batch.obs[rows.start * o..rows.end * o], rows.len(), o);
            self.policy
                .forward(&self.policy_params, obs, &mut self.pi_now[h]);
        }
    }

    /// Step 2a: y_j = r_j + (1 - d_j) gamma (min(Qbar1_j, Qbar2_j)(s', a'_j) - alpha_j log pi_j(a'_j|s')).
    pub fn compute_soft_targets(&mut self, batch: &Batch<R>) {
        let (rows, t, o) = (batch.rows, self.n_tasks(), self.policy.obs_dim);
        let halves = self.halves(rows);
        for buf in &mut self.per_task {
            for j in 0..t {
                for (h, half) in halves.iter().enumerate() {
                    let next_obs = &batch.next_obs[half.start * o..half.end * o];
                    self.q.set_input(
                        buf,
                        j,
                        rows,
                        half.start,
                        next_obs,
                        &self.pi_next[h].action[j],
                    );
                }
            }
        }
        let q = &self.q;
        let [target1, target2] = &self.q_target;
        let [buf1, buf2] = &mut self.per_task;
        self.lanes.join(
            || q.forward(target1, buf1, rows, HeadInput::PerTask),
            || q.forward(target2, buf2, rows, HeadInput::PerTask),
        );
        let gamma = R::lit(self.hyper.gamma);
        for j in 0..t {
            let alpha = self.alpha(j);
            for (h, half) in halves.iter().enumerate() {
                for b in half.clone() {
                    let min_q = self.per_task[0].q[j][b].min(self.per_task[1].q[j][b]);
                    let soft_value = min_q - alpha * self.pi_next[h].log_prob[j][b - half.start];
                    let x = b * t + j;
                    self.soft_target[x] =
                        batch.reward[x] + (R::one() - batch.done[x]) * gamma * soft_value;
                }
            }
        }
    }

    /// Step 2b: both Q nets regress on the soft targets; one Adam step each, then step 5's
    /// Polyak update of their targets. Returns L_Q.
    pub fn critic_step(&mut self, batch: &Batch<R>) -> R {
        let rows = batch.rows;
        for buf in &mut self.critic {
            self.q.set_input(buf, 0, rows, 0, &batch.obs, &batch.action);
        }
        let (q, y, tau) = (&self.q, &self.soft_target, R::lit(self.hyper.tau));
        let (frozen, one_lane) = (self.frozen.q, &Lanes::new(1));
        let [p1, p2] = &mut self.q_params;
        let [g1, g2] = &mut self.q_grads;
        let [a1, a2] = &mut self.q_adam;
        let [b1, b2] = &mut self.critic;
        let [t1, t2] = &mut self.q_target;
        // Each lane: loss and gradient, Adam step, then (step 5) the Polyak update of that net's
        // target while its parameters are still in cache. Nothing reads the target nets before
        // the next step's soft targets, so this is the order of docs/algorithm.md in effect.
        let (l1, l2) = self.lanes.join(
            || {
                let loss = critic_loss(q, p1, b1, y, rows, Some(g1));
                a1.step_from(frozen, p1, g1, one_lane);
                polyak(tau, &mut t1[frozen..], &p1[frozen..]);
                loss
            },
            || {
                let loss = critic_loss(q, p2, b2, y, rows, Some(g2));
                a2.step_from(frozen, p2, g2, one_lane);
                polyak(tau, &mut t2[frozen..], &p2[frozen..]);
                loss
            },
        );
        l1 + l2
    }

    /// The critic loss of Q net `net` at its current parameters (targets from the last
    /// `compute_soft_targets`), with its gradient into `q_grads[net]` when `with_grads`.
    pub fn critic_loss(&mut self, net: usize, batch: &Batch<R>, with_grads: bool) -> R {
        let rows = batch.rows;
        self.q
            .set_input(&mut self.critic[net], 0, rows, 0, &batch.obs, &batch.action);
        let grads = if with_grads {
            Some(&mut self.q_grads[net][..])
        } else {
            None
        };
        critic_loss(
            &self.q,
            &self.q_params[net],
            &mut self.critic[net],
            &self.soft_target,
            rows,
            grads,
        )
    }

    /// Step 3: one joint step of the whole policy on L_pi. Returns L_pi.
    pub fn actor_step(&mut self, batch: &Batch<R>) -> R {
        let loss = self.actor_loss(batch, true);
        self.policy_adam.step_from(
            self.frozen.policy,
            &mut self.policy_params,
            &self.policy_grads,
            &self.lanes,
        );
        loss
    }

    /// L_pi = sum_j mean_b (alpha_j log pi_j(a_j|s) - Q1_j(s, a_j)) for the last policy forward
    /// on s, with its gradient into `policy_grads` when `with_grads`. Alpha is a constant here.
    /// The two row halves run on the two lanes; their gradients add.
    pub fn actor_loss(&mut self, batch: &Batch<R>, with_grads: bool) -> R {
        let halves = self.halves(batch.rows);
        let o = self.policy.obs_dim;
        let inv_b = R::one() / R::from_usize(batch.rows).expect("batch size converts");
        // Q1 (both ways) and the policy (for its input gradients) packed once for both
        // half-batches; packed here, not earlier, as the critic's Adam step has just moved Q1.
        if let Some(kernel) = self.products {
            let (policy, q1) = (&self.policy_params[..], &self.q_params[0][..]);
            let layers = (self.policy.layers().map(|l| (l, policy, Transpose::Yes))).chain(
                self.q
                    .layers()
                    .flat_map(|l| [(l, q1, Transpose::No), (l, q1, Transpose::Yes)]),
            );
            pack_shared(
                &self.lanes,
                kernel,
                &mut self.packed,
                halves[0].len(),
                layers,
            );
        }
        let _weights = registered(&self.packed, self.products.is_some());
        let (q, q1, policy, params, log_alpha) = (
            &self.q,
            &self.q_params[0],
            &self.policy,
            &self.policy_params,
            &self.log_alpha,
        );
        let [pi0, pi1] = &mut self.pi_now;
        let [buf0, buf1] = &mut self.per_task;
        let [g0, g1] = &mut self.policy_grads_half;
        let half = |h: usize, pi: &mut PolicyBuffers<R>, buf: &mut QBuffers<R>, grads: &mut [R]| {
            let obs = &batch.obs[halves[h].start * o..halves[h].end * o];
            actor_half_loss(
                q,
                q1,
                policy,
                params,
                log_alpha,
                obs,
                pi,
                buf,
                with_grads.then_some(grads),
                inv_b,
            )
        };
        let (l0, l1) = self
            .lanes
            .join(|| half(0, pi0, buf0, g0), || half(1, pi1, buf1, g1));
        if with_grads {
            for ((g, &a), &b) in self
                .policy_grads
                .iter_mut()
                .zip(&self.policy_grads_half[0])
                .zip(&self.policy_grads_half[1])
            {
                *g = a + b;
            }
        }
        l0 + l1
    }

    /// Step 4: one Adam step on every log alpha_j, then the clamp. Returns L_alpha.
    pub fn temperature_step(&mut self) -> R {
        let loss = self.temperature_loss();
        let frozen = self.frozen.log_alpha;
        self.alpha_adam.step_from(
            frozen,
            &mut self.log_alpha,
            &self.alpha_grads,
            &Lanes::new(1),
        );
        let (lo, hi) = (
            R::lit(self.hyper.log_alpha_min),
            R::lit(self.hyper.log_alpha_max),
        );
        self.log_alpha
            .iter_mut()
            .for_each(|l| *l = l.max(lo).min(hi));
        loss
    }

    /// L_alpha = -sum_j log alpha_j mean_b (log pi_j + Hbar), log pi detached; its gradient goes
    /// to `alpha_grads`. Also records the entropy estimates.
    pub fn temperature_loss(&mut self) -> R {
        let rows: usize = self.pi_now.iter().map(|pi| pi.rows).sum();
        let inv_b = R::one() / R::from_usize(rows).expect("batch size converts");
        let target_entropy = R::lit(self.hyper.target_entropy);
        let mut loss = R::zero();
        for j in 0..self.n_tasks() {
            let sum_log_prob = self
                .pi_now
                .iter()
                .flat_map(|pi| &pi.log_prob[j][..pi.rows])
                .fold(R::zero(), |s, &l| s + l);
            let mean_log_prob = sum_log_prob * inv_b;
            self.stats.entropy[j] = -mean_log_prob.to_f64().unwrap_or(f64::NAN);
            let excess = mean_log_prob + target_entropy;
            loss = loss - self.log_alpha[j] * excess;
            self.alpha_grads[j] = -excess;
        }
        loss
    }
}
