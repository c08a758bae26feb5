//! One evaluation written up: the tables `hiu eval` prints and its per-episode CSV. `hiu eval`
//! and a run's final evaluation (`eval.final_episodes`) share it, so that the file a run
//! leaves is what `hiu eval RUN --episodes N` prints of the same policy.

use std::path::Path;

use hiu_envs::Env;
use hiu_shared::policy::PolicyNet;
use hiu_shared::EnvSpec;

use super::{
    episodes_csv, evaluate_zero_action, outcome_table, results_table, task_episodes, EpisodeRecord,
    EvalResult, EvalSpec,
};
use hiu_algo::lanes::Lanes;
use hiu_algo::tasks::TaskMap;
use hiu_config::Config;

/// Every task's evaluation of one policy: the printed tables and the CSV rows.
pub struct EvaluationReport {
    /// The results table and, where the env classifies its episodes, the outcome table.
    pub table: String,
    /// One row per episode (`episodes_csv`).
    pub csv: String,
    /// Every task's summary, env order.
    pub results: Vec<EvalResult>,
}

impl EvaluationReport {
    /// Evaluates every task of `net` per `eval` on `envs` (`task_episodes`) and writes it up
    /// under `title`.
    pub fn run(
        envs: &mut [Box<dyn Env>],
        lanes: &Lanes,
        net: (&PolicyNet, &[f32]),
        tasks: &TaskMap,
        eval: &EvalSpec,
        title: &str,
    ) -> Self {
        let spec: EnvSpec = envs[0].spec().clone();
        let records = task_episodes(envs, lanes, net, tasks, eval);
        let zero: Vec<EvalResult> = (0..spec.n_tasks())
            .map(|column| evaluate_zero_action(envs[0].as_mut(), column, eval))
            .collect();
        Self::of_episodes(&spec, net.0, tasks, eval, title, &records, Some(&zero))
    }

    /// The write-up of every task's episodes `records` (task by task, env order) of `policy`
    /// under `eval`, wherever they were run (here, or by an external env's evaluator).
    pub fn of_episodes(
        spec: &EnvSpec,
        policy: &PolicyNet,
        tasks: &TaskMap,
        eval: &EvalSpec,
        title: &str,
        records: &[EpisodeRecord],
        zero: Option<&[EvalResult]>,
    ) -> Self {
        let results: Vec<EvalResult> = records
            .chunks_exact(eval.episodes)
            .map(EpisodeRecord::summary)
            .collect();
        let mut table = results_table(title, spec, policy, tasks, &results, zero);
        table.push_str(&outcome_table(spec, eval, records));
        let csv = episodes_csv(spec, eval, records);
        EvaluationReport {
            table,
            csv,
            results,
        }
    }
}

/// The report's title: which run's policy, from which weights file, how it acted.
pub fn report_title(config: &Config, spec: &EnvSpec, weights: &Path, sampled: bool) -> String {
    format!(
        "{} on {}, seed {}, {}{}",
        config.run.algo.name(),
        spec.id,
        config.run.seed,
        weights.display(),
        if sampled {
            ", actions sampled from the policies"
        } else {
            ""
        }
    )
}
