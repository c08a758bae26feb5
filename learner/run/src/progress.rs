//! The rows of `progress.csv` (one per evaluation, columns documented in docs/usage.md and docs/evaluation.md) and the
//! matching log and status lines.

use crate::eval::EvalResult;
use hiu_shared::EnvSpec;

use super::checkpoint::Tensors;
use super::iteration_stats::IterationStats;
use crate::tensorboard::Scalar;
use hiu_algo::hiusac::HiuSac;
use hiu_algo::tasks::{current_column_name, task_label, TaskMap};
use hiu_config::Config;

/// The data path's counters: cumulative over the run, except the policy lag (per iteration).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DataCounters {
    /// Transitions refused by validation (NaN, wrong length, bad flags, bad batch).
    pub transitions_rejected: u64,
    /// Training episodes ended in the inserted transitions (terminated on the behaviour task
    /// or truncated); `None` in a run with actor processes resumed from a checkpoint of a
    /// build that did not count them (an in-process run's actor counted them too).
    pub episodes: Option<u64>,
    /// Batch counters of the multi-process mode; `None` in-process, where there are no batches.
    pub batches: Option<BatchCounters>,
}

impl DataCounters {
    /// Words of `to_words`, as a checkpoint stores them.
    pub const WORDS: usize = 10;
    /// Words of the checkpoints of builds before the episode count, the last word missing.
    pub const WORDS_BEFORE_EPISODES: usize = 9;
    /// The episode count's word when there is none.
    const NO_COUNT: u64 = u64::MAX;

    /// A new run's counters: nothing refused, no episode ended.
    pub fn new() -> Self {
        DataCounters {
            episodes: Some(0),
            ..DataCounters::default()
        }
    }

    pub fn to_words(&self) -> [u64; Self::WORDS] {
        let b = self.batches.clone().unwrap_or_default();
        [
            self.transitions_rejected,
            self.batches.is_some() as u64,
            b.received,
            b.rejected,
            b.missing,
            b.actor_restarts,
            b.lag_sum,
            b.lag_count,
            b.lag_max,
            self.episodes.unwrap_or(Self::NO_COUNT),
        ]
    }

    /// Counts one inserted transition: an episode ends where it `ended`.
    pub fn add_transition(&mut self, ended: bool) {
        if let Some(n) = self.episodes.as_mut() {
            *n += ended as u64;
        }
    }

    /// The batch counters of a run with actor processes, there from their first use (a
    /// resumed run's go on from its checkpoint).
    pub fn batches_mut(&mut self) -> &mut BatchCounters {
        self.batches.get_or_insert_with(BatchCounters::default)
    }

    /// Checkpoint tensor `tensor` of `rows` rows of counter words (`&[]`: one row, a vector),
    /// in this build's `WORDS` per row or an earlier build's `WORDS_BEFORE_EPISODES`: the words
    /// and how many make a row.
    pub(super) fn read_words(
        state: &Tensors,
        tensor: &str,
        rows: &[usize],
    ) -> Result<(Vec<u64>, usize), String> {
        state.u64_rows(tensor, rows, &[Self::WORDS, Self::WORDS_BEFORE_EPISODES])
    }

    /// The inverse of `to_words`, also of the `WORDS_BEFORE_EPISODES` words of an earlier
    /// build's checkpoint (no episode count then).
    pub fn from_words(w: &[u64]) -> Self {
        DataCounters {
            transitions_rejected: w[0],
            episodes: w.get(9).copied().filter(|&n| n != Self::NO_COUNT),
            batches: (w[1] != 0).then(|| BatchCounters {
                received: w[2],
                rejected: w[3],
                missing: w[4],
                actor_restarts: w[5],
                lag_sum: w[6],
                lag_count: w[7],
                lag_max: w[8],
            }),
        }
    }
}

#[derive(Clone, Debug, Default, PartialEq)]
pub struct BatchCounters {
    pub received: u64,
    pub rejected: u64,
    pub missing: u64,
    pub actor_restarts: u64,
    /// Policy lag (learner version minus the version that chose the actions) this iteration.
    pub lag_sum: u64,
    pub lag_count: u64,
    pub lag_max: u64,
}

impl BatchCounters {
    pub fn add_lag(&mut self, lag: u64) {
        self.lag_sum += lag;
        self.lag_count += 1;
        self.lag_max = self.lag_max.max(lag);
    }

    pub fn reset_lag(&mut self) {
        (self.lag_sum, self.lag_count, self.lag_max) = (0, 0, 0);
    }
}

fn cell(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.6}")
    } else {
        String::new()
    }
}

pub fn progress_header(spec: &EnvSpec, tasks: &TaskMap) -> String {
    let mut cols: Vec<String> = [
        "iteration",
        "env_steps",
        "train_episodes",
        "grad_steps",
        "wall_s",
    ]
    .map(String::from)
    .to_vec();
    for measure in ["return", "success", "capture", "captured", "length"] {
        cols.push(format!("{measure}_compound"));
        cols.extend((0..spec.n_composable()).map(|k| format!("{measure}_{}", task_label(spec, k))));
    }
    cols.extend(["gate_open_fraction", "train_success"].map(String::from));
    cols.extend(tasks.labels.iter().map(|l| format!("alpha_{l}")));
    cols.extend(tasks.labels.iter().map(|l| format!("entropy_{l}")));
    cols.extend(["loss_q", "loss_policy", "loss_alpha"].map(String::from));
    cols.extend(
        [
            "transitions_rejected",
            "batches_received",
            "batches_rejected",
            "batches_missing",
            "actor_restarts",
            "policy_lag_mean",
            "policy_lag_max",
        ]
        .map(String::from),
    );
    cols.join(",")
}

/// What an iteration's progress.csv row holds besides its evaluation, taken when the iteration
/// closes (an external evaluator's scores arrive later).
#[derive(Clone)]
pub struct RowFacts {
    pub iteration: usize,
    pub env_steps: u64,
    pub grad_steps: u64,
    pub wall_s: f64,
    /// Every task's temperature.
    pub alphas: Vec<f64>,
    pub stats: IterationStats,
    pub data: DataCounters,
    /// The data path's TensorBoard values of the iteration (`Board::iteration_data`); not in
    /// checkpoints (a restored pending row shows none).
    pub board: Vec<Scalar>,
}

#[allow(clippy::too_many_arguments)] // one argument per group of columns
pub fn progress_row(facts: &RowFacts, results: &[EvalResult]) -> String {
    let RowFacts {
        iteration,
        env_steps,
        grad_steps,
        wall_s,
        alphas,
        stats,
        data,
        ..
    } = facts;
    let compound = results.len() - 1;
    let mut cells = vec![
        iteration.to_string(),
        env_steps.to_string(),
        data.episodes.map_or(String::new(), |n| n.to_string()),
        grad_steps.to_string(),
        format!("{wall_s:.3}"),
    ];
    let measures: [fn(&EvalResult) -> f64; 5] = [
        |r| r.mean,
        |r| r.success.unwrap_or(f64::NAN),
        |r| r.capture.unwrap_or(f64::NAN),
        |r| r.captured.unwrap_or(f64::NAN),
        |r| r.length,
    ];
    for measure in measures {
        cells.push(cell(measure(&results[compound])));
        cells.extend(results[..compound].iter().map(|r| cell(measure(r))));
    }
    cells.push(cell(stats.gate_open_fraction()));
    cells.push(cell(stats.train_success_fraction()));
    cells.extend(alphas.iter().map(|&a| cell(a)));
    cells.extend(stats.entropy.iter().map(|&e| cell(stats.mean(e))));
    cells.extend([stats.q_loss, stats.policy_loss, stats.alpha_loss].map(|x| cell(stats.mean(x))));
    cells.push(data.transitions_rejected.to_string());
    match &data.batches {
        Some(b) => {
            cells.extend(
                [b.received, b.rejected, b.missing, b.actor_restarts].map(|x| x.to_string()),
            );
            if b.lag_count > 0 {
                cells.push(cell(b.lag_sum as f64 / b.lag_count as f64));
                cells.push(b.lag_max.to_string());
            } else {
                cells.extend([String::new(), String::new()]);
            }
        }
        None => cells.extend(std::iter::repeat_n(String::new(), 6)),
    }
    cells.join(",")
}

/// `name return` per env task, joined by `separator`.
fn returns_by_task(spec: &EnvSpec, returns: &[f64], separator: &str) -> String {
    let per_task: Vec<String> = spec
        .task_names
        .iter()
        .zip(returns)
        .map(|(name, r)| format!("{name} {r:.1}"))
        .collect();
    per_task.join(separator)
}

/// The live bar's second line: latest returns, temperatures, gradient-step rate.
pub fn status_line(
    returns: &[f64],
    spec: &EnvSpec,
    agent: &HiuSac<f32>,
    tasks: &TaskMap,
    grad_steps: u64,
    wall: f64,
) -> String {
    let alphas: Vec<String> = tasks
        .labels
        .iter()
        .enumerate()
        .map(|(j, l)| format!("{l} {:.3}", agent.alpha(j)))
        .collect();
    format!(
        "returns: {} | alpha: {} | {:.0} grad steps/s",
        returns_by_task(spec, returns, ", "),
        alphas.join(", "),
        grad_steps as f64 / wall.max(1e-9)
    )
}

/// The per-iteration log line: counters, returns, and where the env has them the success of
/// each task's evaluation and the fraction of the iteration's transitions that opened the gate.
pub fn summary_line(
    facts: &RowFacts,
    results: &[EvalResult],
    config: &Config,
    spec: &EnvSpec,
) -> String {
    let RowFacts {
        iteration,
        env_steps,
        grad_steps,
        wall_s: wall,
        stats,
        data,
        ..
    } = facts;
    let returns: Vec<f64> = results.iter().map(|r| r.mean).collect();
    let episodes = data.episodes.map_or("-".to_string(), |n| n.to_string());
    let mut line = format!(
        "iter {iteration:>4}/{} env {env_steps:>8} episodes {episodes:>5} grad {grad_steps:>8} | {}",
        config.train.iterations,
        returns_by_task(spec, &returns, "  "),
    );
    if results.iter().all(|r| r.success.is_some()) {
        let success: Vec<f64> = results.iter().map(|r| r.success.unwrap_or(0.0)).collect();
        let shown: Vec<String> = spec
            .task_names
            .iter()
            .zip(&success)
            .map(|(name, s)| format!("{name} {:.0}%", 100.0 * s))
            .collect();
        line.push_str(&format!(" | success {}", shown.join(" ")));
    }
    let gate = stats.gate_open_fraction();
    if gate.is_finite() {
        line.push_str(&format!(" | gate open {:.2}%", 100.0 * gate));
    }
    let train_success = stats.train_success_fraction();
    if train_success.is_finite() {
        line.push_str(&format!(" | train success {:.0}%", 100.0 * train_success));
    }
    line.push_str(&format!(
        " | {:.0} grad steps/s",
        *grad_steps as f64 / wall.max(1e-9)
    ));
    line
}

/// progress.csv read back: its header and its complete rows (a line still being written, without
/// its newline, is not one yet), each cell a number or `None` where empty.
pub struct ProgressTable {
    pub header: Vec<String>,
    pub rows: Vec<Vec<Option<f64>>>,
}

impl ProgressTable {
    /// This table with an older build's column names as this build writes them (the task
    /// labels of `current_column_name`) for an env with `spec`.
    pub fn with_current_names(mut self, spec: &EnvSpec) -> Self {
        for name in &mut self.header {
            *name = current_column_name(spec, name);
        }
        self
    }

    pub fn read(path: &std::path::Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        let mut lines = text.split_inclusive('\n').filter(|l| l.ends_with('\n'));
        let header: Vec<String> = lines
            .next()
            .ok_or_else(|| format!("{} has no header line", path.display()))?
            .trim_end()
            .split(',')
            .map(str::to_string)
            .collect();
        let rows = lines
            .enumerate()
            .map(|(n, line)| {
                let cells: Vec<&str> = line.trim_end().split(',').collect();
                if cells.len() != header.len() {
                    return Err(format!(
                        "{} line {}: {} cells, the header has {}",
                        path.display(),
                        n + 2,
                        cells.len(),
                        header.len()
                    ));
                }
                cells
                    .iter()
                    .map(|c| match c.is_empty() {
                        true => Ok(None),
                        false => c.parse().map(Some).map_err(|_| {
                            format!("{} line {}: bad value \"{c}\"", path.display(), n + 2)
                        }),
                    })
                    .collect()
            })
            .collect::<Result<_, _>>()?;
        Ok(ProgressTable { header, rows })
    }

    /// Column `name`'s values, if the table has it.
    pub fn column(&self, name: &str) -> Option<Vec<Option<f64>>> {
        let i = self.header.iter().position(|c| c == name)?;
        Some(self.rows.iter().map(|row| row[i]).collect())
    }

    /// Column `name`'s values, each required to be a number.
    pub fn numbers(&self, name: &str) -> Result<Vec<f64>, String> {
        let column = self
            .column(name)
            .ok_or_else(|| format!("no {name} column"))?;
        column
            .iter()
            .enumerate()
            .map(|(row, v)| v.ok_or_else(|| format!("{name} is empty in row {}", row + 1)))
            .collect()
    }
}
