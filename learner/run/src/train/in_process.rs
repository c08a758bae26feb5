//! The in-process training loop of the paper: one env step, then one gradient step, with an
//! evaluation (docs/evaluation.md) before training and after every iteration.

use hiu_envs::acting::Actor;
use hiu_envs::Env;

use crate::error::TrainError;
use crate::session::Session;
use hiu_config::{Config, ConfigError};

/// The env training episodes run in: `name` (the run's env, or an actor's `--env`), truncated
/// after `env.train_episode_length` steps, started anywhere in its box with `env.uniform_start`
/// (Navigation2D only) or with `env.capture_starts` (Pusher only): the config refuses them for
/// other envs, and an actor's other `--env` is built as usual, for the learner to reject by
/// its spec.
pub fn make_train_env(config: &Config, name: &str) -> Result<Box<dyn Env>, ConfigError> {
    config
        .env
        .make_training(name, config.env.train_episode_length)
        .map_err(ConfigError::from)
}

/// The actor of the in-process loop, fresh from the session's actor seed.
pub fn in_process_actor(session: &Session) -> Result<Actor, TrainError> {
    let config = &session.config;
    let policy = session.trainer.agent.policy.clone();
    let env = make_train_env(config, &config.env.name)?;
    let done_column = session.tasks.behaviour_column();
    let actor = Actor::new(env, policy, done_column, session.trainer.actor_seed);
    Ok(actor.with_correlated_noise(config.train.noise_correlation_steps))
}

/// The paper's loop from wherever `session` and `actor` stand: an env step, then the gradient
/// steps; an evaluation and, when due, a checkpoint at each iteration's end. Returns true when
/// the run is complete, false when `stop` (asked after every env step) ended it early; the
/// caller may then write a checkpoint (`session.checkpoint(&[actor.state()])`) to resume from.
pub fn run_in_process(
    session: &mut Session,
    actor: &mut Actor,
    mut stop: impl FnMut(&Session) -> bool,
) -> Result<bool, TrainError> {
    let (iterations, steps) = (
        session.config.train.iterations,
        session.config.train.steps_per_iteration,
    );
    let gradient_steps = session.config.train.gradient_steps_per_env_step;
    let mut record = vec![0.0f32; actor.layout().record_len()];
    while session.trainer.iteration < iterations {
        while session.trainer.iteration_steps < steps {
            if session.trainer.env_steps < session.config.train.random_steps as u64 {
                actor.step_random(&mut record);
            } else {
                actor.step(&session.trainer.agent.policy_params, &mut record);
            }
            match session.insert(&record) {
                Ok(()) if session.can_learn() => {
                    for _ in 0..gradient_steps {
                        if let Err(why) = session.gradient_step() {
                            if let Some(state) = session.roll_back(&why)?.first() {
                                actor.restore(state).map_err(|e| {
                                    TrainError::Io(format!("cannot restore the actor: {e}"))
                                })?;
                            }
                            break;
                        }
                    }
                    // At an iteration's last step the checkpoint waits for its evaluation row.
                    if session.trainer.iteration_steps < steps && session.checkpoint_due() {
                        session.checkpoint(&[actor.state()])?;
                    }
                }
                Ok(()) => {}
                Err(e) => {
                    let line = format!(
                        "rejected transition after {} env steps: {e}",
                        session.trainer.env_steps
                    );
                    session.log(&line);
                }
            }
            if stop(session) {
                return Ok(false);
            }
        }
        session.end_iteration(&[])?;
        if let Some(summary) = actor.training_starts_summary() {
            session.log(&format!("training starts: {summary}"));
        }
        if session.checkpoint_due() {
            session.checkpoint(&[actor.state()])?;
        }
    }
    Ok(true)
}
