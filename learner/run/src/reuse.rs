//! The source of a run that reuses another run's composable policies (`[reuse]`): checked
//! against the new run before anything is made, and read from its newest intact checkpoint.

use std::path::PathBuf;

use hiu_shared::policy::PolicyNet;

use super::saved::newest_checkpoint_nets;
use hiu_algo::hiusac::HiuSac;
use hiu_algo::qnet::QNet;
use hiu_algo::reuse::AgentNets;
use hiu_algo::tasks::nets_of;
use hiu_config::{Algo, Config, ConfigError};

/// The source's nets and the checkpoint they come from, for a new run of `config` whose
/// policy is `policy`; `None` without `[reuse]`. Refuses, in one line naming the mismatch, a
/// source that is not HIU-SAC, or of another env, K, task names or network sizes (a SAC run
/// with `[reuse]` is refused by `Config::validate`).
pub fn reused_nets(
    config: &Config,
    policy: &PolicyNet,
) -> Result<Option<(PathBuf, AgentNets)>, ConfigError> {
    let Some(reuse) = &config.reuse else {
        return Ok(None);
    };
    let from = reuse.from.display();
    let refuse = |why: String| ConfigError(format!("reuse.from = \"{from}\": {why}"));
    let source =
        Config::load(&reuse.from.join("config.toml")).map_err(|e| refuse(e.to_string()))?;
    if source.run.algo == Algo::Sac {
        return Err(refuse("a SAC run, which has no composable policies".into()));
    }
    let (source_spec, source_policy, _) = nets_of(&source).map_err(|e| refuse(e.to_string()))?;
    let spec = config.env.spec()?;
    let k = policy.n_composable();
    let differences = [
        ("env", source.env.name.clone(), config.env.name.clone()),
        ("K", source_policy.n_composable().to_string(), k.to_string()),
        (
            "composable tasks",
            source_spec.task_names[..source_policy.n_composable()].join(", "),
            spec.task_names[..k].join(", "),
        ),
        (
            "obs_dim",
            source_policy.obs_dim.to_string(),
            policy.obs_dim.to_string(),
        ),
        (
            "action_dim",
            source_policy.action_dim.to_string(),
            policy.action_dim.to_string(),
        ),
        (
            "network.hidden",
            source_policy.hidden.to_string(),
            policy.hidden.to_string(),
        ),
    ];
    if let Some((what, theirs, ours)) = differences.iter().find(|(_, a, b)| a != b) {
        return Err(refuse(format!("its {what} is {theirs}, this run's {ours}")));
    }
    let q = QNet::for_policy(&source_policy);
    let (checkpoint, nets) = newest_checkpoint_nets(&reuse.from, &source_policy, &q)
        .map_err(|e| refuse(format!("no checkpoint to take the nets from: {e}")))?;
    Ok(Some((checkpoint, nets)))
}

/// `config` with the checkpoint its reused nets come from, as the run folder records it.
pub(super) fn recording_source(config: &Config, reused: &Option<(PathBuf, AgentNets)>) -> Config {
    let mut config = config.clone();
    if let (Some(reuse), Some((checkpoint, _))) = (&mut config.reuse, reused) {
        reuse.checkpoint = Some(checkpoint.clone());
    }
    config
}

/// Puts the reused nets into a new run's `agent`; returns the log line that says so.
pub(super) fn take_source(
    agent: &mut HiuSac<f32>,
    config: &Config,
    reused: &Option<(PathBuf, AgentNets)>,
) -> Option<String> {
    let (checkpoint, nets) = reused.as_ref()?;
    agent.take_composable(nets);
    let frozen = config.reuse.as_ref().is_some_and(|r| r.freeze);
    Some(format!(
        "composable policies, their critics and temperatures from {} ({})",
        checkpoint.display(),
        if frozen { "frozen" } else { "fine-tuned" }
    ))
}
