//! The evaluation that closes a finished run when its config asks for one
//! (`eval.final_episodes`): every iteration's few episodes score the same starts, and a final
//! policy deserves a larger sample before anyone quotes it.

use std::path::Path;

use super::error::{io_error, TrainError};
use super::session::Session;
use crate::eval::{report_title, EvalSpec, EvaluationReport};

/// The final evaluation's tables and per-episode rows, in the run folder.
pub const FINAL_EVAL_FILE: &str = "final_eval.txt";
pub const FINAL_EVAL_EPISODES_FILE: &str = "final_eval_episodes.csv";

impl Session {
    /// The larger evaluation of the final policy (saved at `policy_path`) that
    /// `eval.final_episodes` asks for: the same starts and tables as `hiu eval RUN --episodes
    /// N`, logged and written to RUN_DIR/final_eval.txt and final_eval_episodes.csv. An
    /// external env's episodes come from its evaluator (`external_final`), before this.
    pub(super) fn final_evaluation(&mut self, policy_path: &Path) -> Result<(), TrainError> {
        let episodes = self.config.eval.final_episodes;
        if episodes == 0 {
            return Ok(());
        }
        let eval = EvalSpec {
            episodes,
            ..self.recorder.eval
        };
        let title = report_title(&self.config, &self.spec, policy_path, false);
        let agent = &self.trainer.agent;
        let report = match self.recorder.external_final.take() {
            Some(records) => EvaluationReport::of_episodes(
                &self.spec,
                &agent.policy,
                &self.tasks,
                &eval,
                &title,
                &records,
                // An external env cannot be stepped here: no zero-action rows.
                None,
            ),
            // An external run whose evaluator did not answer has logged why.
            None if self.recorder.eval_envs.is_empty() => return Ok(()),
            None => EvaluationReport::run(
                &mut self.recorder.eval_envs,
                agent.lanes(),
                (&agent.policy, &agent.policy_params),
                &self.tasks,
                &eval,
                &title,
            ),
        };
        let write = |name: &str, text: &str| {
            let path = self.run_dir.join(name);
            hiu_shared::file::replace(&path, text.as_bytes())
                .map_err(|e| io_error("write", &path, e))
        };
        write(FINAL_EVAL_FILE, &report.table)?;
        write(FINAL_EVAL_EPISODES_FILE, &report.csv)?;
        self.recorder.log.line(&format!(
            "final evaluation, {episodes} episodes per task, in {} and {FINAL_EVAL_EPISODES_FILE}:",
            self.run_dir.join(FINAL_EVAL_FILE).display()
        ));
        for line in report.table.lines() {
            self.recorder.log.line(line);
        }
        let board = self.recorder.board.final_evaluation(
            self.trainer.env_steps,
            &report.results,
            &self.spec,
        );
        if let Err(warning) = board {
            self.recorder.log.warning(&warning);
        }
        Ok(())
    }
}
