//! Pictures and reports: learning curves, Navigation2D's Q contours, episodes from above, and
//! a sweep's report (with the final evaluations it quotes).

pub mod baselines;
pub mod convergence;
pub mod curves;
pub mod final_evaluation;
pub mod picture;
pub mod q_contours;
pub mod report;
pub mod run_end;
pub mod settings;
pub mod statistics;
