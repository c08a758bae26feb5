//! Experiment grids: `hiu sweep` (see docs/usage.md, "Sweeps and reports").

mod display;
pub mod grid;
pub mod run_state;
mod runner;

pub use grid::{load_grid, select, SweepRun};
pub use runner::{run_sweep, SweepError, SWEEP_LOG};
