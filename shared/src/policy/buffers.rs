//! Every intermediate of a policy forward and backward pass, allocated once for a batch size.

use crate::{Real, Rng};

/// Scratch and outputs of `PolicyNet::forward` / `backward` for up to `capacity` rows.
///
/// Per task j (the K composable tasks, then the compound task): `mean[j]`, `std[j]`,
/// `action[j]` (rows x A, squashed) and `log_prob[j]` (rows). Before `backward`, the caller
/// fills `d_action[j]` and `d_log_prob[j]` with the loss gradients.
#[derive(Clone, Debug)]
pub struct PolicyBuffers<R> {
    pub capacity: usize,
    pub rows: usize,
    pub(super) action_dim: usize,
    /// Shared noise eps ~ N(0, I), rows x A: one draw for all K + 1 distributions.
    pub eps: Vec<R>,
    pub mean: Vec<Vec<R>>,
    pub std: Vec<Vec<R>>,
    pub action: Vec<Vec<R>>,
    pub log_prob: Vec<Vec<R>>,
    pub d_action: Vec<Vec<R>>,
    pub d_log_prob: Vec<Vec<R>>,
    /// Activations w, rows x (K A) laid out [k * A + i]; empty without composition.
    pub activation: Vec<R>,
    /// Compound variance c before the square root and clamp, rows x A.
    pub variance: Vec<R>,
    pub(super) trunk: Vec<R>,
    pub(super) hidden1: Vec<Vec<R>>,
    pub(super) hidden2: Vec<Vec<R>>,
    /// Raw head outputs: [mean | log_std] (rows x 2A) per Gaussian head, logits (rows x KA).
    pub(super) head_out: Vec<Vec<R>>,
    pub(super) d_head_out: Vec<Vec<R>>,
    pub(super) d_trunk: Vec<R>,
    pub(super) d_hidden1: Vec<R>,
    pub(super) d_hidden2: Vec<R>,
}

impl<R: Real> PolicyBuffers<R> {
    /// The values these buffers hold (the learner's memory check counts them).
    pub fn floats(&self) -> usize {
        let nested = |v: &[Vec<R>]| v.iter().map(Vec::len).sum::<usize>();
        self.eps.len()
            + [&self.mean, &self.std, &self.action, &self.log_prob]
                .into_iter()
                .chain([&self.d_action, &self.d_log_prob])
                .map(|v| nested(v))
                .sum::<usize>()
            + self.activation.len()
            + self.variance.len()
            + self.trunk.len()
            + nested(&self.hidden1)
            + nested(&self.hidden2)
            + nested(&self.head_out)
            + nested(&self.d_head_out)
            + self.d_trunk.len()
            + self.d_hidden1.len()
            + self.d_hidden2.len()
    }

    /// Draws fresh noise for `rows` rows (in row-major order, so the stream is reproducible).
    pub fn sample_noise(&mut self, rng: &mut Rng, rows: usize) {
        for e in &mut self.eps[..rows * self.action_dim] {
            *e = R::lit(rng.normal());
        }
    }

    /// Zero noise: every task's action becomes its deterministic action tanh(mean).
    pub fn zero_noise(&mut self, rows: usize) {
        self.eps[..rows * self.action_dim]
            .iter_mut()
            .for_each(|e| *e = R::zero());
    }
}
