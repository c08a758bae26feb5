//! A checkpoint's two files and the names of the tensors in them, one spelling for writing
//! (`state.rs`) and for reading (`state.rs`, `saved.rs`).

use hiu_shared::transition::TransitionLayout;

use super::checkpoint::Tensors;
use hiu_algo::replay::ReplayBuffer;
use hiu_algo::reuse::AgentNets;

/// A checkpoint's networks, optimiser states, random states, evaluations and actors.
pub const STATE_FILE: &str = "state.safetensors";
/// A checkpoint's replay buffer (absent with `checkpoint.include_replay = false`).
pub const REPLAY_FILE: &str = "replay.safetensors";

/// The state file's tensor names, one spelling for writing and for reading.
pub(super) mod name {
    /// The networks' parameters, in the order of `nets`.
    pub const NETS: [&str; 6] = ["policy", "q1", "q2", "q1_target", "q2_target", "log_alpha"];
    /// The optimisers, in the order of `Session::optimisers`.
    pub const ADAM_NETS: [&str; 4] = ["policy", "q1", "q2", "log_alpha"];
    pub const ADAM_STEPS: &str = "adam_steps";
    pub const RNG_AGENT: &str = "rng_agent";
    pub const RNG_REPLAY: &str = "rng_replay";
    pub const EVALUATIONS: &str = "evaluations";
    pub const ITERATION_STATS: &str = "iteration_stats";
    pub const DATA_COUNTERS: &str = "data_counters";
    /// The replay file's.
    pub const RECORDS: &str = "records";
    pub const NEXT: &str = "next";

    /// The names of optimiser `net`'s tensors.
    pub fn adam(net: &str) -> [String; 3] {
        ["m", "v", "v_max"].map(|part| format!("{net}_adam_{part}"))
    }

    /// The names of in-process actor `i`'s random state, counters, observation and actions.
    pub fn actor(i: usize) -> [String; 4] {
        ["rng", "counters", "obs", "actions"].map(|part| format!("actor{i}_{part}"))
    }

    /// The name of in-process actor `i`'s env's training-start state, held only where the
    /// env keeps one (`Env::training_starts_state`).
    pub fn actor_starts(i: usize) -> String {
        format!("actor{i}_training_starts")
    }
}

/// The replay buffer of a replay file, of records in `layout` and a buffer of `capacity`.
pub(super) fn replay_of(
    r: &Tensors,
    layout: TransitionLayout,
    capacity: usize,
) -> Result<ReplayBuffer, String> {
    let n = layout.record_len();
    let len = r.rows(name::RECORDS)?;
    let next = r.u64(name::NEXT, &[1])?[0] as usize;
    ReplayBuffer::from_records(layout, capacity, r.f32(name::RECORDS, &[len, n])?, next)
}

/// The agent's nets in a state file, checked against their sizes (policy, each Q net, the
/// temperatures) and refused if any value is not finite.
pub(super) fn read_nets(
    state: &Tensors,
    policy: usize,
    q: usize,
    tasks: usize,
) -> Result<AgentNets, String> {
    let sizes = [policy, q, q, q, q, tasks];
    let mut params = Vec::with_capacity(name::NETS.len());
    for (net, n) in name::NETS.iter().zip(sizes) {
        let values = state.f32(net, &[n])?;
        if let Some(i) = values.iter().position(|x| !x.is_finite()) {
            return Err(format!("{net}[{i}] is NaN or infinite"));
        }
        params.push(values);
    }
    let [policy, q1, q2, q1_target, q2_target, log_alpha]: [Vec<f32>; 6] =
        params.try_into().expect("one vector per network");
    Ok(AgentNets {
        policy,
        q: [q1, q2],
        q_target: [q1_target, q2_target],
        log_alpha,
    })
}
