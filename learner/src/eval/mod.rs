//! Evaluation (docs/evaluation.md): the protocol, every task's scores in env order, and the
//! table `hiu eval` prints; and what the critic makes of the replay (`hiu critic`).

mod critic_fit;
mod evaluate;
mod protocol;
mod table;

pub use critic_fit::{
    critic_fit, critic_table, known_after, CriticGroup, StoredEpisodes, TaskCritic,
};
pub use evaluate::{evaluate, evaluate_random, EvalResult};
pub use protocol::{eval_spec, EvalSpec};
pub use table::{evaluate_tasks, results_table, scored_policy};
