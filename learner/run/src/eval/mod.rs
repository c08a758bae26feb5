//! Evaluation (docs/evaluation.md): the protocol, every task's scores in env order, the tables
//! `hiu eval` prints (results, outcomes) and its per-episode CSV, written up once for it and
//! for a run's final evaluation; and what the critic makes of the replay (`hiu critic`).

mod critic_fit;
mod episodes_csv;
mod evaluate;
mod outcome;
mod protocol;
mod report;
mod table;
mod wire_episode;

pub use critic_fit::{
    critic_fit, critic_table, known_after, CriticGroup, StoredEpisodes, TaskCritic,
};
pub use episodes_csv::episodes_csv;
pub use evaluate::{
    evaluate_episodes, evaluate_random, evaluate_zero_action, EpisodeRecord, EvalResult,
};
pub use outcome::{outcome_table, Outcome, AGAINST_ARM_DISTANCE, UNTOUCHED_DISTANCE};
pub use protocol::{eval_spec, EvalSpec};
pub use report::{report_title, EvaluationReport};
pub use table::{evaluate_tasks, results_table, scored_policy, task_episodes};
pub use wire_episode::{episodes_from_wire, episodes_to_wire};
