//! When the run writes a checkpoint, and what it knows of the last one: the point and the
//! gradient steps it was written at, and the rollbacks to one after non-finite values. The
//! state a checkpoint holds is written and read in `state.rs`.

use hiu_config::CheckpointConfig;

use super::trainer::Trainer;

#[derive(Default)]
pub struct Checkpointer {
    /// The point (iteration, iteration_steps) of the last checkpoint.
    pub(crate) at: Option<(usize, usize)>,
    /// The gradient steps at the last checkpoint.
    pub(crate) grad_steps: u64,
    /// Rollbacks to a checkpoint after non-finite values, by this process.
    pub rollbacks: u64,
}

impl Checkpointer {
    /// Whether `config` asks for a checkpoint where `trainer` stands: at an iteration's end
    /// that is a multiple of `every_iterations` or the run's last (`iterations`), or
    /// `every_grad_steps` after the last one; never twice at one point.
    pub fn due(&self, config: &CheckpointConfig, iterations: usize, trainer: &Trainer) -> bool {
        let iteration_end = trainer.iteration_steps == 0;
        let at_end = iteration_end && trainer.iteration >= iterations;
        let by_iterations =
            iteration_end && trainer.iteration.checked_rem(config.every_iterations) == Some(0);
        let by_grad_steps = config.every_grad_steps > 0
            && trainer.grad_steps >= self.grad_steps + config.every_grad_steps;
        self.at != Some((trainer.iteration, trainer.iteration_steps))
            && (at_end || by_iterations || by_grad_steps)
    }

    /// A checkpoint was written (or restored) where `trainer` stands.
    pub(crate) fn mark(&mut self, trainer: &Trainer) {
        self.at = Some((trainer.iteration, trainer.iteration_steps));
        self.grad_steps = trainer.grad_steps;
    }
}
