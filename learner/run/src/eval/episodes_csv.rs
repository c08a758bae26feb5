//! `hiu eval --episodes-csv`: one row per evaluation episode, for telling apart policies whose
//! means agree (one that never reaches the gate from one that reaches it and loses it, an
//! object pushed away from one never touched).

use hiu_shared::EnvSpec;

use super::evaluate::EpisodeRecord;
use super::outcome::Outcome;
use super::EvalSpec;

/// The CSV of `task_episodes`' `records` under protocol `eval`: per task (env order) and
/// episode, its start seed, steps, return, success, gate-open steps and first gate-open step,
/// where the object ended (m from its start, from the end effector, from the arm's shapes, from
/// the goal) and the episode's `Outcome`. An empty cell is a measure the env does not define.
pub fn episodes_csv(spec: &EnvSpec, eval: &EvalSpec, records: &[EpisodeRecord]) -> String {
    let mut csv = String::from(
        "task,episode,seed,steps,return,success,gate_open_steps,first_gate_open_step,\
         object_moved_m,object_to_effector_m,object_to_arm_m,object_to_goal_m,outcome\n",
    );
    let cell = |x: Option<String>| x.unwrap_or_default();
    for (i, r) in records.iter().enumerate() {
        let episode = i % eval.episodes;
        let row = [
            spec.task_names[i / eval.episodes].clone(),
            episode.to_string(),
            eval.seed.wrapping_add(episode as u64).to_string(),
            r.steps.to_string(),
            format!("{:.6}", r.total),
            cell(r.success.map(|s| (s as u8).to_string())),
            cell(r.gate_open_steps.map(|n| n.to_string())),
            cell(r.first_gate_open.map(|n| n.to_string())),
            cell(r.object_moved.map(|m| format!("{m:.6}"))),
            cell(r.object_to_effector.map(|m| format!("{m:.6}"))),
            cell(r.object_to_arm.map(|m| format!("{m:.6}"))),
            cell(r.object_to_goal.map(|m| format!("{m:.6}"))),
            cell(Outcome::of(r, eval.horizon).map(|o| o.name().to_string())),
        ];
        csv.push_str(&row.join(","));
        csv.push('\n');
    }
    csv
}
