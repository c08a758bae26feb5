//! Pictures and reports: learning curves, Navigation2D's Q contours, episodes from above, and
//! a sweep's report.

pub mod curves;
pub mod picture;
pub mod q_contours;
pub mod report;
pub mod run_end;
