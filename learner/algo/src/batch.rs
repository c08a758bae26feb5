//! One sampled mini-batch, as a gradient step reads it.

use hiu_shared::{Real, Rng};

/// One sampled mini-batch, row-major, with the learner's task columns already picked out.
#[derive(Clone, Debug)]
pub struct Batch<R> {
    pub rows: usize,
    pub n_tasks: usize,
    pub obs: Vec<R>,
    pub action: Vec<R>,
    /// rows x n_tasks.
    pub reward: Vec<R>,
    /// rows x n_tasks, 1 where the transition ended the task's episode.
    pub done: Vec<R>,
    pub next_obs: Vec<R>,
}

impl<R: Real> Batch<R> {
    /// The values the batch holds (the memory check counts them).
    pub fn floats(&self) -> usize {
        self.obs.len()
            + self.action.len()
            + self.reward.len()
            + self.done.len()
            + self.next_obs.len()
    }

    pub fn new(rows: usize, obs_dim: usize, action_dim: usize, n_tasks: usize) -> Self {
        Batch {
            rows,
            n_tasks,
            obs: vec![R::zero(); rows * obs_dim],
            action: vec![R::zero(); rows * action_dim],
            reward: vec![R::zero(); rows * n_tasks],
            done: vec![R::zero(); rows * n_tasks],
            next_obs: vec![R::zero(); rows * obs_dim],
        }
    }

    /// Synthetic data for benchmarks and tests: normal observations and rewards, uniform
    /// actions in [-1, 1], dones with probability `done_probability`.
    pub fn fill_random(&mut self, rng: &mut Rng, done_probability: f64) {
        let lit = |x: f64| R::from_f64(x).expect("f64 converts");
        self.obs
            .iter_mut()
            .chain(self.next_obs.iter_mut())
            .for_each(|x| *x = lit(rng.normal()));
        self.action
            .iter_mut()
            .for_each(|x| *x = lit(rng.uniform_in(-1.0, 1.0)));
        self.reward.iter_mut().for_each(|x| *x = lit(rng.normal()));
        self.done.iter_mut().for_each(|x| {
            *x = if rng.uniform() < done_probability {
                R::one()
            } else {
                R::zero()
            }
        });
    }
}
