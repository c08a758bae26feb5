//! The flat layout of one transition, as actors write it and the replay buffer reads it.
//!
//! A transition is `record_len()` consecutive `f32`s:
//! `obs (O) | action (A, squashed to [-1, 1]) | reward (T) | done (T, 0 or 1) | next_obs (O) |
//! truncated (1, 0 or 1)`, with T = K + 1 tasks. Plain `f32`s so the same bytes can cross shared
//! memory unchanged and be read from any language. `done` holds environment termination only,
//! never time-limit truncation, so it is exactly the flag the Bellman target needs; `truncated`
//! marks the last step of an episode cut by the time limit (the next state still has value),
//! kept so that episodes can be told apart in the data.

use crate::EnvSpec;

/// Offsets of the fields of a transition record.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TransitionLayout {
    pub obs_dim: usize,
    pub action_dim: usize,
    pub n_tasks: usize,
}

impl TransitionLayout {
    pub fn new(obs_dim: usize, action_dim: usize, n_tasks: usize) -> Self {
        TransitionLayout {
            obs_dim,
            action_dim,
            n_tasks,
        }
    }

    /// The records of env `spec`'s transitions.
    pub fn of(spec: &EnvSpec) -> Self {
        TransitionLayout::new(spec.obs_dim, spec.action_dim(), spec.n_tasks())
    }

    pub fn record_len(&self) -> usize {
        2 * self.obs_dim + self.action_dim + 2 * self.n_tasks + 1
    }

    pub fn obs(&self) -> std::ops::Range<usize> {
        0..self.obs_dim
    }

    pub fn action(&self) -> std::ops::Range<usize> {
        let start = self.obs_dim;
        start..start + self.action_dim
    }

    pub fn reward(&self) -> std::ops::Range<usize> {
        let start = self.obs_dim + self.action_dim;
        start..start + self.n_tasks
    }

    pub fn done(&self) -> std::ops::Range<usize> {
        let start = self.obs_dim + self.action_dim + self.n_tasks;
        start..start + self.n_tasks
    }

    pub fn next_obs(&self) -> std::ops::Range<usize> {
        let start = self.obs_dim + self.action_dim + 2 * self.n_tasks;
        start..start + self.obs_dim
    }

    pub fn truncated(&self) -> usize {
        2 * self.obs_dim + self.action_dim + 2 * self.n_tasks
    }

    /// Writes one transition into `record` (of length `record_len()`).
    #[allow(clippy::too_many_arguments)] // one argument per field of the record
    pub fn write(
        &self,
        record: &mut [f32],
        obs: &[f32],
        action: &[f32],
        reward: &[f32],
        done: &[bool],
        next_obs: &[f32],
        truncated: bool,
    ) {
        record[self.obs()].copy_from_slice(obs);
        record[self.action()].copy_from_slice(action);
        record[self.reward()].copy_from_slice(reward);
        for (d, &flag) in record[self.done()].iter_mut().zip(done) {
            *d = if flag { 1.0 } else { 0.0 };
        }
        record[self.next_obs()].copy_from_slice(next_obs);
        record[self.truncated()] = if truncated { 1.0 } else { 0.0 };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_tile_the_record_without_gaps() {
        let l = TransitionLayout::new(3, 2, 3);
        assert_eq!(l.record_len(), 3 + 2 + 3 + 3 + 3 + 1);
        assert_eq!(l.obs(), 0..3);
        assert_eq!(l.action(), 3..5);
        assert_eq!(l.reward(), 5..8);
        assert_eq!(l.done(), 8..11);
        assert_eq!(l.next_obs(), 11..14);
        assert_eq!(l.truncated(), 14);
        let mut rec = vec![0.0; l.record_len()];
        l.write(
            &mut rec,
            &[1., 2., 3.],
            &[4., 5.],
            &[6., 7., 8.],
            &[true, false, true],
            &[9., 10., 11.],
            true,
        );
        assert_eq!(
            rec,
            vec![1., 2., 3., 4., 5., 6., 7., 8., 1., 0., 1., 9., 10., 11., 1.]
        );
    }
}
