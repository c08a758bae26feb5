//! Evaluation (docs/evaluation.md): the protocol, every task's scores in env order, and the
//! table `hiu eval` prints.

mod evaluate;
mod protocol;
mod table;

pub use evaluate::{evaluate, evaluate_random, EvalResult};
pub use protocol::{eval_spec, EvalSpec};
pub use table::{evaluate_tasks, results_table, scored_policy};
