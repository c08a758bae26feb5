//! One HIU-SAC gradient step (SPEC §4), in the order of the paper's Algorithm 1.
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

use hiu_shared::nn::Rows;
use hiu_shared::policy::{PolicyBuffers, PolicyNet};
use hiu_shared::{Real, Rng};

use crate::adam::Adam;
use crate::lanes::Lanes;
use crate::qnet::{HeadInput, QBuffers, QNet};
use crate::replay::Batch;

/// The scalars of SPEC §4-5 (the `[sac]` section of a config).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Hyper {
    pub gamma: f64,
    pub tau: f64,
    pub lr_q: f64,
    pub lr_policy: f64,
    pub lr_alpha: f64,
    /// Coupled L2 on Q and policy parameters; none on the temperatures.
    pub weight_decay: f64,
    /// The same target entropy for every task (SPEC §5).
    pub target_entropy: f64,
    pub log_alpha_init: f64,
    pub log_alpha_min: f64,
    pub log_alpha_max: f64,
}

impl Default for Hyper {
    fn default() -> Self {
        Hyper {
            gamma: 0.99,
            tau: 0.005,
            lr_q: 3e-4,
            lr_policy: 3e-4,
            lr_alpha: 3e-4,
            weight_decay: 1e-5,
            target_entropy: 0.0,
            log_alpha_init: 0.0,
            log_alpha_min: 0.01f64.ln(),
            log_alpha_max: 10f64.ln(),
        }
    }
}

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
    /// Policy on s (with gradient; public so gradient checks can stage its forward pass)
    /// and on s' (for the targets).
    pub pi_now: PolicyBuffers<R>,
    pi_next: PolicyBuffers<R>,
    /// Q1 and Q2 at the replayed (s, a).
    critic: [QBuffers<R>; 2],
    /// Q at (s', a'_j) for the targets, then Q1 at (s, a_j) for the actor.
    per_task: [QBuffers<R>; 2],
    /// y, B x T.
    soft_target: Vec<R>,
    /// Where the two halves of each parallel phase run.
    lanes: Lanes,
}

impl<R: Real> HiuSac<R> {
    /// Builds the nets of SPEC §2 for `policy` (its tasks fix the Q heads) with fresh
    /// parameters drawn from `rng`; target nets start as copies.
    pub fn new(policy: PolicyNet, batch_size: usize, hyper: Hyper, rng: &mut Rng) -> Self {
        let t = policy.n_tasks();
        let q = QNet::new(policy.obs_dim, policy.action_dim, policy.hidden, t);
        let policy_params = policy.init(rng);
        let q_params = [q.init(rng), q.init(rng)];
        let buffers = |net: &QNet| [net.buffers(batch_size), net.buffers(batch_size)];
        HiuSac {
            batch_size,
            policy_grads: vec![R::zero(); policy.n_params()],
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
            pi_now: PolicyBuffers::new(&policy, batch_size),
            pi_next: PolicyBuffers::new(&policy, batch_size),
            critic: buffers(&q),
            per_task: buffers(&q),
            soft_target: vec![R::zero(); batch_size * t],
            lanes: Lanes::new(1),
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

    pub fn n_tasks(&self) -> usize {
        self.policy.n_tasks()
    }

    pub fn alpha(&self, task: usize) -> R {
        self.log_alpha[task].exp()
    }

    /// One gradient step on `batch` (B = `batch_size` rows).
    pub fn update(&mut self, batch: &Batch<R>) {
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

    /// Step 1: draws the noise for s and s', then samples every task's policy on both.
    pub fn sample_actions(&mut self, batch: &Batch<R>) {
        let rows = batch.rows;
        self.pi_now.sample_noise(&mut self.rng, rows);
        self.pi_next.sample_noise(&mut self.rng, rows);
        let (policy, params) = (&self.policy, &self.policy_params);
        let o = policy.obs_dim;
        let (now, next) = (&mut self.pi_now, &mut self.pi_next);
        self.lanes.join(
            || policy.forward(params, Rows::dense(&batch.obs, rows, o), now),
            || policy.forward(params, Rows::dense(&batch.next_obs, rows, o), next),
        );
    }

    /// Re-runs the policy on s with the noise of the last `sample_actions` (for gradient checks).
    pub fn forward_policy(&mut self, batch: &Batch<R>) {
        let o = self.policy.obs_dim;
        self.policy.forward(
            &self.policy_params,
            Rows::dense(&batch.obs, batch.rows, o),
            &mut self.pi_now,
        );
    }

    /// Step 2a: y_j = r_j + (1 - d_j) gamma (min(Qbar1_j, Qbar2_j)(s', a'_j) - alpha_j log pi_j(a'_j|s')).
    pub fn compute_soft_targets(&mut self, batch: &Batch<R>) {
        let (rows, t) = (batch.rows, self.n_tasks());
        for buf in &mut self.per_task {
            for j in 0..t {
                self.q
                    .set_input(buf, j, rows, &batch.next_obs, &self.pi_next.action[j]);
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
            for b in 0..rows {
                let min_q = self.per_task[0].q[j][b].min(self.per_task[1].q[j][b]);
                let soft_value = min_q - alpha * self.pi_next.log_prob[j][b];
                let x = b * t + j;
                self.soft_target[x] =
                    batch.reward[x] + (R::one() - batch.done[x]) * gamma * soft_value;
            }
        }
    }

    /// Step 2b: both Q nets regress on the soft targets; one Adam step each, then step 5's
    /// Polyak update of their targets. Returns L_Q.
    pub fn critic_step(&mut self, batch: &Batch<R>) -> R {
        let rows = batch.rows;
        for buf in &mut self.critic {
            self.q.set_input(buf, 0, rows, &batch.obs, &batch.action);
        }
        let (q, y, tau) = (&self.q, &self.soft_target, R::lit(self.hyper.tau));
        let [p1, p2] = &mut self.q_params;
        let [g1, g2] = &mut self.q_grads;
        let [a1, a2] = &mut self.q_adam;
        let [b1, b2] = &mut self.critic;
        let [t1, t2] = &mut self.q_target;
        // Each lane: loss and gradient, Adam step, then (step 5) the Polyak update of that net's
        // target while its parameters are still in cache. Nothing reads the target nets before
        // the next step's soft targets, so this is SPEC's order in effect.
        let (l1, l2) = self.lanes.join(
            || {
                let loss = critic_loss(q, p1, b1, y, rows, Some(g1));
                a1.step(p1, g1);
                polyak(tau, t1, p1);
                loss
            },
            || {
                let loss = critic_loss(q, p2, b2, y, rows, Some(g2));
                a2.step(p2, g2);
                polyak(tau, t2, p2);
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
            .set_input(&mut self.critic[net], 0, rows, &batch.obs, &batch.action);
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
        self.policy_adam
            .step_on(&mut self.policy_params, &self.policy_grads, &self.lanes);
        loss
    }

    /// L_pi = sum_j mean_b (alpha_j log pi_j(a_j|s) - Q1_j(s, a_j)) for the last policy forward
    /// on s, with its gradient into `policy_grads` when `with_grads`. Alpha is a constant here.
    pub fn actor_loss(&mut self, batch: &Batch<R>, with_grads: bool) -> R {
        let (rows, t) = (batch.rows, self.n_tasks());
        let (o, a) = (self.q.obs_dim, self.q.action_dim);
        let buf = &mut self.per_task[0];
        for j in 0..t {
            self.q
                .set_input(buf, j, rows, &batch.obs, &self.pi_now.action[j]);
        }
        self.q
            .forward(&self.q_params[0], buf, rows, HeadInput::PerTask);
        let inv_b = R::one() / R::from_usize(rows).expect("batch size converts");
        let mut loss = R::zero();
        for j in 0..t {
            let alpha = self.log_alpha[j].exp();
            for b in 0..rows {
                loss = loss + (alpha * self.pi_now.log_prob[j][b] - buf.q[j][b]) * inv_b;
            }
        }
        if !with_grads {
            return loss;
        }
        for j in 0..t {
            buf.d_q[j][..rows].iter_mut().for_each(|d| *d = -inv_b);
        }
        // Only the input gradient: the actor loss does not train the critic.
        self.q.backward(&self.q_params[0], buf, None, true);
        for j in 0..t {
            let alpha = self.log_alpha[j].exp();
            for b in 0..rows {
                let row = &buf.d_input[(j * rows + b) * (o + a)..(j * rows + b + 1) * (o + a)];
                self.pi_now.d_action[j][b * a..(b + 1) * a].copy_from_slice(&row[o..]);
                self.pi_now.d_log_prob[j][b] = alpha * inv_b;
            }
        }
        let obs = Rows::dense(&batch.obs, rows, self.policy.obs_dim);
        self.policy.backward(
            &self.policy_params,
            obs,
            &mut self.pi_now,
            &mut self.policy_grads,
        );
        loss
    }

    /// Step 4: one Adam step on every log alpha_j, then the clamp. Returns L_alpha.
    pub fn temperature_step(&mut self) -> R {
        let loss = self.temperature_loss();
        self.alpha_adam.step(&mut self.log_alpha, &self.alpha_grads);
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
        let rows = self.pi_now.rows;
        let inv_b = R::one() / R::from_usize(rows).expect("batch size converts");
        let target_entropy = R::lit(self.hyper.target_entropy);
        let mut loss = R::zero();
        for j in 0..self.n_tasks() {
            let mean_log_prob = self.pi_now.log_prob[j][..rows]
                .iter()
                .fold(R::zero(), |s, &l| s + l)
                * inv_b;
            self.stats.entropy[j] = -mean_log_prob.to_f64().unwrap_or(f64::NAN);
            let excess = mean_log_prob + target_entropy;
            loss = loss - self.log_alpha[j] * excess;
            self.alpha_grads[j] = -excess;
        }
        loss
    }
}

/// Step 5 for one net: `target <- tau online + (1 - tau) target`.
fn polyak<R: Real>(tau: R, target: &mut [R], online: &[R]) {
    for (t, &p) in target.iter_mut().zip(online) {
        *t = tau * p + (R::one() - tau) * *t;
    }
}

/// sum_j 1/2 mean_b (Q_j(s, a) - y_j)^2 for one Q net whose input is set, and its gradient.
fn critic_loss<R: Real>(
    q: &QNet,
    params: &[R],
    buf: &mut QBuffers<R>,
    soft_target: &[R],
    rows: usize,
    grads: Option<&mut [R]>,
) -> R {
    let t = q.n_heads();
    q.forward(params, buf, rows, HeadInput::Shared);
    let inv_b = R::one() / R::from_usize(rows).expect("batch size converts");
    let mut loss = R::zero();
    for j in 0..t {
        for b in 0..rows {
            let err = buf.q[j][b] - soft_target[b * t + j];
            loss = loss + R::lit(0.5) * err * err * inv_b;
            buf.d_q[j][b] = err * inv_b;
        }
    }
    if let Some(g) = grads {
        q.backward(params, buf, Some(g), false);
    }
    loss
}
