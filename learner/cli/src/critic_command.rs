//! `hiu critic`: a checkpoint's critic over a checkpoint's replay buffer, as a table.

use std::path::Path;

use hiu_algo::qnet::QNet;
use hiu_algo::tasks::nets_of;
use hiu_config::Config;
use hiu_run::eval::{critic_fit, critic_table, known_after};
use hiu_run::saved::{checkpoint_nets, checkpoint_replay, newest_checkpoint_nets};
use hiu_shared::transition::TransitionLayout;

/// The critic of checkpoint `nets` (the newest intact one when `None`) over the replay of
/// checkpoint `replay_from` (the same checkpoint when `None`) of the run in `run_dir`.
pub fn critic(
    run_dir: &Path,
    nets: Option<&Path>,
    replay_from: Option<&Path>,
) -> Result<String, String> {
    let config = Config::load(&run_dir.join("config.toml")).map_err(|e| e.to_string())?;
    let (spec, policy, tasks) = nets_of(&config).map_err(|e| e.to_string())?;
    let q = QNet::for_policy(&policy);
    let (nets_dir, q_params) = match nets {
        Some(dir) => (dir.to_path_buf(), checkpoint_nets(dir, &policy, &q)?.q),
        None => {
            let (dir, nets) = newest_checkpoint_nets(run_dir, &policy, &q)?;
            (dir, nets.q)
        }
    };
    let replay_dir = replay_from.unwrap_or(&nets_dir);
    let layout = TransitionLayout::of(&spec);
    let replay = checkpoint_replay(replay_dir, layout, config.train.replay_capacity)?;
    let env = match config.env.external {
        true => None,
        false => Some(config.env.make(None).map_err(|e| e.to_string())?),
    };
    let gamma = config.sac.gamma;
    let critics = critic_fit(
        &replay,
        &q,
        [&q_params[0], &q_params[1]],
        (&spec, &tasks),
        gamma,
        env.as_deref(),
    );
    let title = format!(
        "critic of {} over the replay of {} ({} transitions), gamma {gamma}",
        nets_dir.display(),
        replay_dir.display(),
        replay.len()
    );
    Ok(critic_table(&title, &critics, known_after(gamma)))
}
