//! Navigation2D's own keys of a config's `[env]` section: none for the paper's env, the
//! compound task's corner for navigation2d-4. Both may start training episodes uniformly in
//! the box (`env.uniform_start`).

use serde::{Deserialize, Serialize};

use crate::section::{EnvKeys, SectionError};
use crate::{EnvOptions, NavTasks};

/// The paper's Navigation2D: no keys of its own.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NavigationKeys {}

impl EnvKeys for NavigationKeys {
    fn keys(&self) -> &'static [&'static str] {
        &[]
    }

    fn uniform_start(&self) -> bool {
        true
    }
}

/// navigation2d-4: four composable directions, and a compound task named by its corner.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FourDirectionsKeys {
    /// The corner of its compound task (default [-2.0, -2.0]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub compound_goal: Option<[f64; 2]>,
}

impl EnvKeys for FourDirectionsKeys {
    fn keys(&self) -> &'static [&'static str] {
        &["compound_goal"]
    }

    fn check(&self, _name: &str) -> Result<(), SectionError> {
        NavTasks::four_directions(self.goal())
            .map(drop)
            .map_err(|e| SectionError(format!("env.{e}")))
    }

    fn resolve(&mut self) {
        self.compound_goal = Some(self.goal());
    }

    fn options(&self, _training: bool) -> Result<EnvOptions, SectionError> {
        Ok(EnvOptions {
            compound_goal: Some(self.goal()),
            ..EnvOptions::default()
        })
    }

    fn uniform_start(&self) -> bool {
        true
    }
}

impl FourDirectionsKeys {
    fn goal(&self) -> [f64; 2] {
        self.compound_goal.unwrap_or(NavTasks::DEFAULT_GOAL)
    }
}
