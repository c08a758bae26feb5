//! The training configuration's sections, as a TOML file (see `configs/`) spells them.
//!
//! What a run used is written back, fully resolved, to `RUN_DIR/config.toml`; training with that
//! file reproduces the run.

use std::path::Path;

use hiu_envs::section::EnvSection;
use serde::{Deserialize, Serialize};

use super::{kernel_name, ActorsConfig, ConfigError, Hyper, IngressConfig, Precision, ReuseConfig};

/// Which learner: HIU-SAC with either composition, or the single-task SAC baseline.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
pub enum Algo {
    /// Softmax activations, weighted sum of composable Gaussians (paper eq. 1).
    #[serde(rename = "hiusac-1")]
    #[value(name = "hiusac-1")]
    HiuSac1,
    /// Sigmoid activations, product of composable Gaussians (paper eq. 2).
    #[serde(rename = "hiusac-2")]
    #[value(name = "hiusac-2")]
    HiuSac2,
    /// One Gaussian policy trained on one task's reward.
    #[serde(rename = "sac")]
    #[value(name = "sac")]
    Sac,
}

impl Algo {
    pub fn name(self) -> &'static str {
        match self {
            Algo::HiuSac1 => "hiusac-1",
            Algo::HiuSac2 => "hiusac-2",
            Algo::Sac => "sac",
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    #[serde(default)]
    pub run: RunConfig,
    pub env: EnvSection,
    pub network: NetworkConfig,
    pub train: TrainConfig,
    pub eval: EvalConfig,
    #[serde(default)]
    pub actors: ActorsConfig,
    #[serde(default)]
    pub ingress: IngressConfig,
    #[serde(default)]
    pub sac: Hyper,
    #[serde(default)]
    pub checkpoint: CheckpointConfig,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reuse: Option<ReuseConfig>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunConfig {
    pub seed: u64,
    pub algo: Algo,
    /// SAC only: the env task whose reward it learns, by name or index (default: compound).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub task: Option<String>,
    /// The `hiu` that wrote this file (informational): its crate version and git commit,
    /// `VERSION`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub version: Option<String>,
    /// The kernel the networks' products ran on (informational): "f32", "amx-bf16" or
    /// "avx512-bf16".
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kernel: Option<String>,
    /// TensorBoard event files in RUN_DIR/tb, written as the run trains (docs/usage.md).
    pub tensorboard: bool,
}

impl Default for RunConfig {
    fn default() -> Self {
        RunConfig {
            seed: 610,
            algo: Algo::HiuSac2,
            task: None,
            version: None,
            kernel: None,
            tensorboard: true,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetworkConfig {
    pub hidden: usize,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    pub iterations: usize,
    pub steps_per_iteration: usize,
    pub batch_size: usize,
    pub replay_capacity: usize,
    /// Gradient steps after each env step once the replay holds more than one batch.
    #[serde(default = "one")]
    pub gradient_steps_per_env_step: usize,
    /// Threads a gradient step runs on: 1, or 2 (Q1 beside Q2, half-batch beside half-batch).
    /// Results are the same either way.
    #[serde(default = "two")]
    pub learner_threads: usize,
    /// The networks' matrix products: f32, or bf16 operands with f32 accumulation and results
    /// (weights, optimiser, activations and losses stay f32), or bf16 where this CPU has a
    /// bf16 kernel. The resolved config.toml says what ran.
    #[serde(default)]
    pub precision: Precision,
    /// Env steps of uniformly random actions at the start of training, before the policy acts
    /// (the paper has none: default 0).
    #[serde(default)]
    pub random_steps: usize,
    /// The correlation time (control steps) of the Gaussian draws behind the training actions:
    /// 0 draws them afresh every step (the paper's); more keeps each action a ~ pi(.|s) but makes
    /// successive ones alike, so that a damped arm's exploration goes farther.
    #[serde(default)]
    pub noise_correlation_steps: f64,
}

fn two() -> usize {
    2
}

fn one() -> usize {
    1
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvalConfig {
    /// Rollouts per task per evaluation.
    pub episodes: usize,
    pub horizon: usize,
    /// Run the whole horizon even after termination (Navigation2D's protocol).
    #[serde(default)]
    pub ignore_done: bool,
    /// Rollouts per task of the evaluation that closes a finished run (RUN_DIR/final_eval.txt
    /// and final_eval_episodes.csv): the 10 of every iteration score the same few starts, a
    /// final policy deserves more. 0 (the default): none.
    #[serde(default)]
    pub final_episodes: usize,
    /// External env: how long the learner waits for the evaluator's scores where it must have
    /// them (before a checkpoint, at the end); default `DEFAULT_EVAL_TIMEOUT_S`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timeout_s: Option<f64>,
}

/// Seconds the learner waits for an external evaluation by default.
pub const DEFAULT_EVAL_TIMEOUT_S: f64 = 300.0;

/// When `RUN_DIR/checkpoints/` gets a checkpoint. One is written at an iteration's end when
/// either interval has passed (0 turns an interval off), and always at the end of the run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CheckpointConfig {
    /// Every this many iterations (counted from the start of the run).
    pub every_iterations: usize,
    /// Also this many gradient steps after the last checkpoint, wherever in an iteration that
    /// falls (0: off).
    pub every_grad_steps: u64,
    /// Checkpoints kept; older ones are deleted once a new one is safely on disk.
    pub keep_last: usize,
    /// Store the replay buffer; without it a resumed run refills an empty buffer and no longer
    /// matches an uninterrupted one.
    pub include_replay: bool,
}

impl Default for CheckpointConfig {
    fn default() -> Self {
        CheckpointConfig {
            every_iterations: 10,
            every_grad_steps: 0,
            keep_last: 3,
            include_replay: true,
        }
    }
}

impl Config {
    /// Reads and checks a config file.
    pub fn load(path: &Path) -> Result<Config, ConfigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| ConfigError(format!("cannot read config {}: {e}", path.display())))?;
        let config: Config = toml::from_str(&text).map_err(|e| {
            let detail = e.message().to_string();
            let at = e
                .span()
                .map(|s| {
                    let line = text[..s.start].matches('\n').count() + 1;
                    format!(" (line {line})")
                })
                .unwrap_or_default();
            ConfigError(format!("config {}{at}: {detail}", path.display()))
        })?;
        config.validate()?;
        Ok(config)
    }

    /// This config with every default a run decides made explicit, as its run folder records
    /// it (apart from `run.version`): the env's options, the precision "auto" resolved to what
    /// runs on this machine, and the kernel's name. Resolving twice changes nothing.
    pub fn resolved(&self) -> Result<Config, ConfigError> {
        let mut resolved = self.clone();
        resolved.env = self.env.resolved()?;
        let bounds = match self.env.external {
            true => hiu_envs::ValueBounds::UNDECLARED,
            false => self.env.make(Some(1))?.value_bounds(),
        };
        let ingress = &mut resolved.ingress;
        ingress.max_abs_obs = ingress.max_abs_obs.or(Some(bounds.obs as f64));
        ingress.max_abs_reward = ingress.max_abs_reward.or(Some(bounds.reward as f64));
        let kernel = self.train.precision.kernel()?;
        resolved.train.precision = Precision::of(kernel);
        resolved.run.kernel = Some(kernel_name(kernel).to_string());
        Ok(resolved)
    }

    /// The file form of this config.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a config always serialises")
    }

    /// Anchors the paths the file gives relative to its own folder, `config_dir`: the actors'
    /// command and the reused run.
    pub fn anchor(&mut self, config_dir: &Path) {
        self.actors.anchor(config_dir);
        if let Some(reuse) = &mut self.reuse {
            reuse.anchor(config_dir);
        }
    }

    /// Total env steps of the run.
    pub fn total_env_steps(&self) -> usize {
        self.train.iterations * self.train.steps_per_iteration
    }

    /// Makes the run `steps` env steps long (`train.iterations = steps / steps_per_iteration`).
    /// The error, naming `setting` (how the user gave `steps`), says why it cannot be.
    pub fn set_total_env_steps(&mut self, setting: &str, steps: u64) -> Result<(), ConfigError> {
        let per = self.train.steps_per_iteration as u64;
        if steps == 0 || !steps.is_multiple_of(per) {
            return Err(ConfigError(format!(
                "{setting}: must be a positive multiple of train.steps_per_iteration ({per})"
            )));
        }
        self.train.iterations = (steps / per) as usize;
        Ok(())
    }
}
