//! Every env task's evaluation, and the table `hiu eval` prints of it.

use std::ops::Range;

use hiu_envs::Env;
use hiu_shared::policy::PolicyNet;
use hiu_shared::EnvSpec;

use super::evaluate::{policy_episodes, sampling_noise, EpisodeRecord};
use super::{EvalResult, EvalSpec};
use hiu_algo::lanes::Lanes;
use hiu_algo::tasks::TaskMap;

/// Evaluates every env task, in env order (composable tasks, then compound): each task's own
/// policy on its reward; for SAC its one policy plays every reward column, so all columns stay
/// comparable across methods.
pub fn evaluate_tasks(
    envs: &mut [Box<dyn Env>],
    lanes: &Lanes,
    net: (&PolicyNet, &[f32]),
    tasks: &TaskMap,
    eval: &EvalSpec,
) -> Vec<EvalResult> {
    task_episodes(envs, lanes, net, tasks, eval)
        .chunks_exact(eval.episodes)
        .map(EpisodeRecord::summary)
        .collect()
}

/// The episodes `evaluate_tasks` scores, task by task (env order), each task's in episode
/// order. With two lanes and an env for each, the lanes share the deterministic evaluation's
/// episodes: an episode's course is fixed by its seed, so the records are those of one lane. A
/// sampled evaluation (one noise stream per task) runs on the first env alone.
pub fn task_episodes(
    envs: &mut [Box<dyn Env>],
    lanes: &Lanes,
    (policy, params): (&PolicyNet, &[f32]),
    tasks: &TaskMap,
    eval: &EvalSpec,
) -> Vec<EpisodeRecord> {
    let n_tasks = envs[0].spec().n_tasks();
    if eval.sampled {
        let env = envs[0].as_mut();
        return (0..n_tasks)
            .flat_map(|column| {
                let task = scored_policy(tasks, policy, column);
                let mut noise = sampling_noise(eval, policy.action_dim);
                let episodes = 0..eval.episodes;
                let net = (policy, params);
                policy_episodes(env, net, (task, column), eval, episodes, noise.as_mut())
            })
            .collect();
    }
    let items = n_tasks * eval.episodes;
    match envs {
        [first, second, ..] if lanes.count() == 2 => {
            let run = |env: &mut Box<dyn Env>, items| {
                episodes_in(env.as_mut(), (policy, params), tasks, eval, items)
            };
            let (left, right) = (0..items / 2, items / 2..items);
            let (mut records, rest) = lanes.join(|| run(first, left), || run(second, right));
            records.extend(rest);
            records
        }
        _ => episodes_in(envs[0].as_mut(), (policy, params), tasks, eval, 0..items),
    }
}

/// The deterministic evaluation's episodes `items` of all tasks' `n_tasks x episodes`, task by
/// task (env order), each task's in episode order.
fn episodes_in(
    env: &mut dyn Env,
    net: (&PolicyNet, &[f32]),
    tasks: &TaskMap,
    eval: &EvalSpec,
    items: Range<usize>,
) -> Vec<EpisodeRecord> {
    let per_task = eval.episodes;
    let mut scores = Vec::with_capacity(items.len());
    for column in items.start / per_task..items.end.div_ceil(per_task) {
        let first = column * per_task;
        let episodes = items.start.max(first) - first..items.end.min(first + per_task) - first;
        let task = scored_policy(tasks, net.0, column);
        scores.extend(policy_episodes(
            env,
            net,
            (task, column),
            eval,
            episodes,
            None,
        ));
    }
    scores
}

/// The policy whose deterministic action is scored on env task `column`: the one that learns
/// it, else (single-task SAC on another task) the behaviour policy.
pub fn scored_policy(tasks: &TaskMap, policy: &PolicyNet, column: usize) -> usize {
    tasks.task_of(column).unwrap_or(policy.behaviour_task())
}

/// `hiu eval`'s table of `evaluate_tasks`' `results`, compound first as in progress.csv, under
/// a title naming the run (`title`) and what each row's policy is; each task's row is followed
/// by what doing nothing scores on the same starts (`zero`, where the env could be stepped).
pub fn results_table(
    title: &str,
    spec: &EnvSpec,
    policy: &PolicyNet,
    tasks: &TaskMap,
    results: &[EvalResult],
    zero: Option<&[EvalResult]>,
) -> String {
    let optional = |x: Option<f64>| x.map_or("-".to_string(), |x| format!("{:.1}%", 100.0 * x));
    let mut table = format!(
        "{title}\n\n| task | policy | mean return | std | mean length | success | capture | captured | episodes |\n|---|---|---|---|---|---|---|---|---|\n"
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
        let rows = std::iter::once((who, &results[column]))
            .chain(zero.map(|z| ("zero action".to_string(), &z[column])));
        for (who, r) in rows {
            table.push_str(&format!(
                "| {} | {who} | {:.3} | {:.3} | {:.1} | {} | {} | {} | {} |\n",
                spec.task_names[column],
                r.mean,
                r.std,
                r.length,
                optional(r.success),
                optional(r.capture),
                optional(r.captured),
                r.episodes
            ));
        }
    }
    table.push_str(
        "\nmean length: steps per episode (the horizon unless the task terminated); success: the fraction of episodes that end at the env's success measure; capture: the \
         fraction of steps with the sparse-reward gate open (docs/environments.md); captured: the \
         fraction of episodes in which it opened at all; - where the env defines none.\n",
    );
    table
}
