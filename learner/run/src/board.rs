//! What a run shows in TensorBoard (`RUN_DIR/tb/`): each progress.csv row's measures under
//! tags named by task, the data path's counters and rates of the iteration, the final
//! evaluation and the resolved config; the x-axis is env steps.

use std::io;
use std::path::{Path, PathBuf};

use hiu_shared::EnvSpec;

use super::progress::RowFacts;
use crate::eval::EvalResult;
use crate::tensorboard::{EventFile, Scalar, TB_DIR};
use hiu_algo::tasks::{task_label, TaskMap};

/// What one actor (by id, over its restarts) has delivered so far.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ActorDelivery {
    pub actor_id: u32,
    /// Transitions received, inserted or rejected.
    pub transitions: u64,
    pub batches_rejected: u64,
}

/// Where the previous iteration closed: the rates are over the iteration since.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClosePoint {
    pub env_steps: u64,
    pub grad_steps: u64,
    pub wall_s: f64,
}

/// The run's event file, or none (`run.tensorboard = false`, or after a write failed: the
/// run goes on without). Each method that writes returns, as its error, the one warning to log
/// when the file has failed.
pub struct Board {
    file: Option<EventFile>,
    dir: PathBuf,
    last_close: Option<ClosePoint>,
    /// Each actor's deliveries when the last iteration closed (this process's counts).
    delivered: Vec<ActorDelivery>,
}

impl Board {
    /// A board that writes nothing.
    pub fn off(run_dir: &Path) -> Board {
        Board {
            file: None,
            dir: run_dir.join(TB_DIR),
            last_close: None,
            delivered: Vec::new(),
        }
    }

    /// A new run's board, its resolved config shown as text at step 0.
    pub fn create(run_dir: &Path, config_toml: &str) -> Result<Board, String> {
        let mut board = Board::off(run_dir);
        let file = EventFile::create(&board.dir).and_then(|mut file| {
            file.text(0, "config", &format!("```toml\n{config_toml}```"))?;
            file.flush().map(|_| file)
        });
        board.file = Some(file.map_err(|e| board.warning(&e))?);
        Ok(board)
    }

    /// The board of a run resumed at progress.csv's row `last_row`: later steps are dropped.
    pub fn resume(run_dir: &Path, last_row: ClosePoint) -> Result<Board, String> {
        let mut board = Board::off(run_dir);
        let file = EventFile::resume(&board.dir, last_row.env_steps as i64);
        board.file = Some(file.map_err(|e| board.warning(&e))?);
        board.last_close = Some(last_row);
        Ok(board)
    }

    /// Back to progress.csv's row `last_row` after a rollback.
    pub fn cut(&mut self, last_row: ClosePoint) -> Result<(), String> {
        self.last_close = Some(last_row);
        let cut = self.file.as_mut().map(|f| f.cut(last_row.env_steps as i64));
        self.written(cut)
    }

    /// Whether it writes.
    pub fn is_on(&self) -> bool {
        self.file.is_some()
    }

    fn warning(&self, e: &io::Error) -> String {
        let dir = self.dir.display();
        format!("cannot write TensorBoard events in {dir}: {e}; the run goes on without them")
    }

    /// The outcome of a write (`None`: no file): after a failure there is no file.
    fn written(&mut self, outcome: Option<io::Result<()>>) -> Result<(), String> {
        match outcome {
            Some(Err(e)) => {
                self.file = None;
                Err(self.warning(&e))
            }
            _ => Ok(()),
        }
    }

    /// The data path's values of the iteration closing at `now`, to show with its row: the
    /// replay's fill, the rates, and what each actor delivered in the iteration (`actors`:
    /// this process's counts so far).
    pub fn iteration_data(
        &mut self,
        now: ClosePoint,
        replay_fill: f64,
        actors: &[ActorDelivery],
    ) -> Vec<Scalar> {
        if !self.is_on() {
            return Vec::new();
        }
        let mut values = vec![Scalar::new("data/replay_fill", replay_fill)];
        if let Some(last) = self.last_close.filter(|l| now.wall_s > l.wall_s) {
            let seconds = now.wall_s - last.wall_s;
            let rate = |a: u64, b: u64| a.saturating_sub(b) as f64 / seconds;
            values.push(Scalar::new(
                "speed/env_steps_per_s",
                rate(now.env_steps, last.env_steps),
            ));
            values.push(Scalar::new(
                "speed/grad_steps_per_s",
                rate(now.grad_steps, last.grad_steps),
            ));
        }
        for a in actors {
            let before = self.delivered.iter().find(|d| d.actor_id == a.actor_id);
            let before = before.cloned().unwrap_or_default();
            let id = a.actor_id;
            let transitions = a.transitions.saturating_sub(before.transitions);
            let rejected = a.batches_rejected.saturating_sub(before.batches_rejected);
            values.push(Scalar::new(
                format!("actors/{id}/transitions"),
                transitions as f64,
            ));
            values.push(Scalar::new(
                format!("actors/{id}/batches_rejected"),
                rejected as f64,
            ));
        }
        self.delivered = actors.to_vec();
        self.last_close = Some(now);
        values
    }

    /// An iteration's row, flushed: a live TensorBoard shows it at its next reload.
    pub fn row(
        &mut self,
        facts: &RowFacts,
        results: &[EvalResult],
        spec: &EnvSpec,
        tasks: &TaskMap,
    ) -> Result<(), String> {
        let mut values = evaluation_values("", results, spec);
        let stats = &facts.stats;
        for (label, (&alpha, &entropy)) in tasks
            .labels
            .iter()
            .zip(facts.alphas.iter().zip(&stats.entropy))
        {
            values.push(Scalar::new(format!("temperature/{label}"), alpha));
            values.push(Scalar::new(format!("entropy/{label}"), stats.mean(entropy)));
        }
        values.extend([
            Scalar::new("loss/q", stats.mean(stats.q_loss)),
            Scalar::new("loss/policy", stats.mean(stats.policy_loss)),
            Scalar::new("loss/temperature", stats.mean(stats.alpha_loss)),
            Scalar::new("train/gate_open_fraction", stats.gate_open_fraction()),
            Scalar::new("train/success", stats.train_success_fraction()),
            Scalar::new(
                "train/episodes",
                facts.data.episodes.map_or(f64::NAN, |n| n as f64),
            ),
            Scalar::new("train/grad_steps", facts.grad_steps as f64),
        ]);
        let data = &facts.data;
        values.push(Scalar::new(
            "data/transitions_rejected",
            data.transitions_rejected as f64,
        ));
        if let Some(b) = &data.batches {
            values.extend([
                Scalar::new("data/batches_admitted", b.received as f64),
                Scalar::new("data/batches_rejected", b.rejected as f64),
                Scalar::new("data/batches_missing", b.missing as f64),
                Scalar::new("data/actor_restarts", b.actor_restarts as f64),
            ]);
            if b.lag_count > 0 {
                let lag = b.lag_sum as f64 / b.lag_count as f64;
                values.push(Scalar::new("data/policy_lag_mean", lag));
            }
        }
        values.extend(facts.board.iter().cloned());
        self.write(facts.env_steps, &values)
    }

    fn write(&mut self, step: u64, values: &[Scalar]) -> Result<(), String> {
        let outcome = (self.file.as_mut()).map(|f| f.scalars(step, values).and_then(|_| f.flush()));
        self.written(outcome)
    }

    /// The final evaluation's means, at the run's last step.
    pub fn final_evaluation(
        &mut self,
        env_steps: u64,
        results: &[EvalResult],
        spec: &EnvSpec,
    ) -> Result<(), String> {
        let values = evaluation_values("final/", results, spec);
        self.write(env_steps, &values)
    }
}

/// Per env task (env order, by its progress.csv label): the return, success, episode length
/// and, where the env has a gate, capture of `results`, under tags that start with `prefix`.
fn evaluation_values(prefix: &str, results: &[EvalResult], spec: &EnvSpec) -> Vec<Scalar> {
    let mut values = Vec::new();
    for (k, r) in results.iter().enumerate() {
        let task = task_label(spec, k);
        let nan = f64::NAN;
        values.extend([
            Scalar::new(format!("{prefix}return/{task}"), r.mean),
            Scalar::new(format!("{prefix}success/{task}"), r.success.unwrap_or(nan)),
            Scalar::new(format!("{prefix}episode_length/{task}"), r.length),
            Scalar::new(format!("{prefix}capture/{task}"), r.capture.unwrap_or(nan)),
        ]);
    }
    values
}
