//! The losses of one gradient step's parts (docs/algorithm.md, section 5): the critic's for
//! one Q net, the actor's for one half-batch, and step 5's target update.

use hiu_shared::nn::Rows;
use hiu_shared::policy::{PolicyBuffers, PolicyNet};
use hiu_shared::Real;

use crate::qnet::{HeadInput, QBuffers, QNet};

/// One half-batch's part of L_pi (rows of `obs`, the policy forward in `pi`), using Q1 at
/// (s, a_j) per task in `buf`; with `grads`, writes its share of the policy gradient there.
// Task index j runs over several per-task arrays at once, as in the sums of docs/algorithm.md,
// section 5.
#[allow(clippy::too_many_arguments, clippy::needless_range_loop)]
pub fn actor_half_loss<R: Real>(
    q: &QNet,
    q1: &[R],
    policy: &PolicyNet,
    params: &[R],
    log_alpha: &[R],
    obs: &[R],
    pi: &mut PolicyBuffers<R>,
    buf: &mut QBuffers<R>,
    grads: Option<&mut [R]>,
    inv_b: R,
) -> R {
    let (o, a, t, rows) = (q.obs_dim, q.action_dim, q.n_heads(), pi.rows);
    if rows == 0 {
        if let Some(g) = grads {
            g.iter_mut().for_each(|x| *x = R::zero());
        }
        return R::zero();
    }
    for j in 0..t {
        q.set_input(buf, j, rows, 0, obs, &pi.action[j]);
    }
    q.forward(q1, buf, rows, HeadInput::PerTask);
    let mut loss = R::zero();
    for j in 0..t {
        let alpha = log_alpha[j].exp();
        for b in 0..rows {
            loss = loss + (alpha * pi.log_prob[j][b] - buf.q[j][b]) * inv_b;
        }
    }
    let Some(grads) = grads else { return loss };
    for j in 0..t {
        buf.d_q[j][..rows].iter_mut().for_each(|d| *d = -inv_b);
    }
    // Only the input gradient: the actor loss does not train the critic.
    q.backward(q1, buf, None, true);
    for j in 0..t {
        let alpha = log_alpha[j].exp();
        for b in 0..rows {
            let row = &buf.d_input[(j * rows + b) * (o + a)..(j * rows + b + 1) * (o + a)];
            pi.d_action[j][b * a..(b + 1) * a].copy_from_slice(&row[o..]);
            pi.d_log_prob[j][b] = alpha * inv_b;
        }
    }
    policy.backward(params, Rows::dense(obs, rows, o), pi, grads);
    loss
}

/// Step 5 for one net: `target <- tau online + (1 - tau) target`.
pub fn polyak<R: Real>(tau: R, target: &mut [R], online: &[R]) {
    for (t, &p) in target.iter_mut().zip(online) {
        *t = tau * p + (R::one() - tau) * *t;
    }
}

/// sum_j 1/2 mean_b (Q_j(s, a) - y_j)^2 for one Q net whose input is set, and its gradient.
pub fn critic_loss<R: Real>(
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
