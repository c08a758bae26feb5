//! The actor processes of a run, and what the learner admits from them.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::ConfigError;

/// The multi-process mode: actor processes feeding the learner through shared memory.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ActorsConfig {
    /// Actor processes `hiu train` starts; 0 steps the env inside the learner's process
    /// (the paper's loop, deterministic).
    pub count: usize,
    /// Transitions per published batch.
    pub batch_transitions: usize,
    /// Update-to-data ratio: gradient steps per inserted transition (Reverb's
    /// samples-per-insert); 0 lets both sides run free (throughput benchmarking).
    pub utd: f64,
    /// How far, in transitions, data may run ahead of (or behind) `utd` x gradient steps
    /// before the side ahead waits.
    pub utd_tolerance: usize,
    /// Gradient steps between policy broadcasts.
    pub weights_every: usize,
    /// Restarts of one actor slot after crashes before the launcher gives up on it.
    pub max_restarts: usize,
    /// The actor program and its first arguments, e.g. the Python actor of `actor/python/`
    /// (docs/usage.md, "Python actors": its interpreter, `-m`, the package, `--env`, an env); the
    /// launcher appends `--run RUN_DIR --id I --seed S`. Empty: this `hiu` binary's `actor`
    /// subcommand.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub command: Vec<String>,
    /// The folder `command` runs in, and against which a relative program path in it (such as
    /// `../.venv/bin/python`) is resolved: by default the folder of the config file that gives
    /// the command, so that a config and the files it names travel together. The resolved
    /// config records it as an absolute path.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub workdir: Option<PathBuf>,
    /// Seconds without a batch while the learner waits for data before it checkpoints and
    /// stops the run with an error (stuck or stopped actors).
    pub stall_timeout_s: f64,
    /// How many steps of Linux niceness the launched processes run below the learner (0 to
    /// 19; 0: the learner's own priority). Free-running actors (`utd = 0`) would otherwise take
    /// the cores the learner's lanes need; throttled ones wait on the learner's credit anyway.
    pub nice: i32,
}

/// `actors.nice` by default (see `hiu-bench system`, docs/usage.md "Benchmarks").
pub const DEFAULT_NICE: i32 = 10;

impl Default for ActorsConfig {
    fn default() -> Self {
        ActorsConfig {
            count: 2,
            batch_transitions: 32,
            utd: 1.0,
            utd_tolerance: 128,
            weights_every: 20,
            max_restarts: 5,
            command: Vec::new(),
            workdir: None,
            stall_timeout_s: 30.0,
            nice: DEFAULT_NICE,
        }
    }
}

/// What the learner admits from actor processes, checked once per record on arrival.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IngressConfig {
    /// Bound on |x| of observation entries; a batch with a larger one is rejected whole. Unset:
    /// the env's own bound (`Env::value_bounds`; 1e6 for an external env), which the resolved
    /// config records; set, it replaces it (to widen it, say).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_abs_obs: Option<f64>,
    /// Bound on |r| of reward entries, as `max_abs_obs`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_abs_reward: Option<f64>,
    /// Publish every admitted batch again on `hiu/tap` for observers (lossy for them, never
    /// for the learner); costs one copy per batch.
    pub tap: bool,
}

/// The folder of a config file, absolute: a config named without a folder lies in the
/// current one.
pub(super) fn absolute_folder(config_dir: &Path) -> PathBuf {
    let dir = match config_dir.as_os_str().is_empty() {
        true => Path::new("."),
        false => config_dir,
    };
    std::path::absolute(dir).unwrap_or_else(|_| dir.to_path_buf())
}

impl ActorsConfig {
    /// Anchors `command` to the folder of the config file that gives it (`config_dir`): the
    /// default `workdir`, or a relative one, becomes an absolute path under that folder.
    pub fn anchor(&mut self, config_dir: &Path) {
        if self.command.is_empty() {
            return;
        }
        let base = absolute_folder(config_dir);
        self.workdir = Some(match &self.workdir {
            Some(dir) if dir.is_absolute() => dir.clone(),
            Some(dir) => base.join(dir),
            None => base,
        });
    }

    /// Refuses, before a run folder is made, a command whose folder or program does not exist:
    /// a path is looked for from `workdir`, a bare name on `PATH`.
    pub fn check_program(&self) -> Result<(), ConfigError> {
        if let Some(dir) = self.workdir.as_ref().filter(|d| !d.is_dir()) {
            return Err(ConfigError(format!(
                "actors.workdir = {:?}: no such folder",
                dir.display().to_string()
            )));
        }
        let Some(program) = self.program() else {
            return Ok(());
        };
        let found = match program.components().count() > 1 {
            true => program.is_file(),
            false => std::env::var_os("PATH").is_some_and(|path| {
                std::env::split_paths(&path).any(|d| d.join(&program).is_file())
            }),
        };
        match found {
            true => Ok(()),
            false => Err(ConfigError(format!(
                "actors.command = [{:?}, ...]: no program {} (a relative path is taken from \
                 actors.workdir, by default the config file's folder; a bare name from PATH)",
                self.command[0],
                program.display()
            ))),
        }
    }

    /// The program `command` names: a relative path with a `/` in it is taken from `workdir`,
    /// a bare name from `PATH`.
    pub fn program(&self) -> Option<PathBuf> {
        let first = Path::new(self.command.first()?);
        Some(match &self.workdir {
            Some(dir) if first.is_relative() && first.components().count() > 1 => dir.join(first),
            _ => first.to_path_buf(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn with(command: &[&str], workdir: Option<&str>) -> ActorsConfig {
        ActorsConfig {
            command: command.iter().map(|s| s.to_string()).collect(),
            workdir: workdir.map(PathBuf::from),
            ..ActorsConfig::default()
        }
    }

    #[test]
    fn a_command_is_anchored_to_its_config_files_folder() {
        let cwd = std::env::current_dir().unwrap();
        let mut actors = with(&["../.venv/bin/python", "-m", "hiu_actor"], None);
        actors.anchor(Path::new("configs"));
        assert_eq!(actors.workdir, Some(cwd.join("configs")));
        assert_eq!(
            actors.program(),
            Some(cwd.join("configs").join("../.venv/bin/python"))
        );
        // A config named without a folder lies in the current one.
        let mut actors = with(&["./actor.sh"], None);
        actors.anchor(Path::new(""));
        assert_eq!(actors.workdir, Some(cwd.join(".")));
        // A given folder: an absolute one stays, a relative one is the config's sub-folder.
        let mut actors = with(&["python3"], Some("/opt/envs"));
        actors.anchor(Path::new("configs"));
        assert_eq!(actors.workdir, Some(PathBuf::from("/opt/envs")));
        let mut actors = with(&["python3"], Some("envs"));
        actors.anchor(Path::new("/home/me/proj"));
        assert_eq!(actors.workdir, Some(PathBuf::from("/home/me/proj/envs")));
        // A bare name comes from PATH; an absolute path is itself.
        assert_eq!(actors.program(), Some(PathBuf::from("python3")));
        let mut actors = with(&["/usr/bin/python3"], None);
        actors.anchor(Path::new("configs"));
        assert_eq!(actors.program(), Some(PathBuf::from("/usr/bin/python3")));
    }

    #[test]
    fn hius_own_actors_need_no_folder() {
        let mut actors = with(&[], None);
        actors.anchor(Path::new("configs"));
        assert_eq!((actors.program(), actors.workdir), (None, None));
    }
}
