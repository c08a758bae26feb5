//! A config's `[env]` section: which env a run trains on and that env's own options. The env
//! crate owns it (parses it, checks it, builds the env it names), so that the learner passes
//! it on without naming an env's types.

use serde::{Deserialize, Serialize};

use super::{EnvKeys, SectionError};
use crate::{keys_type, ENV_NAMES};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "SectionFile")]
/// The `[env]` section, as a config file spells it: the keys every env has, then the named
/// env's own (`EnvKeys`; docs/usage.md, "Configuration", lists each env's), read by its keys
/// type as the file is read, so that sections which mean the same are equal.
pub struct EnvSection {
    pub name: String,
    /// Steps before a training episode is truncated (the reference uses its horizon + 1).
    pub train_episode_length: usize,
    /// Training episodes start uniformly anywhere in the state box (envs whose keys allow it:
    /// Navigation2D's); evaluations keep the env's own start. Default false, the paper's set-up.
    #[serde(default)]
    pub uniform_start: bool,
    /// The env lives outside the learner (a Python or other actor steps it): the run is
    /// defined by the spec its keys give, and an evaluator process evaluates the policies
    /// (docs/multiprocess.md). `name` is then the id its actors report.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub external: bool,
    /// The named env's own keys, as its keys type writes them (`keys`; `set` changes one).
    #[serde(flatten)]
    own: toml::Table,
}

/// An `[env]` section as the file gives it, before its env's keys type has read its own keys.
#[derive(Deserialize)]
struct SectionFile {
    name: String,
    train_episode_length: usize,
    #[serde(default)]
    uniform_start: bool,
    #[serde(default)]
    external: bool,
    #[serde(flatten)]
    own: toml::Table,
}

impl TryFrom<SectionFile> for EnvSection {
    type Error = SectionError;

    fn try_from(file: SectionFile) -> Result<EnvSection, SectionError> {
        let mut section = EnvSection {
            name: file.name,
            train_episode_length: file.train_episode_length,
            uniform_start: file.uniform_start,
            external: file.external,
            own: file.own,
        };
        section.own = section.keys()?.to_table();
        Ok(section)
    }
}

impl EnvSection {
    /// The named env's own keys, parsed: refuses an env this build does not know and a key
    /// the env does not own.
    pub fn keys(&self) -> Result<Box<dyn EnvKeys>, SectionError> {
        let Some(keys) = keys_type(&self.name, self.external) else {
            return Err(SectionError(format!(
                "env.name = \"{}\": must be one of {} (or an external env's id, with env.external \
                 = true)",
                self.name,
                ENV_NAMES.join(", ")
            )));
        };
        keys.parse(&self.name, &self.own, owners_of)
    }

    /// Sets the env's own key `key` to `value`, as a file would give it.
    pub fn set(&mut self, key: &str, value: impl Into<toml::Value>) -> Result<(), SectionError> {
        let mut own = self.own.clone();
        own.insert(key.to_string(), value.into());
        let set = EnvSection {
            own,
            ..self.clone()
        };
        self.own = set.keys()?.to_table();
        Ok(())
    }

    /// The env this section names, truncating episodes after `max_episode_steps` (its horizon
    /// when `None`).
    pub fn make(
        &self,
        max_episode_steps: Option<usize>,
    ) -> Result<Box<dyn crate::Env>, SectionError> {
        if self.external {
            return Err(SectionError(format!(
                "env {} is external (env.external = true): its actors and evaluator step it, \
                 not this process",
                self.name
            )));
        }
        self.make_named(&self.name, max_episode_steps)
    }

    /// As `make` for the env `name` (an actor's `--env`), with this section's options where
    /// they are this env's.
    pub fn make_named(
        &self,
        name: &str,
        max_episode_steps: Option<usize>,
    ) -> Result<Box<dyn crate::Env>, SectionError> {
        self.build(name, max_episode_steps, false)
    }

    /// As `make_named` for training episodes of `length` steps, with this section's training
    /// starts where they are this env's (`uniform_start`, and the env's own, as Pusher's
    /// capture starts). Evaluations never use them.
    pub fn make_training(
        &self,
        name: &str,
        length: usize,
    ) -> Result<Box<dyn crate::Env>, SectionError> {
        self.build(name, Some(length), true)
    }

    /// The env `name` with this section's options where they are its own; a `training` env
    /// also with the training starts.
    fn build(
        &self,
        name: &str,
        max_episode_steps: Option<usize>,
        training: bool,
    ) -> Result<Box<dyn crate::Env>, SectionError> {
        let own = name == self.name;
        let mut options = match own {
            true => self.keys()?.options(training)?,
            false => crate::EnvOptions::default(),
        };
        options.max_episode_steps = max_episode_steps;
        options.uniform_start = training && own && self.uniform_start;
        crate::build_env(name, &options).map_err(|e| SectionError(format!("env: {e}")))
    }

    /// This section with every default made explicit, as a run folder records it.
    pub fn resolved(&self) -> Result<EnvSection, SectionError> {
        let mut keys = self.keys()?;
        keys.resolve();
        Ok(EnvSection {
            own: keys.to_table(),
            ..self.clone()
        })
    }

    /// The env's spec: the one the config gives for an external env, else the built env's.
    pub fn spec(&self) -> Result<hiu_shared::EnvSpec, SectionError> {
        match self.keys()?.spec(&self.name) {
            Some(spec) => spec,
            None => Ok(self.make(None)?.spec().clone()),
        }
    }
}

/// The envs (among those this build knows, and an external env) that own the key `key`.
fn owners_of(key: &str) -> Vec<String> {
    let external = keys_type("", true).map(|keys| ("an external env (env.external = true)", keys));
    let named = ENV_NAMES
        .iter()
        .filter_map(|&name| keys_type(name, false).map(|keys| (name, keys)));
    named
        .chain(external)
        .filter(|(_, keys)| keys.keys.contains(&key))
        .map(|(name, _)| name.to_string())
        .collect()
}
