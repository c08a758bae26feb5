//! `hiu actor`: one actor process attached to a run, started by the launcher or by hand.

use std::path::PathBuf;

use hiu_actor::{
    run_remote_actor, RemoteActorOptions, RemoteActorReport, SlotClaim, TrainingStartsFile,
    FIRST_HAND_STARTED_SLOT,
};
use hiu_algo::tasks::build_policy;
use hiu_config::{Config, ConfigError};
use hiu_envs::acting::Actor;
use hiu_run::console;
use hiu_run::error::TrainError;
use hiu_run::train::make_train_env;
use hiu_shared::wire::Transport;

/// What `hiu actor` was asked to do.
#[derive(Clone, Debug)]
pub struct ActorCommand {
    /// The running training's folder (its config.toml gives the env and batch shape).
    pub run_dir: PathBuf,
    /// Another env than the run's (the learner rejects it if the specs differ).
    pub env: Option<String>,
    pub seed: Option<u64>,
    /// The actor's slot (the launcher uses 0..N); by hand, defaults to the first free one from
    /// 1000. A slot taken by a running actor is refused.
    pub id: Option<u32>,
}

/// Runs one actor until the learner finishes, the process is asked to stop, or the learner
/// is gone; progress lines go to stdout.
pub fn run_actor(command: &ActorCommand) -> Result<RemoteActorReport, TrainError> {
    let config = Config::load(&command.run_dir.join("config.toml"))?;
    let env_name = command.env.as_deref().unwrap_or(&config.env.name);
    let env = make_train_env(&config, env_name)
        .map_err(|e| ConfigError(format!("--env {env_name}: {}", e.0)))?;
    let (policy, tasks) = build_policy(&config, env.spec())?;
    let done_column = tasks.behaviour_column();
    // Before anything is sent: a slot is one process's (its training-starts file).
    let slot = match command.id {
        Some(id) => SlotClaim::claim(&command.run_dir, id),
        None => SlotClaim::first_free(&command.run_dir, FIRST_HAND_STARTED_SLOT),
    }
    .map_err(TrainError::Io)?;
    let pid = std::process::id();
    let seed = command.seed.unwrap_or_else(|| {
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64);
        now ^ ((pid as u64) << 32)
    });
    let mut actor = Actor::new(env, policy, done_column, seed)
        .with_correlated_noise(config.train.noise_correlation_steps);
    let transport = Transport::await_run(&command.run_dir).map_err(TrainError::Io)?;
    let options = RemoteActorOptions {
        actor_id: slot.id(),
        batch_transitions: config.actors.batch_transitions,
        random_steps: config.train.random_steps as u64,
    };
    console::out(&format!(
        "actor {} (pid {pid}) on {env_name}, seed {seed}, run {}",
        options.actor_id,
        command.run_dir.display()
    ));
    let starts = TrainingStartsFile::of_slot(&command.run_dir, options.actor_id);
    run_remote_actor(
        &mut actor,
        &transport,
        options,
        Some(&starts),
        &mut |line| console::out(line),
    )
    .map_err(TrainError::Io)
}
