//! Every env task's evaluation, and the table `hiu eval` prints of it.

use hiu_envs::Env;
use hiu_shared::policy::PolicyNet;
use hiu_shared::EnvSpec;

use super::{evaluate, EvalResult, EvalSpec};
use crate::algo::tasks::TaskMap;

/// Evaluates every env task, in env order (composable tasks, then compound): each task's own
/// policy on its reward; for SAC its one policy plays every reward column, so all columns stay
/// comparable across methods.
pub fn evaluate_tasks(
    env: &mut dyn Env,
    policy: &PolicyNet,
    params: &[f32],
    tasks: &TaskMap,
    eval: &EvalSpec,
) -> Vec<EvalResult> {
    (0..env.spec().n_tasks())
        .map(|column| {
            let task = scored_policy(tasks, policy, column);
            evaluate(env, policy, params, task, column, eval)
        })
        .collect()
}

/// The policy whose deterministic action is scored on env task `column`: the one that learns
/// it, else (single-task SAC on another task) the behaviour policy.
pub fn scored_policy(tasks: &TaskMap, policy: &PolicyNet, column: usize) -> usize {
    tasks.task_of(column).unwrap_or(policy.behaviour_task())
}

/// `hiu eval`'s table of `evaluate_tasks`' `results`, compound first as in progress.csv, under
/// a title naming the run (`title`) and what each row's policy is.
pub fn results_table(
    title: &str,
    spec: &EnvSpec,
    policy: &PolicyNet,
    tasks: &TaskMap,
    results: &[EvalResult],
) -> String {
    let optional = |x: Option<f64>| x.map_or("-".to_string(), |x| format!("{:.1}%", 100.0 * x));
    let mut table = format!(
        "{title}\n\n| task | policy | mean return | std | success | capture | episodes |\n|---|---|---|---|---|---|---|\n"
    );
    let order = std::iter::once(spec.compound_index()).chain(0..spec.compound_index());
    for column in order {
        let who = match tasks.task_of(column) {
            Some(_) if column == spec.compound_index() && policy.composition.is_some() => {
                "compound".to_string()
            }
            Some(_) if policy.composition.is_some() => format!("composable {column}"),
            Some(_) => "sac".to_string(),
            None => format!("sac (trained on {})", spec.task_names[tasks.columns[0]]),
        };
        let r = &results[column];
        table.push_str(&format!(
            "| {} | {who} | {:.3} | {:.3} | {} | {} | {} |\n",
            spec.task_names[column],
            r.mean,
            r.std,
            optional(r.success),
            optional(r.capture),
            r.episodes
        ));
    }
    table.push_str(
        "\nsuccess: the fraction of episodes that end at the env's success measure; capture: the \
         fraction of steps with the sparse-reward gate open (docs/environments.md); - where the env \
         defines none.\n",
    );
    table
}
