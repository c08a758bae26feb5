//! A run whose env lives outside the learner (`env.external = true`): the spec the config gives
//! instead of an env to build, checked field by field.

use hiu_shared::wire::{ENV_ID_LEN, MAX_EVAL_TASKS};
use hiu_shared::EnvSpec;
use serde::{Deserialize, Serialize};

use super::{EnvKeys, SectionError};

/// An external env's keys: its spec, every key required.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExternalKeys {
    /// Observation size.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub obs_dim: Option<usize>,
    /// The action box, per dimension.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub action_low: Option<Vec<f32>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub action_high: Option<Vec<f32>>,
    /// The composable tasks' names, then the compound task's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tasks: Option<Vec<String>>,
    /// Its episode length.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub horizon: Option<usize>,
}

impl EnvKeys for ExternalKeys {
    fn keys(&self) -> &'static [&'static str] {
        &["obs_dim", "action_low", "action_high", "tasks", "horizon"]
    }

    fn check(&self, name: &str) -> Result<(), SectionError> {
        self.spec_of(name).map(drop)
    }

    /// Passed on to its actors, whose env uses it if it has one (the Python actor's
    /// Navigation2D does).
    fn uniform_start(&self) -> bool {
        true
    }

    fn spec(&self, name: &str) -> Option<Result<EnvSpec, SectionError>> {
        Some(self.spec_of(name))
    }
}

impl ExternalKeys {
    fn spec_of(&self, name: &str) -> Result<EnvSpec, SectionError> {
        let missing = |key: &str| {
            SectionError(format!(
                "env.{key}: an external env (env.external = true) needs it (give obs_dim, \
                 action_low, action_high, tasks and horizon)"
            ))
        };
        let spec = EnvSpec {
            id: name.to_string(),
            obs_dim: self.obs_dim.ok_or_else(|| missing("obs_dim"))?,
            action_low: (self.action_low.clone()).ok_or_else(|| missing("action_low"))?,
            action_high: (self.action_high.clone()).ok_or_else(|| missing("action_high"))?,
            task_names: self.tasks.clone().ok_or_else(|| missing("tasks"))?,
            horizon: self.horizon.ok_or_else(|| missing("horizon"))?,
        };
        check_external_spec(&spec)?;
        Ok(spec)
    }
}

fn check_external_spec(spec: &EnvSpec) -> Result<(), SectionError> {
    let fail = |text: String| Err(SectionError(text));
    if spec.id.is_empty() || spec.id.len() > ENV_ID_LEN {
        return fail(format!(
            "env.name = \"{}\": an external env's id must be 1 to {ENV_ID_LEN} bytes (actors \
             report it in every batch)",
            spec.id
        ));
    }
    if spec.obs_dim == 0 {
        return fail("env.obs_dim = 0: must be at least 1".into());
    }
    let (low, high) = (&spec.action_low, &spec.action_high);
    if low.is_empty() || low.len() != high.len() {
        return fail(format!(
            "env.action_low and env.action_high: must be non-empty and of one length ({} and {})",
            low.len(),
            high.len()
        ));
    }
    if let Some(i) =
        (0..low.len()).find(|&i| !(low[i].is_finite() && high[i].is_finite() && low[i] < high[i]))
    {
        return fail(format!(
            "env.action_low[{i}] = {}, env.action_high[{i}] = {}: must be finite with low < high",
            low[i], high[i]
        ));
    }
    let names = &spec.task_names;
    if !(2..=MAX_EVAL_TASKS).contains(&names.len()) {
        return fail(format!(
            "env.tasks: {} names; must be 2 to {MAX_EVAL_TASKS} (the composable tasks, then the \
             compound task)",
            names.len()
        ));
    }
    if let Some((i, name)) = names
        .iter()
        .enumerate()
        .find(|(i, n)| n.is_empty() || names[..*i].contains(n))
    {
        return fail(format!(
            "env.tasks[{i}] = \"{name}\": task names must be non-empty and distinct"
        ));
    }
    if spec.horizon == 0 {
        return fail("env.horizon = 0: must be at least 1".into());
    }
    Ok(())
}
