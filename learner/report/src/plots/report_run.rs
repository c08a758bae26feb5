//! One run folder as `hiu report` reads it: its config, env, progress and final evaluation.

use std::path::Path;

use hiu_shared::EnvSpec;

use super::curves::spec_and_sac_task;
use super::final_evaluation::FinalEvaluation;
use hiu_config::Config;
use hiu_run::progress::ProgressTable;
use hiu_run::progress_file::PROGRESS_FILE;

/// One run folder as the report sees it.
pub(super) struct Run {
    pub(super) name: String,
    pub(super) config: Config,
    pub(super) spec: EnvSpec,
    /// The env task SAC trained on (`None` for HIU-SAC).
    pub(super) sac_task: Option<usize>,
    /// progress.csv, if the run has started.
    pub(super) table: Option<ProgressTable>,
    /// final_eval_episodes.csv, if the run made one, or why it cannot be read.
    pub(super) final_eval: Result<Option<FinalEvaluation>, String>,
}

impl Run {
    pub(super) fn read(dir: &Path, name: String) -> Result<Run, String> {
        let config = Config::load(&dir.join("config.toml")).map_err(|e| e.to_string())?;
        let (spec, sac_task) = spec_and_sac_task(&config)?;
        let csv = dir.join(PROGRESS_FILE);
        let table = csv
            .exists()
            .then(|| ProgressTable::read(&csv).map(|t| t.with_current_names(&spec)))
            .transpose()?;
        let final_eval = FinalEvaluation::read(dir, &spec);
        Ok(Run {
            name,
            config,
            spec,
            sac_task,
            table,
            final_eval,
        })
    }

    /// The iterations in progress.csv so far (`None`: not started).
    pub(super) fn iterations_done(&self) -> Option<usize> {
        let last = self
            .table
            .as_ref()?
            .column("iteration")?
            .last()
            .copied()
            .flatten();
        Some(last.map_or(0, |i| i as usize))
    }

    pub(super) fn complete(&self) -> bool {
        self.iterations_done() == Some(self.config.train.iterations)
    }

    /// Column `name` of a complete run, if it has it with every cell filled.
    pub(super) fn values(&self, name: &str) -> Option<Vec<f64>> {
        let column = self.table.as_ref()?.column(name)?;
        column.into_iter().collect()
    }

    pub(super) fn env_steps(&self) -> Vec<f64> {
        self.values("env_steps").unwrap_or_default()
    }

    pub(super) fn wall_s(&self) -> Option<f64> {
        self.table
            .as_ref()?
            .column("wall_s")?
            .last()
            .copied()
            .flatten()
    }
}
