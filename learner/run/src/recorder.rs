//! What the run writes as it goes, and what its rows are made of: train.log, progress.csv and
//! TensorBoard, the evaluation that closes each iteration (here, or for an external env by its
//! evaluator), the iteration's sums and the data counters, the returns so far, and the clock.

use std::collections::VecDeque;
use std::time::Instant;

use hiu_envs::Env;
use hiu_shared::transition::TransitionLayout;

use super::board::Board;
use super::iteration_stats::IterationStats;
use super::pending::PendingEvaluation;
use super::progress::DataCounters;
use super::progress_file::ProgressFile;
use super::run_log::RunLog;
use crate::eval::{EpisodeRecord, EvalSpec};

pub struct Recorder {
    pub(crate) log: RunLog,
    pub(crate) progress: ProgressFile,
    /// TensorBoard's view of the run (`run.tensorboard`).
    pub(crate) board: Board,
    pub(crate) start: Instant,
    /// Seconds of training before this process took over (a resumed run's clock goes on).
    pub(crate) wall_offset: f64,
    pub(crate) stats: IterationStats,
    pub data: DataCounters,
    /// Per row of progress.csv so far, the mean return of every env task.
    pub(crate) evaluations: Vec<Vec<f64>>,
    pub eval: EvalSpec,
    /// The envs evaluations run on, one per learner thread (the evaluation shares them);
    /// none for an external env, whose evaluator process scores the policies of `pending`.
    pub(crate) eval_envs: Vec<Box<dyn Env>>,
    /// External env: the closed iterations whose scores have not all arrived, oldest first
    /// (their rows are written in order as they complete).
    pub pending: VecDeque<PendingEvaluation>,
    /// External env: the final evaluation's episodes (`eval.final_episodes`), task by task,
    /// once the evaluator has sent them; the multi-process learner asks for them before
    /// `finish`.
    pub external_final: Option<Vec<EpisodeRecord>>,
}

impl Recorder {
    /// One stored transition's record (`values`, laid out as `layout`) in the iteration's
    /// sums: the gate, and the episode's end and success under the `behaviour` task; the
    /// progress bar at every 64th of the run's `env_steps`.
    pub(crate) fn add_transition(
        &mut self,
        values: &[f32],
        layout: TransitionLayout,
        behaviour: usize,
        env_steps: u64,
    ) {
        let next_obs = &values[layout.next_obs()];
        let env = self.eval_envs.first();
        self.stats
            .add_gate(env.and_then(|env| env.gate_open(next_obs)));
        let terminated = values[layout.done().start + behaviour] != 0.0;
        let ended = terminated || values[layout.truncated()] != 0.0;
        if ended {
            let success = env.and_then(|env| env.success_in(next_obs, terminated, behaviour));
            self.stats.add_episode_end(success);
        }
        self.data.add_transition(ended);
        if env_steps.is_multiple_of(64) {
            self.log.progress(env_steps);
        }
    }

    /// progress.csv's `wall_s`: seconds of training, across resumes.
    pub(crate) fn wall(&self) -> f64 {
        self.wall_offset + self.start.elapsed().as_secs_f64()
    }
}
