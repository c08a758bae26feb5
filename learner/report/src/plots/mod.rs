//! Pictures and reports: learning curves, Navigation2D's Q contours, episodes from above, and
//! a sweep's report (with the final evaluations it quotes).

pub mod baselines;
pub mod convergence;
pub mod curves;
mod departures;
mod failures;
pub mod final_evaluation;
pub mod picture;
pub mod q_contours;
pub mod report;
mod report_run;
mod reuse_table;
pub mod run_end;
mod run_list;
pub mod settings;
pub mod statistics;
