//! Which leading parameters of each net belong to the composable tasks (docs/algorithm.md,
//! section 10): trunk first, then one head per task in task order, the compound task's last.

use hiu_shared::policy::PolicyNet;

use crate::qnet::QNet;

/// How many leading parameters of each net belong to the composable tasks and the trunk.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ComposablePrefix {
    pub policy: usize,
    pub q: usize,
    pub log_alpha: usize,
}

impl ComposablePrefix {
    /// The prefixes of a HIU-SAC agent's nets; `None` for SAC, which has no composable
    /// policies.
    pub fn of(policy: &PolicyNet, q: &QNet) -> Option<ComposablePrefix> {
        policy.composition?;
        let first_of_last =
            |heads: &[hiu_shared::nn::MlpHead]| heads.last().unwrap().hidden1.offset;
        Some(ComposablePrefix {
            policy: first_of_last(policy.heads()),
            q: first_of_last(q.heads()),
            log_alpha: policy.n_composable(),
        })
    }
}
