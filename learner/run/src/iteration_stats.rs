//! What one iteration's gradient steps and inserted transitions add up to: the loss and entropy
//! means, how often the transitions opened the env's sparse-reward gate and how often the
//! training episodes they ended finished at a success.

use hiu_algo::hiusac::UpdateStats;

/// Sums of gradient-step statistics over one iteration, and counts over the iteration's
/// inserted transitions.
#[derive(Clone, Default)]
pub struct IterationStats {
    pub steps: usize,
    pub(super) q_loss: f64,
    pub(super) policy_loss: f64,
    pub(super) alpha_loss: f64,
    pub(super) entropy: Vec<f64>,
    /// Transitions whose next state opened the gate, and transitions the gate was asked of.
    gate_open: u64,
    gate_seen: u64,
    /// Training episodes that ended at a success of the behaviour task (`Env::success_in` of
    /// their last next state), and episodes ended that it was asked of.
    success_yes: u64,
    success_seen: u64,
}

impl IterationStats {
    pub fn new(n_tasks: usize) -> Self {
        IterationStats {
            entropy: vec![0.0; n_tasks],
            ..Default::default()
        }
    }

    pub fn add(&mut self, s: &UpdateStats) {
        self.steps += 1;
        self.q_loss += s.q_loss;
        self.policy_loss += s.policy_loss;
        self.alpha_loss += s.alpha_loss;
        for (e, &x) in self.entropy.iter_mut().zip(&s.entropy) {
            *e += x;
        }
    }

    /// Counts one inserted transition's gate (`Env::gate_open` of its next state).
    pub fn add_gate(&mut self, open: Option<bool>) {
        count(&mut self.gate_open, &mut self.gate_seen, open);
    }

    /// Counts one ended training episode's success (`Env::success_in` of its last state).
    pub fn add_episode_end(&mut self, success: Option<bool>) {
        count(&mut self.success_yes, &mut self.success_seen, success);
    }

    /// The fraction of the iteration's transitions that opened the gate; NaN (an empty CSV cell)
    /// for envs without one.
    pub fn gate_open_fraction(&self) -> f64 {
        fraction(self.gate_open, self.gate_seen)
    }

    /// The fraction of the training episodes ended this iteration that ended at a success; NaN
    /// (an empty CSV cell) where none ended or the env's observation shows no success.
    pub fn train_success_fraction(&self) -> f64 {
        fraction(self.success_yes, self.success_seen)
    }

    /// Values of `to_values` for `n_tasks` tasks, and of an earlier build's checkpoints, which
    /// did not count training successes.
    pub fn values_lens(n_tasks: usize) -> [usize; 2] {
        [8 + n_tasks, 6 + n_tasks]
    }

    /// The sums so far as numbers, for checkpoints: steps, the three losses, the gate counts,
    /// the entropies, the success counts (counts are exact in f64 below 2^53).
    pub fn to_values(&self) -> Vec<f64> {
        let mut values = vec![
            self.steps as f64,
            self.q_loss,
            self.policy_loss,
            self.alpha_loss,
            self.gate_open as f64,
            self.gate_seen as f64,
        ];
        values.extend(&self.entropy);
        values.extend([self.success_yes as f64, self.success_seen as f64]);
        values
    }

    /// The inverse of `to_values` for `n_tasks` tasks, also of an earlier build's values (the
    /// success counts start at 0 then); `None` for values that are no such sums.
    pub fn from_values(values: &[f64], n_tasks: usize) -> Option<Self> {
        let (&[steps, q_loss, policy_loss, alpha_loss, gate_open, gate_seen], rest) =
            values.split_first_chunk()?;
        let count = |x: f64| (x >= 0.0 && x.fract() == 0.0).then_some(x as u64);
        let (entropy, successes) = (rest.len() >= n_tasks).then(|| rest.split_at(n_tasks))?;
        let (success_yes, success_seen) = match successes {
            [] => (0, 0),
            &[yes, seen] => (count(yes)?, count(seen)?),
            _ => return None,
        };
        Some(IterationStats {
            steps: count(steps)? as usize,
            q_loss,
            policy_loss,
            alpha_loss,
            entropy: entropy.to_vec(),
            gate_open: count(gate_open)?,
            gate_seen: count(gate_seen)?,
            success_yes,
            success_seen,
        })
    }

    /// The mean of `sum`, or NaN (an empty CSV cell) before the first gradient step.
    pub fn mean(&self, sum: f64) -> f64 {
        if self.steps == 0 {
            f64::NAN
        } else {
            sum / self.steps as f64
        }
    }
}

/// Counts an optional yes/no answer.
fn count(yes: &mut u64, seen: &mut u64, answer: Option<bool>) {
    if let Some(answer) = answer {
        *yes += answer as u64;
        *seen += 1;
    }
}

/// `yes / seen`, NaN where nothing was seen.
fn fraction(yes: u64, seen: u64) -> f64 {
    if seen == 0 {
        f64::NAN
    } else {
        yes as f64 / seen as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_round_trip_and_an_earlier_build_s_start_with_no_successes() {
        let mut stats = IterationStats::new(2);
        stats.entropy = vec![0.5, -1.0];
        stats.add_gate(Some(true));
        stats.add_gate(Some(false));
        stats.add_episode_end(Some(true));
        stats.add_episode_end(Some(false));
        stats.add_episode_end(Some(false));
        stats.add_episode_end(None);
        assert_eq!(stats.gate_open_fraction(), 0.5);
        assert_eq!(stats.train_success_fraction(), 1.0 / 3.0);
        let values = stats.to_values();
        assert_eq!(values.len(), IterationStats::values_lens(2)[0]);
        let back = IterationStats::from_values(&values, 2).unwrap();
        assert_eq!(back.to_values(), values);

        let earlier = &values[..IterationStats::values_lens(2)[1]];
        let back = IterationStats::from_values(earlier, 2).unwrap();
        assert_eq!(back.entropy, [0.5, -1.0]);
        assert_eq!(back.gate_open_fraction(), 0.5);
        assert!(back.train_success_fraction().is_nan());

        assert!(IterationStats::from_values(&values[..7], 2).is_none());
        let mut negative = values.clone();
        *negative.last_mut().unwrap() = -1.0;
        assert!(IterationStats::from_values(&negative, 2).is_none());
    }
}
