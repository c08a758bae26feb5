//! An env's own keys of the `[env]` section. Every env has `name`, `train_episode_length`,
//! `uniform_start` and `external` (`EnvSection`); the rest belong to the env named, and its
//! keys type parses, checks and resolves them and turns them into the options it is built
//! with. The section refuses, in one place, a key that the named env does not own.

use std::fmt;

use hiu_shared::EnvSpec;
use serde::de::DeserializeOwned;
use serde::Serialize;

use super::SectionError;
use crate::EnvOptions;

/// The keys common to every env, named where a refusal lists what an env accepts.
const COMMON_KEYS: [&str; 4] = ["name", "train_episode_length", "uniform_start", "external"];

/// One env's own keys of the `[env]` section, as a type that serde reads from and writes to
/// the section's table.
pub trait EnvKeys: ToTable + fmt::Debug {
    /// The keys it owns, as a config spells them.
    fn keys(&self) -> &'static [&'static str];

    /// Checks what the value types allow but env `name` does not.
    fn check(&self, _name: &str) -> Result<(), SectionError> {
        Ok(())
    }

    /// Makes every default explicit, as a run folder records it.
    fn resolve(&mut self) {}

    /// The options its env is built with; a `training` env also gets its training starts.
    fn options(&self, _training: bool) -> Result<EnvOptions, SectionError> {
        Ok(EnvOptions::default())
    }

    /// Whether training episodes may start uniformly in the env's state box
    /// (`env.uniform_start`).
    fn uniform_start(&self) -> bool {
        false
    }

    /// The spec env `name` is given by, where the keys give one (an external env's); `None`
    /// where the env knows its own.
    fn spec(&self, _name: &str) -> Option<Result<EnvSpec, SectionError>> {
        None
    }
}

/// Writes keys back into a section's table, in the order their type declares them.
pub trait ToTable {
    fn to_table(&self) -> toml::Table;
}

impl<T: Serialize> ToTable for T {
    fn to_table(&self) -> toml::Table {
        toml::Table::try_from(self).expect("env keys always serialise to a table")
    }
}

/// The keys type of an env: how to read it from a table, and what its defaults say before a
/// table is read (the keys it owns, whether it has uniform training starts).
#[derive(Clone, Copy)]
pub struct KeysType {
    parse: fn(toml::Table) -> Result<Box<dyn EnvKeys>, toml::de::Error>,
    /// The keys it owns.
    pub keys: &'static [&'static str],
    /// Whether its env has uniform training starts.
    pub uniform_start: bool,
}

impl KeysType {
    /// The keys type `K`.
    pub fn of<K: EnvKeys + Default + DeserializeOwned + 'static>() -> KeysType {
        let defaults = K::default();
        KeysType {
            parse: |table| Ok(Box::new(toml::Value::Table(table).try_into::<K>()?)),
            keys: defaults.keys(),
            uniform_start: defaults.uniform_start(),
        }
    }

    /// `table`'s keys as env `name` reads them: a key it does not own is refused, naming the
    /// envs that own it (`owners`).
    pub fn parse(
        self,
        name: &str,
        table: &toml::Table,
        owners: impl Fn(&str) -> Vec<String>,
    ) -> Result<Box<dyn EnvKeys>, SectionError> {
        let own = self.keys;
        if let Some(key) = table.keys().find(|k| !own.contains(&k.as_str())) {
            let owners = owners(key);
            let whose = match owners.is_empty() {
                true => format!("no env has this key, {name} neither"),
                false => format!("a key of {}, not of {name}", owners.join(" and ")),
            };
            let own = match own.is_empty() {
                true => "no keys".to_string(),
                false => own.join(", "),
            };
            return Err(SectionError(format!(
                "env.{key}: {whose} ({name} has {own} besides those of every env: {})",
                COMMON_KEYS.join(", ")
            )));
        }
        (self.parse)(table.clone()).map_err(|e| SectionError(format!("env: {}", e.message())))
    }
}

/// The keys of an env that has none of its own (Reacher, TrayBalance).
#[derive(Clone, Debug, Default, Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoKeys {}

impl EnvKeys for NoKeys {
    fn keys(&self) -> &'static [&'static str] {
        &[]
    }
}

/// The option `env.key`'s value named `name` (its default when not given); refuses a name
/// that is none of its variants'.
pub fn named<T: crate::Named + Default>(key: &str, name: Option<&str>) -> Result<T, SectionError> {
    let Some(name) = name else {
        return Ok(T::default());
    };
    T::from_name(name).ok_or_else(|| {
        SectionError(format!(
            "env.{key} = \"{name}\": must be one of {}",
            T::names()
        ))
    })
}
