//! Which policy learns from which reward: the task map of an algorithm on an env.

use hiu_shared::policy::{Composition, PolicyNet};
use hiu_shared::EnvSpec;

use hiu_config::{Algo, Config, ConfigError};

/// The learner's view of the env tasks: which policy and reward column each task uses.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TaskMap {
    /// Per learner task, the env reward/done column it learns from.
    pub columns: Vec<usize>,
    /// Per learner task, its label in progress.csv (`task_0`, ..., `compound`).
    pub labels: Vec<String>,
}

impl TaskMap {
    /// The env column whose done flag ends a training episode: the behaviour policy's task
    /// (the compound task, or a single-task SAC's own).
    pub fn behaviour_column(&self) -> usize {
        *self
            .columns
            .last()
            .expect("a learner has at least one task")
    }

    /// The learner task that learns from env reward column `column`, if one does.
    pub fn task_of(&self, column: usize) -> Option<usize> {
        self.columns.iter().position(|&c| c == column)
    }
}

/// The progress.csv label of env task `column`: `compound`, or the composable task's name
/// with every character other than a letter, digit, `-` or `_` made `_`. Where two names would
/// make one label, or one would be `compound`, every composable task is `task_K` (its index),
/// the label of every run before task names were used (`legacy_task_label`).
pub fn task_label(spec: &EnvSpec, column: usize) -> String {
    if column == spec.compound_index() {
        return "compound".to_string();
    }
    let clean = |name: &str| -> String {
        let keep = |c: char| c.is_ascii_alphanumeric() || c == '-' || c == '_';
        name.chars()
            .map(|c| if keep(c) { c } else { '_' })
            .collect()
    };
    let labels: Vec<String> = spec.task_names[..spec.compound_index()]
        .iter()
        .map(|n| clean(n))
        .collect();
    let mut unique = labels.clone();
    unique.sort();
    unique.dedup();
    let usable =
        unique.len() == labels.len() && !labels.iter().any(|l| l.is_empty() || l == "compound");
    match usable {
        true => labels[column].clone(),
        false => legacy_task_label(column),
    }
}

/// The label of composable task `column` in the progress.csv of a run before task names.
pub fn legacy_task_label(column: usize) -> String {
    format!("task_{column}")
}

/// Column `name` of an older progress.csv under this build's name: `MEASURE_task_K` becomes
/// `MEASURE_LABEL` of task K (`task_label`); other names stay.
pub fn current_column_name(spec: &EnvSpec, name: &str) -> String {
    for column in 0..spec.compound_index() {
        if let Some(measure) = name.strip_suffix(&format!("_{}", legacy_task_label(column))) {
            return format!("{measure}_{}", task_label(spec, column));
        }
    }
    name.to_string()
}

/// The policy network an algorithm trains on `spec`, and its task map.
pub fn build_policy(config: &Config, spec: &EnvSpec) -> Result<(PolicyNet, TaskMap), ConfigError> {
    let k = spec.n_composable();
    let (n_composable, composition, columns) = match config.run.algo {
        Algo::HiuSac1 => (
            k,
            Some(Composition::WeightedSum),
            (0..spec.n_tasks()).collect(),
        ),
        Algo::HiuSac2 => (k, Some(Composition::Product), (0..spec.n_tasks()).collect()),
        Algo::Sac => (
            0,
            None,
            vec![resolve_task(config.run.task.as_deref(), spec)?],
        ),
    };
    let policy = PolicyNet::new(
        spec.obs_dim,
        spec.action_dim(),
        config.network.hidden,
        n_composable,
        composition,
    )
    .map_err(ConfigError)?;
    let labels = columns.iter().map(|&c| task_label(spec, c)).collect();
    Ok((policy, TaskMap { columns, labels }))
}

/// SAC's task: an env task name or index; the compound task when not given.
fn resolve_task(task: Option<&str>, spec: &EnvSpec) -> Result<usize, ConfigError> {
    let Some(task) = task else {
        return Ok(spec.compound_index());
    };
    if let Some(i) = spec.task_names.iter().position(|n| n == task) {
        return Ok(i);
    }
    match task.parse::<usize>() {
        Ok(i) if i < spec.n_tasks() => Ok(i),
        _ => Err(ConfigError(format!(
            "task = \"{task}\": must be one of {} or an index 0..={} (the last is the compound task)",
            spec.task_names.join(", "),
            spec.compound_index()
        ))),
    }
}

/// The env, the policy network and the task map a config describes.
pub fn nets_of(config: &Config) -> Result<(EnvSpec, PolicyNet, TaskMap), ConfigError> {
    let spec = config.env.spec()?;
    let (policy, tasks) = build_policy(config, &spec)?;
    Ok((spec, policy, tasks))
}
