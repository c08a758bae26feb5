//! Reusing a trained agent's composable policies and their critics for a new compound task
//! (docs/algorithm.md, section 10).
//!
//! Every net lays out its parameters trunk first, then one head per task in task order, the
//! compound task's (the policy's activation head, the Q nets' compound head) last. So what
//! the K composable tasks own, with the trunks they share, is a prefix of each vector, and the
//! K composable temperatures a prefix of `log_alpha`: copying them is copying prefixes, and
//! freezing them is stepping only the rest. The new compound task's head and temperature keep
//! their fresh initialisation.

use hiu_shared::Real;

use crate::hiusac::HiuSac;
pub use crate::prefix::ComposablePrefix;

/// The parameters of a trained agent, as its checkpoint holds them.
#[derive(Clone, Debug, PartialEq)]
pub struct AgentNets {
    pub policy: Vec<f32>,
    pub q: [Vec<f32>; 2],
    pub q_target: [Vec<f32>; 2],
    pub log_alpha: Vec<f32>,
}

impl<R: Real> HiuSac<R> {
    /// Copies `source`'s composable policies, their critics (online and target) and their
    /// temperatures, with the trunks, into this agent; its compound task's parts stay as they
    /// are. `source` must come from an agent of the same shape (`ComposablePrefix::of` both).
    pub fn take_composable(&mut self, source: &AgentNets) {
        let prefix = self.composable_prefix();
        let copy = |to: &mut [R], from: &[f32], n: usize| {
            for (t, &f) in to[..n].iter_mut().zip(&from[..n]) {
                *t = R::lit(f as f64);
            }
        };
        copy(&mut self.policy_params, &source.policy, prefix.policy);
        for i in 0..2 {
            copy(&mut self.q_params[i], &source.q[i], prefix.q);
            copy(&mut self.q_target[i], &source.q_target[i], prefix.q);
        }
        copy(&mut self.log_alpha, &source.log_alpha, prefix.log_alpha);
    }

    /// Leaves the composable parts (`ComposablePrefix`) as they are from now on: no Adam step,
    /// no Polyak update, no temperature step touches them.
    pub fn freeze_composable(&mut self) {
        self.frozen = self.composable_prefix();
    }

    fn composable_prefix(&self) -> ComposablePrefix {
        ComposablePrefix::of(&self.policy, &self.q).expect("reuse needs a HIU-SAC agent")
    }
}
