//! The nets and replay buffer of a run's checkpoints, for what reads a run: `hiu eval`,
//! `hiu critic`, the Q contours, and a run that reuses another's composable policies.

use std::path::{Path, PathBuf};

use hiu_shared::policy::PolicyNet;
use hiu_shared::transition::TransitionLayout;

use super::checkpoint::{self, Checkpoint, CHECKPOINTS_DIR};
use super::state_file::{read_nets, replay_of, REPLAY_FILE, STATE_FILE};
use hiu_algo::qnet::QNet;
use hiu_algo::replay::ReplayBuffer;
use hiu_algo::reuse::AgentNets;

/// The replay buffer checkpoint `dir` holds, of records in `layout` and a buffer of
/// `capacity`; an error if it holds none (`checkpoint.include_replay = false`).
pub fn checkpoint_replay(
    dir: &Path,
    layout: TransitionLayout,
    capacity: usize,
) -> Result<ReplayBuffer, String> {
    let ckpt = Checkpoint::open(dir)?;
    if !ckpt.has(REPLAY_FILE) {
        return Err(format!(
            "checkpoint {} holds no replay buffer (checkpoint.include_replay = false)",
            dir.display()
        ));
    }
    replay_of(&ckpt.read(REPLAY_FILE)?, layout, capacity)
}

/// The agent's parameters in checkpoint `dir` (policy, Q1 and Q2, their targets, the
/// temperatures), checked against `policy` and `q` and refused if not finite.
pub fn checkpoint_nets(dir: &Path, policy: &PolicyNet, q: &QNet) -> Result<AgentNets, String> {
    let state = Checkpoint::open(dir)?.read(STATE_FILE)?;
    read_nets(&state, policy.n_params(), q.n_params(), policy.n_tasks())
}

/// `checkpoint_nets` of the newest checkpoint of run `run_dir` that has them intact, and
/// that checkpoint; or why there is none.
pub fn newest_checkpoint_nets(
    run_dir: &Path,
    policy: &PolicyNet,
    q: &QNet,
) -> Result<(PathBuf, AgentNets), String> {
    let dir = run_dir.join(CHECKPOINTS_DIR);
    let mut why = format!("{} holds no checkpoint", dir.display());
    for candidate in checkpoint::list(&dir) {
        match checkpoint_nets(&candidate, policy, q) {
            Ok(nets) => return Ok((candidate, nets)),
            Err(e) => why = e,
        }
    }
    Err(why)
}
