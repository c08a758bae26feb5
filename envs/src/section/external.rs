//! A run whose env lives outside the learner (`env.external = true`): the spec the config gives
//! instead of an env to build, checked field by field.

use hiu_shared::wire::{ENV_ID_LEN, MAX_EVAL_TASKS};
use hiu_shared::EnvSpec;

use super::{EnvSection, SectionError};

/// The spec keys only an external env has.
const SPEC_KEYS: [&str; 5] = ["obs_dim", "action_low", "action_high", "tasks", "horizon"];

impl EnvSection {
    /// The env's spec: the one the config gives for an external env, else the built env's.
    pub fn spec(&self) -> Result<EnvSpec, SectionError> {
        if !self.external {
            if let Some(key) = self.spec_keys_given().first() {
                return Err(SectionError(format!(
                    "env.{key}: only an external env (env.external = true) is given by its spec; \
                     {} knows its own",
                    self.name
                )));
            }
            return Ok(self.make(None)?.spec().clone());
        }
        let missing = |key: &str| {
            SectionError(format!(
                "env.{key}: an external env (env.external = true) needs it (give obs_dim, \
                 action_low, action_high, tasks and horizon)"
            ))
        };
        let spec = EnvSpec {
            id: self.name.clone(),
            obs_dim: self.obs_dim.ok_or_else(|| missing("obs_dim"))?,
            action_low: self
                .action_low
                .clone()
                .ok_or_else(|| missing("action_low"))?,
            action_high: self
                .action_high
                .clone()
                .ok_or_else(|| missing("action_high"))?,
            task_names: self.tasks.clone().ok_or_else(|| missing("tasks"))?,
            horizon: self.horizon.ok_or_else(|| missing("horizon"))?,
        };
        check_external_spec(&spec)?;
        Ok(spec)
    }

    fn spec_keys_given(&self) -> Vec<&'static str> {
        let given = [
            self.obs_dim.is_some(),
            self.action_low.is_some(),
            self.action_high.is_some(),
            self.tasks.is_some(),
            self.horizon.is_some(),
        ];
        SPEC_KEYS
            .into_iter()
            .zip(given)
            .filter_map(|(key, given)| given.then_some(key))
            .collect()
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
